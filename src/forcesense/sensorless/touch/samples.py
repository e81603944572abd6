"""One sample of a touch stream, checked: (t, link, point_in_link, force, contact).

:class:`.strokes.StrokeRecorder` and :class:`.buttons.ButtonPanel` take the same samples: a
time t [s] (strictly increasing), the link touched, the contact point in that link's frame
[m] (None or NaN: no contact), the force magnitude [N] (NaN: no force) and a contact flag.
The checks here are theirs; :func:`sample_from_localization` makes a sample from a
localizer's answer.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError

if TYPE_CHECKING:
    from forcesense.sensorless.contact.localization import ContactLocalization

__all__ = [
    "check_link",
    "contact_force",
    "contact_point",
    "sample_from_localization",
    "sample_time",
]


def check_link(link: object, name: str = "link") -> str:
    """``link`` as a link name.

    Raises:
        InputError: not a non-empty string (``name`` is the argument's name).
    """
    if not isinstance(link, str) or not link:
        raise InputError(f"{name} must be a non-empty link name, got {link!r}", field=name)
    return link


def sample_time(t: object, last: float | None, name: str = "t") -> float:
    """A sample's time [s] as a float, after the previous one (``last``, None for the first).

    Raises:
        InputError: not a finite number, or not later than ``last``.
    """
    try:
        v = float(t)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number [s], got {t!r}", field=name) from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}", field=name)
    if last is not None and v <= last:
        raise InputError(
            f"{name} must increase from sample to sample: got {v} after {last} [s]", field=name
        )
    return v


def contact_point(p: ArrayLike | None) -> FloatArray | None:
    """The point as a (3,) array [m], or None when absent or not finite (no contact).

    Raises:
        ShapeError: not 3 values.
    """
    if p is None:
        return None
    a = as_float_array(p, "point_in_link", shape=(3,), finite=False)
    return a if bool(np.all(np.isfinite(a))) else None


def contact_force(f: object) -> float:
    """A force magnitude [N] as a float; NaN (unknown) counts as 0 (no force).

    Raises:
        InputError: not a number, or negative.
    """
    try:
        v = float(f)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"force must be a number [N], got {f!r}", field="force") from None
    if math.isnan(v):
        return 0.0  # an unknown force counts as no force
    if v < 0:
        raise InputError(f"force is a magnitude and must be ≥ 0 [N], got {v}", field="force")
    return v


def sample_from_localization(
    loc: ContactLocalization, t: float | None = None
) -> tuple[float, str, FloatArray, float, bool]:
    """One (t, link, point_in_link, force, contact) sample from a localizer's answer.

    For :meth:`.strokes.StrokeRecorder.update` and :meth:`.buttons.ButtonPanel.update`
    (``*sample``): the force is |``force_in_world``| [N], the contact flag ``loc.valid``.

    Args:
        loc: a :class:`~forcesense.sensorless.contact.localization.ContactLocalization` (or
            anything with its ``link``, ``point_in_link``, ``force_in_world``, ``valid``, ``t``).
        t: the time [s]; default ``loc.t``.

    Raises:
        InputError: no time given and ``loc.t`` is None.
    """
    tt = loc.t if t is None else t
    if tt is None:
        raise InputError("the localization has no time; pass t", field="t")
    f = float(np.linalg.norm(np.asarray(loc.force_in_world, dtype=float)))
    p = np.asarray(loc.point_in_link, dtype=float)
    return float(tt), loc.link, p, f, bool(loc.valid)
