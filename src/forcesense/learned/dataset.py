"""Training sets for learned estimators: features, targets and splits without leakage.

A :class:`TrainingSet` holds, for a list of :class:`~forcesense.recording.Recording` s, the
feature rows X (:class:`~forcesense.learned.features.FeatureSpec`), the targets Y and, for
each row, the recording it came from and its time. Targets (``target=``):

* ``"tau_ext"``: the true external joint torques ``Recording.tau_ext`` [N·m] (simulation);
* ``"wrench"``: the F/T sensor's wrench ``Recording.wrench`` [N, N·m], [force; torque] in the
  sensor's frame (``Recording.ft_frame``; every recording must use the same frame);
* ``"custom"``: any (N, k) arrays given per recording (``custom=``, with ``target_names=``),
  e.g. the true contact force at the end effector.

**Hybrid.** With ``base=`` (one (N, k) array per recording: a model-based estimate of the same
target, e.g. the momentum observer's τ̂_ext), Y is the residual truth − base: the network
learns only what the physics model misses (friction, model error, payload), and at run time
its output is added to the model-based estimate. ``base`` is kept per row so that the hybrid
estimate base + NN(x) can be scored against the truth.

**Splits.** Neighbouring samples of one recording are strongly correlated: a random split of
rows would put near-copies of the test samples in the training set. :func:`split_by_recording`
assigns whole recordings to train / validation / test; :func:`split_in_time` cuts every
recording into three contiguous blocks in time and drops a guard gap of ``span + 1`` samples
at each cut (no feature vector straddles two blocks). Units: SI.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.learned.features import FeatureSpec
from forcesense.recording import Recording

__all__ = ["TARGETS", "TrainingSet", "make_training_set", "split_by_recording", "split_in_time"]

TARGETS = ("tau_ext", "wrench", "custom")
_WRENCH_NAMES = ("fx", "fy", "fz", "tx", "ty", "tz")


@dataclass(frozen=True, eq=False)
class TrainingSet:
    """Feature rows and targets of a list of recordings (see the module docstring).

    Attributes:
        spec: the feature spec.
        target: ``"tau_ext"`` or ``"wrench"``.
        target_names: name of each target column (joint names, or fx … tz).
        frame: the wrench's frame (``"wrench"``), or None.
        X: (M, d) features.
        Y: (M, k) targets (the residual truth − base when ``base`` was given).
        base: (M, k) the model-based estimate per row, or None (pure learning).
        truth: (M, k) the targets themselves (Y + base for a hybrid set).
        recording: (M,) index of each row's recording in the list given.
        t: (M,) each row's time stamp [s].
    """

    spec: FeatureSpec
    target: str
    target_names: tuple[str, ...]
    frame: str | None
    X: FloatArray
    Y: FloatArray
    base: FloatArray | None
    truth: FloatArray
    recording: np.ndarray
    t: FloatArray

    def __len__(self) -> int:
        return len(self.X)

    @property
    def hybrid(self) -> bool:
        """True when Y is a residual over a model-based estimate."""
        return self.base is not None

    def subset(self, rows: ArrayLike) -> TrainingSet:
        """The rows ``rows`` (indices or a boolean mask) as a new set."""
        idx = np.asarray(rows)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return TrainingSet(self.spec, self.target, self.target_names, self.frame, self.X[idx],
                           self.Y[idx], pick(self.base), self.truth[idx], self.recording[idx],
                           self.t[idx])  # fmt: skip


def make_training_set(
    recordings: Sequence[Recording],
    spec: FeatureSpec,
    target: str = "tau_ext",
    *,
    base: Sequence[ArrayLike] | None = None,
    tau_model: Sequence[ArrayLike] | None = None,
    custom: Sequence[ArrayLike] | None = None,
    target_names: Sequence[str] | None = None,
) -> TrainingSet:
    """Features and targets of ``recordings`` (see the module docstring).

    Args:
        recordings: one or more recordings of the spec's robot and joints.
        spec: which features.
        target: ``"tau_ext"``, ``"wrench"`` or ``"custom"``.
        base: per recording, (N, k) model-based estimates of the target (hybrid), or None.
        custom: per recording, the (N, k) targets of ``"custom"``.
        target_names: the k names of a ``"custom"`` target.
        tau_model: per recording, (N, nv) model-based τ_ext when the spec uses ``tau_model``.

    Raises:
        InputError: no recordings, an unknown target, a recording without the target,
            wrench frames that differ, ``base``/``tau_model`` of the wrong length.
        FeatureSpecMismatch, NonFiniteError, ShapeError: from the features or the targets.
    """
    recs = list(recordings)
    if not recs:
        raise InputError("no recordings given; pass at least one", field="recordings")
    if target not in TARGETS:
        raise InputError(f"target must be one of {', '.join(TARGETS)}, got {target!r}",
                         field="target")  # fmt: skip
    if (target == "custom") != (custom is not None):
        raise InputError('custom= goes with target="custom" (and target_names=)',
                         field="custom")  # fmt: skip
    if custom is not None:
        if target_names is None or not all(isinstance(n, str) for n in target_names):
            raise InputError("a custom target needs target_names= (one string per column)",
                             field="target_names")  # fmt: skip
    for name, extra in (("base", base), ("tau_model", tau_model), ("custom", custom)):
        if extra is not None and len(extra) != len(recs):
            raise InputError(f"{name} must hold one array per recording ({len(recs)}), got "
                             f"{len(extra)}", field=name)  # fmt: skip
    frames = {r.ft_frame for r in recs} if target == "wrench" else set()
    if len(frames) > 1:
        raise InputError(f"the recordings' F/T frames differ: {sorted(map(str, frames))}",
                         field="recordings")  # fmt: skip
    Xs, Ys, Bs, Ts, Rs, ts = [], [], [], [], [], []
    for i, rec in enumerate(recs):
        X, k = spec.build(rec, tau_model=None if tau_model is None else tau_model[i])
        value = {"tau_ext": rec.tau_ext, "wrench": rec.wrench,
                 "custom": None if custom is None else custom[i]}[target]  # fmt: skip
        if value is None:
            raise InputError(
                f"recording {i} has no {target!r} target"
                + (" (true τ_ext exists only in simulation)" if target == "tau_ext" else ""),
                field="target",
            )
        width = {"tau_ext": spec.nv, "wrench": 6,
                 "custom": len(target_names or ())}[target]  # fmt: skip
        truth = as_float_array(value, f"recording {i} {target}", shape=(len(rec), width))[k]
        Xs.append(X)
        Ts.append(truth)
        if base is not None:
            b = as_float_array(base[i], f"base[{i}]", shape=(len(rec), width))[k]
            Bs.append(b)
            Ys.append(truth - b)
        else:
            Ys.append(truth)
        Rs.append(np.full(len(k), i))
        ts.append(np.asarray(rec.t)[k])
    names = {"tau_ext": spec.joint_names, "wrench": _WRENCH_NAMES,
             "custom": tuple(target_names or ())}[target]  # fmt: skip
    frame = next(iter(frames)) if frames else None
    return TrainingSet(spec, target, tuple(names), frame, np.vstack(Xs), np.vstack(Ys),
                       np.vstack(Bs) if base is not None else None, np.vstack(Ts),
                       np.concatenate(Rs), np.concatenate(ts))  # fmt: skip


def _fractions(fractions: Sequence[float]) -> tuple[float, float, float]:
    f = tuple(float(x) for x in fractions)
    if len(f) != 3 or any(not (0.0 <= x <= 1.0) for x in f) or abs(sum(f) - 1.0) > 1e-9:
        raise InputError(
            f"fractions must be three numbers in [0, 1] summing to 1 (train, validation, "
            f"test), got {fractions!r}",
            field="fractions",
        )
    return f[0], f[1], f[2]


def split_by_recording(
    data: TrainingSet, fractions: Sequence[float] = (0.7, 0.15, 0.15), *, seed: int = 0
) -> tuple[TrainingSet, TrainingSet, TrainingSet]:
    """Train / validation / test sets of whole recordings (shuffled by ``seed``).

    The counts are rounded by largest remainders; every part with a positive fraction gets
    at least one recording.

    Raises:
        InputError: bad fractions; fewer recordings than parts to fill.
    """
    f = _fractions(fractions)
    ids = np.unique(data.recording)
    need = sum(x > 0 for x in f)
    if len(ids) < need:
        raise InputError(
            f"{len(ids)} recording(s) cannot fill {need} parts by recording; use "
            "split_in_time or give more recordings",
            field="data",
        )
    order = np.random.default_rng(seed).permutation(ids)
    # largest remainders, then at least one recording for every part with a fraction > 0
    exact = [x * len(ids) for x in f]
    counts = [int(np.floor(e)) for e in exact]
    for i in np.argsort([c - e for c, e in zip(counts, exact, strict=True)], kind="stable"):
        if sum(counts) < len(ids):
            counts[int(i)] += 1
    for i in range(3):
        if f[i] > 0 and counts[i] == 0:
            counts[i] = 1
            counts[int(np.argmax(counts))] -= 1
    n_train, n_val = counts[0], counts[1]
    parts = np.split(order, [n_train, n_train + n_val])
    sets = [data.subset(np.isin(data.recording, p)) for p in parts]
    return sets[0], sets[1], sets[2]


def split_in_time(
    data: TrainingSet, fractions: Sequence[float] = (0.7, 0.15, 0.15)
) -> tuple[TrainingSet, TrainingSet, TrainingSet]:
    """Each recording cut into three blocks in time (train first), with guard gaps.

    At each cut, ``span + 1`` rows are dropped (span = the features' history reach), so no
    feature vector of one block shares a sample with another block.

    Raises:
        InputError: bad fractions; a recording too short to cut.
    """
    f = _fractions(fractions)
    gap = data.spec.span + 1
    parts: list[list[np.ndarray]] = [[], [], []]
    for i in np.unique(data.recording):
        rows = np.flatnonzero(data.recording == i)
        rows = rows[np.argsort(data.t[rows], kind="stable")]
        n = len(rows)
        c1, c2 = round(f[0] * n), round((f[0] + f[1]) * n)
        if n - 2 * gap < 3:
            raise InputError(f"recording {i} has {n} rows: too few to cut in three with "
                             f"gaps of {gap}", field="data")  # fmt: skip
        parts[0].append(rows[: max(c1 - gap, 0)])
        parts[1].append(rows[min(c1, n) : max(c2 - gap, c1)])
        parts[2].append(rows[min(c2, n) :])
    sets = [data.subset(np.concatenate(p)) for p in parts]
    return sets[0], sets[1], sets[2]
