"""Feature vectors for learned estimators: which signals, in which order, with what history.

A learned estimator maps the robot's internal signals to a wrench or to external joint
torques, W = NN(x) (the model-free approach of the seed course), with

    x_k = [s_1(k), …, s_m(k), s_1(k − stride), …, s_m(k − (history − 1)·stride)]

where each s_j(k) is one per-joint signal at sample k (nv values, joints in the spec's order):

* ``current``: motor currents [A] (``Recording.current``);
* ``tau``: measured joint torques [N·m] (``Recording.tau``);
* ``q``, ``dq``, ``ddq``: joint positions [rad], velocities [rad/s], accelerations [rad/s²];
* ``sin_q``, ``cos_q``: sin and cos of the joint positions [-] (gravity and the Jacobian are
  sums of products of these: a network interpolates them better than raw angles);
* ``tau_model``: a model-based estimate of τ_ext [N·m] given beside the recording (for
  example the momentum observer's), so a network can refine it.

A :class:`FeatureSpec` fixes the robot, the joint order, the signals and the history; it is
stored with every trained model (:meth:`FeatureSpec.to_json`) and checked again when the model
is used: features of the wrong size, order, robot or signal set are refused with a message
naming what differs (:meth:`FeatureSpec.check_compatible`). Units: SI throughout.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.recording import Recording

__all__ = ["SIGNALS", "FeatureSpec", "FeatureSpecMismatch"]

#: Per-joint signals a feature vector can hold, with their units.
SIGNALS: Mapping[str, str] = {
    "current": "A",
    "tau": "N·m",
    "q": "rad",
    "dq": "rad/s",
    "ddq": "rad/s²",
    "sin_q": "-",
    "cos_q": "-",
    "tau_model": "N·m",
}
_DERIVED = {"sin_q": np.sin, "cos_q": np.cos}
_FORMAT = "forcesense.feature_spec/1"


class FeatureSpecMismatch(InputError):
    """A model's stored feature spec does not match the features or the robot given."""


