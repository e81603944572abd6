"""forcesense's per-sample and batch cores: compiled C++ over Pinocchio, or NumPy.

:func:`observer_core` builds the arithmetic of a
:class:`~forcesense.sensorless.estimation.observer.MomentumObserver` (its state r, p, u and
the per-sample step, plus a batch replay): the compiled ``_fast`` module when it was built and
matches the running Pinocchio, else :class:`~forcesense._core.numpy_core.NumpyObserver`. The
Python estimator stays the API and does the checks; the two cores agree to ≤ 1e-12 N·m (the
NumPy one gives the pre-core results bit for bit).

``FORCESENSE_CORE=numpy`` in the environment picks the NumPy core (``=compiled`` requires the
compiled one and raises when it is not there). :data:`BACKEND` says which one runs and
:data:`BACKEND_REASON` why.
"""

from __future__ import annotations

import importlib
import math
import os
from typing import Any

import numpy as np
import pinocchio as pin

from forcesense._core.numpy_core import NumpyObserver
from forcesense._validate import FloatArray
from forcesense.errors import InputError

__all__ = [
    "BACKEND",
    "BACKEND_REASON",
    "INTERFACE",
    "default_threads",
    "detector_core",
    "lowpass_exact",
    "lowpass_series",
    "monitor_core",
    "play_series",
    "point_force_core",
    "observer_core",
]

INTERFACE = 7  # the compiled module's interface this Python code expects (fast.cpp says its own)


def _load() -> tuple[Any, str]:
    choice = os.environ.get("FORCESENSE_CORE", "auto").strip().lower()
    if choice not in ("auto", "numpy", "compiled"):
        raise InputError(
            f"FORCESENSE_CORE must be auto, numpy or compiled, got {choice!r}",
            field="FORCESENSE_CORE",
        )
    if choice == "numpy":
        return None, "FORCESENSE_CORE=numpy"
    try:
        _fast = importlib.import_module("forcesense._core._fast")  # the C++ extension
    except ImportError as exc:
        reason = f"the compiled core is not built ({exc}); reinstall with a C++ compiler"
    else:
        if getattr(_fast, "INTERFACE", None) != INTERFACE:
            reason = "the compiled core is from another version of forcesense: reinstall it"
        elif _fast.PINOCCHIO_VERSION == pin.__version__:
            return _fast, f"compiled against Pinocchio {_fast.PINOCCHIO_VERSION}"
        else:
            reason = (f"the compiled core was built against Pinocchio "
                      f"{_fast.PINOCCHIO_VERSION}, this is {pin.__version__}: reinstall "
                      "forcesense")  # fmt: skip
    if choice == "compiled":
        raise InputError(f"FORCESENSE_CORE=compiled but {reason}", field="FORCESENSE_CORE")
    return None, reason


_FAST, BACKEND_REASON = _load()
BACKEND = "numpy" if _FAST is None else "compiled"


