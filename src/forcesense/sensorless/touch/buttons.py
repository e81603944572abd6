"""Virtual buttons on a link's surface with press and release events (:mod:`.touch`).

Units: SI (t [s], points [m], forces [N]).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.sensorless.touch.samples import (
    check_link,
    contact_force,
    contact_point,
    sample_time,
)

__all__ = ["ButtonEvent", "ButtonPanel", "VirtualButton"]


# --------------------------------------------------------------------------- buttons


@dataclass(frozen=True)
class VirtualButton:
    """A round region of a link's surface that acts as a button (see the module doc).

    Attributes:
        name: unique name.
        link: the link.
        center_in_link: (3,) centre, link frame [m] (a point on the surface).
        radius: the contact must come within this distance of the centre to press [m].
        min_force: force that presses [N].
        release_force: force under which it releases [N] (default 0.5·min_force).
        release_radius: distance beyond which it releases [m] (default 1.5·radius).
        press_time: the press condition must hold this long [s] (debounce).
        release_time: the release condition must hold this long [s].
    """

    name: str
    link: str
    center_in_link: FloatArray
    radius: float
    min_force: float = 3.0
    release_force: float | None = None
    release_radius: float | None = None
    press_time: float = 0.03
    release_time: float = 0.05

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"name must be a non-empty string, got {self.name!r}", field="name")
        check_link(self.link)
        c = as_float_array(self.center_in_link, "center_in_link", shape=(3,), readonly=True)
        object.__setattr__(self, "center_in_link", c)
        r = positive(self.radius, "radius", unit="m")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "min_force", positive(self.min_force, "min_force", unit="N"))
        rf = (
            0.5 * self.min_force
            if self.release_force is None
            else positive(self.release_force, "release_force", allow_zero=True, unit="N")
        )
        if rf > self.min_force:
            raise InputError(
                f"release_force ({rf} N) must not exceed min_force ({self.min_force} N)",
                field="release_force",
            )
        object.__setattr__(self, "release_force", rf)
        rr = (
            1.5 * r
            if self.release_radius is None
            else positive(self.release_radius, "release_radius", unit="m")
        )
        if rr < r:
            raise InputError(
                f"release_radius ({rr} m) must be at least radius ({r} m)", field="release_radius"
            )
        object.__setattr__(self, "release_radius", rr)
        for k in ("press_time", "release_time"):
            object.__setattr__(self, k, positive(getattr(self, k), k, allow_zero=True, unit="s"))


@dataclass(frozen=True)
class ButtonEvent:
    """A press or release of a virtual button.

    Attributes:
        t: time the event was decided [s] (after the debounce time).
        button: the button's name.
        kind: ``"press"`` or ``"release"``.
        onset: time the condition began to hold [s].
        force: force at the event [N].
    """

    t: float
    button: str
    kind: Literal["press", "release"]
    onset: float
    force: float


@dataclass
class _ButtonState:
    pressed: bool = False
    since: float | None = None  # when the pending (press or release) condition began


class ButtonPanel:
    """Virtual buttons on the robot's links; :meth:`update` turns samples into events.

    One contact presses at most one button: the nearest one within its radius.

    Raises:
        InputError: no buttons, duplicate names.
    """

    def __init__(self, buttons: Iterable[VirtualButton]) -> None:
        bs = list(buttons)
        if not bs or not all(isinstance(b, VirtualButton) for b in bs):
            raise InputError("ButtonPanel needs one or more VirtualButton s", field="buttons")
        names = [b.name for b in bs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"duplicate button names: {', '.join(dup)}", field="buttons")
        self.buttons: Mapping[str, VirtualButton] = MappingProxyType({b.name: b for b in bs})
        self._state = {b.name: _ButtonState() for b in bs}
        self._last_t: float | None = None

    @property
    def pressed(self) -> tuple[str, ...]:
        """The buttons pressed now."""
        return tuple(k for k, s in self._state.items() if s.pressed)

    def reset(self) -> None:
        """Release every button silently and forget the last time."""
        self._state = {k: _ButtonState() for k in self._state}
        self._last_t = None

    def update(
        self,
        t: float,
        link: str | None,
        point_in_link: ArrayLike | None,
        force: float,
        contact: bool = True,
    ) -> list[ButtonEvent]:
        """Feed one contact sample; return the events it triggers (press/release).

        Args:
            t: time [s], strictly increasing.
            link: the link touched (None: no contact).
            point_in_link: the contact point, link frame [m] (None or NaN: no contact).
            force: force magnitude [N].
            contact: the contact flag of the source.
        """
        tt = sample_time(t, self._last_t)
        self._last_t = tt
        p = contact_point(point_in_link)
        f = contact_force(force)
        touching = bool(contact) and p is not None and link is not None
        dist: dict[str, float] = {}
        if touching and p is not None:
            for k, b in self.buttons.items():
                if b.link == link:
                    dist[k] = float(np.linalg.norm(p - b.center_in_link))
        within = [
            (d, k)
            for k, d in dist.items()
            if d <= self.buttons[k].radius and f >= self.buttons[k].min_force
        ]
        target = min(within)[1] if within else None
        events: list[ButtonEvent] = []
        for k, b in self.buttons.items():
            s = self._state[k]
            if s.pressed:
                holding = (
                    k in dist
                    and dist[k] <= (b.release_radius or b.radius)
                    and f >= (b.release_force or 0.0)
                )
                if holding:
                    s.since = None
                    continue
                s.since = tt if s.since is None else s.since
                if tt - s.since >= b.release_time:
                    events.append(ButtonEvent(tt, k, "release", s.since, f))
                    s.pressed, s.since = False, None
            else:
                if k != target or any(o.pressed for o in self._state.values()):
                    s.since = None
                    continue
                s.since = tt if s.since is None else s.since
                if tt - s.since >= b.press_time:
                    events.append(ButtonEvent(tt, k, "press", s.since, f))
                    s.pressed, s.since = True, None
        return events