@dataclass(frozen=True)
class FeatureSpec:
    """What a learned estimator's input vector holds (see the module docstring).

    Attributes:
        robot: the robot's name (``Recording.robot``).
        joint_names: the nv joints, in the order of each signal's columns.
        signals: per-joint signals, in order (keys of :data:`SIGNALS`), at least one.
        history: samples stacked per vector (1: the current sample only), 1–256.
        stride: samples between two stacked ones, 1–1000.
    """

    robot: str
    joint_names: tuple[str, ...]
    signals: tuple[str, ...] = ("current", "q", "dq", "ddq")
    history: int = 1
    stride: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str):
            raise InputError(f"robot must be a string, got {self.robot!r}", field="robot")
        names = tuple(self.joint_names)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise InputError(f"joint_names must be non-empty strings, got {names!r}",
                             field="joint_names")  # fmt: skip
        if len(set(names)) != len(names):
            raise InputError(f"joint_names lists a joint twice: {names!r}", field="joint_names")
        object.__setattr__(self, "joint_names", names)
        sig = (self.signals,) if isinstance(self.signals, str) else tuple(self.signals)
        unknown = [s for s in sig if s not in SIGNALS]
        if not sig or unknown or len(set(sig)) != len(sig):
            raise InputError(
                f"signals must be distinct names among {', '.join(SIGNALS)}, got {sig!r}",
                field="signals",
            )
        object.__setattr__(self, "signals", sig)
        for key, hi in (("history", 256), ("stride", 1000)):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise InputError(f"{key} must be an integer in [1, {hi}], got {v!r}", field=key)

    # ------------------------------------------------------------------------------ shape
    @property
    def nv(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def step_size(self) -> int:
        """Values per stacked sample: len(signals)·nv."""
        return len(self.signals) * self.nv

    @property
    def size(self) -> int:
        """Length d of a feature vector: history·len(signals)·nv."""
        return self.history * self.step_size

    @property
    def span(self) -> int:
        """Samples a vector reaches back: (history − 1)·stride."""
        return (self.history - 1) * self.stride

    @property
    def names(self) -> tuple[str, ...]:
        """Name of each entry, e.g. ``"dq[panda_joint2]@-3"`` (samples back)."""
        return tuple(
            f"{s}[{j}]@{-h * self.stride}" if h else f"{s}[{j}]"
            for h in range(self.history)
            for s in self.signals
            for j in self.joint_names
        )

    # ------------------------------------------------------------------------------ build
    def build(
        self, recording: Recording, *, tau_model: ArrayLike | None = None
    ) -> tuple[FloatArray, np.ndarray]:
        """Feature vectors of a recording: X (M, d) and the sample index k of each row.

        Rows start at k = :attr:`span` (the first samples have no full history); row i holds
        sample k = span + i and the samples before it.

        Args:
            recording: the recording; its robot and joint names must match the spec.
            tau_model: (N, nv) model-based τ_ext estimate [N·m] when the spec has
                ``tau_model``.

        Raises:
            FeatureSpecMismatch: another robot or other joints. InputError: a signal the
                recording lacks, too few samples. NonFiniteError: NaN or Inf in a signal.
        """
        self._check_recording(recording)
        n = len(recording)
        if n <= self.span:
            raise InputError(
                f"recording has {n} samples; a history of {self.history} × stride "
                f"{self.stride} needs more than {self.span}",
                field="recording",
            )
        cols = [self._signal(recording, s, tau_model) for s in self.signals]
        step = np.concatenate(cols, axis=1)  # (N, step_size)
        k = np.arange(self.span, n)
        X = np.concatenate([step[k - h * self.stride] for h in range(self.history)], axis=1)
        return X, k

    def _check_recording(self, rec: Recording) -> None:
        if not isinstance(rec, Recording):
            raise InputError(f"expected a Recording, got {type(rec).__name__}",
                             field="recording")  # fmt: skip
        if rec.robot and self.robot and rec.robot != self.robot:
            raise FeatureSpecMismatch(
                f"the recording is of robot {rec.robot!r}, the feature spec of {self.robot!r}",
                field="robot",
            )
        if tuple(rec.joint_names) != self.joint_names:
            raise FeatureSpecMismatch(
                f"the recording's joints {list(rec.joint_names)} differ from the feature "
                f"spec's {list(self.joint_names)}; reorder it with Recording.reordered(...)",
                field="joint_names",
            )

    def _signal(self, rec: Recording, name: str, tau_model: ArrayLike | None) -> FloatArray:
        if name == "tau_model":
            if tau_model is None:
                raise InputError(
                    "the feature spec uses tau_model: pass the model-based τ_ext estimate "
                    "(N, nv) as tau_model=",
                    field="tau_model",
                )
            return as_float_array(tau_model, "tau_model", shape=(len(rec), self.nv))
        if name in _DERIVED:
            q = as_float_array(rec.q, "q", shape=(len(rec), self.nv))
            return np.asarray(_DERIVED[name](q), dtype=float)
        value = getattr(rec, name)
        if value is None:
            have = [s for s in SIGNALS if s not in ("tau_model", *_DERIVED)
                    and getattr(rec, s) is not None]  # fmt: skip
            raise InputError(
                f"the recording has no {name!r} signal, which the feature spec uses "
                f"(it has {', '.join(have)})",
                field=name,
            )
        return as_float_array(value, name, shape=(len(rec), self.nv))

    # ------------------------------------------------------------------------------ checks
    def check_features(self, X: ArrayLike, name: str = "features") -> FloatArray:
        """X as (N, d) floats, refusing another width or NaN/Inf.

        A single (d,) vector is returned as (1, d).

        Raises:
            FeatureSpecMismatch: another width. NonFiniteError, ShapeError: bad values.
        """
        arr = as_float_array(X, name, ndim=(1, 2))
        if arr.ndim == 1:
            arr = arr[None]
        if arr.shape[1] != self.size:
            raise FeatureSpecMismatch(
                f"{name} have {arr.shape[1]} columns; the model's feature spec has "
                f"{self.size} ({self.history} × {list(self.signals)} × {self.nv} joints)",
                field=name,
            )
        return arr

    def check_compatible(self, other: FeatureSpec) -> None:
        """Raise :class:`FeatureSpecMismatch` naming the first field where ``other`` differs."""
        if not isinstance(other, FeatureSpec):
            raise InputError(f"expected a FeatureSpec, got {type(other).__name__}",
                             field="spec")  # fmt: skip
        for key in ("robot", "joint_names", "signals", "history", "stride"):
            a, b = getattr(self, key), getattr(other, key)
            if a != b:
                raise FeatureSpecMismatch(
                    f"feature spec mismatch in {key}: the model has {a!r}, given {b!r}",
                    field=key,
                )

    # ------------------------------------------------------------------------------ storage
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (with a format tag), the inverse of :meth:`from_dict`."""
        return {"format": _FORMAT, "robot": self.robot, "joint_names": list(self.joint_names),
                "signals": list(self.signals), "history": self.history,
                "stride": self.stride}  # fmt: skip

    def to_json(self) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeatureSpec:
        """Read a spec written by :meth:`to_dict`.

        Raises:
            InputError: not a feature spec, another format version, missing or bad fields.
        """
        if not isinstance(d, Mapping) or d.get("format") != _FORMAT:
            got = d.get("format") if isinstance(d, Mapping) else type(d).__name__
            raise InputError(f"not a forcesense feature spec ({_FORMAT}): format {got!r}",
                             field="spec")  # fmt: skip
        missing = [k for k in ("robot", "joint_names", "signals", "history", "stride")
                   if k not in d]  # fmt: skip
        if missing:
            raise InputError(f"feature spec lacks {', '.join(missing)}", field="spec")
        return cls(d["robot"], tuple(d["joint_names"]), tuple(d["signals"]), d["history"],
                   d["stride"])  # fmt: skip

    @classmethod
    def from_json(cls, text: str) -> FeatureSpec:
        """Read a spec written by :meth:`to_json`."""
        try:
            d = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise InputError(f"feature spec is not valid JSON: {exc}", field="spec") from None
        return cls.from_dict(d)

    @classmethod
    def for_recording(
        cls, recording: Recording, signals: Sequence[str] = ("current", "q", "dq", "ddq"), *,
        history: int = 1, stride: int = 1,
    ) -> FeatureSpec:  # fmt: skip
        """The spec of a recording's robot and joint order."""
        return cls(recording.robot, tuple(recording.joint_names), tuple(signals), history,
                   stride)  # fmt: skip