def default_threads() -> int:
    """The cores this process may use (its CPU affinity), for the batch replays."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def observer_core(
    model: pin.Model, gravity_model: pin.Model, gain: FloatArray, backend: str | None = None
) -> Any:
    """The momentum observer's core for ``model`` (see the module docstring).

    Args:
        model: the robot's Pinocchio model.
        gravity_model: the model whose generalized gravity is subtracted (a payload added).
        gain: (nv,) K_O [1/s].
        backend: "compiled" or "numpy" (default :data:`BACKEND`).

    Raises:
        InputError: "compiled" asked for where it is not available.
    """
    use = BACKEND if backend is None else backend
    k = np.ascontiguousarray(gain, dtype=float)
    if use == "compiled":
        if _FAST is None:
            raise InputError(f"no compiled core: {BACKEND_REASON}", field="backend")
        return _FAST.Observer(model.saveToString(), gravity_model.saveToString(), k)
    if use != "numpy":
        raise InputError(f"backend must be 'compiled' or 'numpy', got {use!r}", field="backend")
    return NumpyObserver(model, gravity_model, k)


def detector_core(backend: str | None = None, **settings: Any) -> Any:
    """The collision detector's compiled steady step, or None with the NumPy backend.

    Args:
        backend: "compiled" or "numpy" (default :data:`BACKEND`).
        settings: model (a Pinocchio model for the model features, or None), nv, c_rows
            ((rows, nv) threshold coefficients), release_time, abs_pi and mass_on_com ((10·nv,)
            or empty), still_velocity (NaN: off), baseline_time, still_grace, still_thr (nv,),
            onset_fraction, debounce, localizer (bool), state_cls (CollisionState).

    Raises:
        InputError: "compiled" asked for where it is not available, or an unknown backend.
    """
    use = BACKEND if backend is None else backend
    if use == "numpy":
        return None
    if use != "compiled":
        raise InputError(f"backend must be 'compiled' or 'numpy', got {use!r}", field="backend")
    if _FAST is None:
        raise InputError(f"no compiled core: {BACKEND_REASON}", field="backend")
    model = settings["model"]
    empty = np.zeros(0)
    return _FAST.Detector(
        "" if model is None else model.saveToString(), int(settings["nv"]),
        np.ascontiguousarray(settings["c_rows"], dtype=float), float(settings["release_time"]),
        np.ascontiguousarray(settings.get("abs_pi", empty), dtype=float),
        np.ascontiguousarray(settings.get("mass_on_com", empty), dtype=float),
        float(settings["still_velocity"]), float(settings["baseline_time"]),
        float(settings["still_grace"]), np.ascontiguousarray(settings["still_thr"], dtype=float),
        float(settings["onset_fraction"]), int(settings["debounce"]),
        bool(settings["localizer"]), settings["state_cls"],
    )  # fmt: skip


def point_force_core(
    model: pin.Model, frame_id: int, rows: list[int], damping: float | None, rtol: float,
    max_std: float | None, noise: FloatArray | None, big: float, weighted: bool,
) -> Any:  # fmt: skip
    """The batch contact-wrench solve at ``frame_id`` of ``model`` (compiled), or None.

    Args:
        model: the model holding the contact frame.
        frame_id: the contact frame.
        rows: the estimated components, indices into [f; m] (0, 1, 2: a point force).
        damping: λ ≥ 0 of the damped solve, or None: adaptive (always the SVD).
        rtol: the relative singular-value threshold.
        max_std: the noise threshold [N, N·m], or None.
        noise: the configured torque noise, a std (nv,) [N·m] or a covariance (nv, nv)
            [N²·m²] (for the samples that state none), or None.
        big: its largest std along any direction [N·m] (NaN without noise).
        weighted: a weighted solve (each joint by 1/σ).
    """
    if _FAST is None:
        return None
    std, cov = np.zeros(0), np.zeros(0)
    if noise is not None:
        std = np.sqrt(np.diagonal(noise)) if noise.ndim == 2 else noise
        cov = noise if noise.ndim == 2 else cov
    return _FAST.PointForce(
        model.saveToString(), int(frame_id), list(rows),
        0.0 if damping is None else float(damping), float(rtol) ** 2, float(rtol),
        math.nan if max_std is None else float(max_std), damping is None,
        np.ascontiguousarray(cov, dtype=float), np.ascontiguousarray(std, dtype=float),
        float(big), bool(weighted),
    )  # fmt: skip


def lowpass_series(h: FloatArray, tc: float, x: FloatArray, y0: FloatArray) -> FloatArray:
    """y_k = a_k·y_{k−1} + (1 − a_k)·x_k, a_k = exp(−h_k/max(tc, h_k)), from y_{−1} = y0.

    Args:
        h: (N,) intervals [s].
        tc: the time constant [s].
        x: (N, n) inputs.
        y0: (n,) the output before the first sample.

    Returns:
        (N, n) outputs, those of the per-sample rule (compiled where built).
    """
    h, x, y0 = (np.ascontiguousarray(v, dtype=float) for v in (h, x, y0))
    if _FAST is not None:
        return np.asarray(_FAST.lowpass_series(h, float(tc), x, y0))
    out, y = np.empty_like(x), y0.copy()
    for k, hk in enumerate(h.tolist()):
        a = math.exp(-hk / max(tc, hk))
        y = a * y + (1.0 - a) * x[k]
        out[k] = y
    return out


def lowpass_exact(
    h: FloatArray, omega: float, u: FloatArray, y0: FloatArray, h0: float, b0: float
) -> tuple[FloatArray, float, float]:
    """The velocity filter's per-sample rule over a batch (``LowPass.propose``/``accept``).

    y_k = y_{k−1} + b·(u_k − y_{k−1}), b = −expm1(−ω·h_k), recomputed where h_k differs from
    the last interval (h0, with its b0).

    Args:
        h: (N,) intervals [s].
        omega: ω [rad/s].
        u: (N, n) inputs.
        y0: (n,) the state.
        h0: the last interval [s].
        b0: its factor.

    Returns:
        (Y (N, n), the last interval, its factor), those of the per-sample rule.
    """
    h, u, y0 = (np.ascontiguousarray(v, dtype=float) for v in (h, u, y0))
    if _FAST is not None:
        Y, hl, b = _FAST.lowpass_exact(h, float(omega), u, y0, float(h0), float(b0))
        return np.asarray(Y), float(hl), float(b)
    out, y, hl, b = np.empty_like(u), y0.copy(), h0, b0
    for k, hk in enumerate(h.tolist()):
        if hk != hl:
            hl, b = hk, -math.expm1(-omega * hk)
        y = y + b * (u[k] - y)
        out[k] = y
    return out, hl, b


def play_series(q: FloatArray, d: float, y0: FloatArray) -> FloatArray:
    """The play operator y_k = min(max(y_{k−1}, q_k − d), q_k + d) over (N, n) q, from y0."""
    q, y0 = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(y0, dtype=float)
    if _FAST is not None:
        return np.asarray(_FAST.play_series(q, float(d), y0))
    out, y = np.empty_like(q), y0
    for k in range(len(q)):
        y = np.minimum(np.maximum(y, q[k] - d), q[k] + d)
        out[k] = y
    return out


def monitor_core(observer: Any, detector: Any, point: Any, state_cls: type,
                 wrench_cls: type) -> Any:  # fmt: skip
    """ContactMonitor's fused per-sample step over compiled parts (None in NumPy).

    Args:
        observer: the observer's compiled core.
        detector: the detector's compiled core, or None (no detector).
        point: the point-force core, or None (no contact point).
        state_cls: MonitorState.
        wrench_cls: ContactWrenchEstimate.
    """
    if _FAST is None:
        return None
    return _FAST.Monitor(observer, detector, point, state_cls, wrench_cls)
