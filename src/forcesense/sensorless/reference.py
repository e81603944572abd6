"""Scoring a force estimate against a reference F/T sensor: bias, contact, the error table.

The reference (an F/T reading put into forcesense's convention by its mount,
:mod:`forcesense.io.logs.mount`) has a bias. It is removed on a **quiet interval** found from
the reference itself, never from the estimate (:func:`quiet_interval`): the first ``settle``
seconds set the rest level and its noise (median, median absolute deviation); contact starts
where the force leaves the rest level by more than ``k`` noise levels (at least
``min_threshold``); the quiet interval runs from the start to ``margin`` seconds before
that. A reference that never leaves its rest level is quiet throughout (no contact samples).

:func:`force_error_table` scores an estimate (and a controller's own estimate beside it) on
the same samples: RMSE per axis and RMS length of the error vector (``norm``) [N], over all
valid samples and over the contact samples, **tared** (the estimate's mean over the quiet
interval removed, as the reference's bias is) and **as estimated**.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError

__all__ = ["force_error_table", "quiet_interval"]


def quiet_interval(t: FloatArray, force: FloatArray, *, settle: float = 0.5, k: float = 8.0,
                   min_threshold: float = 1.0, margin: float = 0.25
                   ) -> tuple[float, float, float]:  # fmt: skip
    """(start [s], end [s], contact threshold [N]) of the reference's no-contact interval.

    Args:
        t: (N,) time [s].
        force: (N, 3) the reference's force, bias included [N] (NaN rows are ignored).
        settle: the head that sets the rest level and noise [s].
        k: the contact threshold in noise levels [-].
        min_threshold: the smallest contact threshold [N].
        margin: the interval ends this long before the first contact [s].

    Raises:
        InputError: fewer than ``settle`` seconds before the first contact.
    """
    t = np.asarray(t, float)
    f = np.asarray(force, float)
    ok = np.all(np.isfinite(f), axis=1)
    if not ok.any():
        raise InputError("the reference has no finite sample", field="reference")
    tt, ff = t[ok], f[ok]
    head = tt < tt[0] + settle
    rest = np.median(ff[head], axis=0)
    dev = np.linalg.norm(ff[head] - rest, axis=1)
    noise = 1.4826 * float(np.median(np.abs(dev - np.median(dev))))  # robust: a push may start
    thr = max(float(min_threshold), k * noise)
    out = np.flatnonzero(np.linalg.norm(ff - rest, axis=1) > thr)
    if len(out) == 0:
        return float(tt[0]), float(tt[-1]), thr
    end = float(tt[out[0]]) - margin
    if end - tt[0] < settle:
        raise InputError(
            f"the reference leaves its rest level at {tt[out[0]]:.2f} s, less than "
            f"{settle + margin:g} s after its start: no contact-free interval to take its bias "
            "from; record a still, contact-free second first, or compare without a reference "
            "(--no-reference)",
            field="reference",
        )
    return float(tt[0]), end, thr


def _rms(e: FloatArray) -> dict[str, Any]:
    if len(e) == 0:
        return {"axes": [float("nan")] * 3, "norm": float("nan")}
    return {"axes": np.sqrt(np.mean(e**2, axis=0)).tolist(),
            "norm": float(np.sqrt(np.mean(np.sum(e**2, axis=1))))}  # fmt: skip


def force_error_table(t: FloatArray, estimate_world: FloatArray, valid: FloatArray,
                      reference: FloatArray, R_world_reference: FloatArray, *,
                      controller_world: FloatArray | None = None) -> dict[str, Any]:  # fmt: skip
    """The error table of a force estimate against a reference (module docstring).

    Args:
        t: (N,) time [s].
        estimate_world: (N, 3) the estimated force, world axes [N].
        valid: (N,) the estimate's usable samples (e.g. the observer settled).
        reference: (N, 3) the reference force in its own (mounted) frame's axes, our sign,
            bias included [N]; NaN where it does not cover the recording.
        R_world_reference: (N, 3, 3) that frame's orientation in world.
        controller_world: (N, 3) a controller's own estimate, world axes, our sign [N]:
            scored the same way on the same samples.

    Returns:
        JSON-ready: ``quiet_interval_s``, ``contact_threshold_N``, ``bias_N`` (reference
        axes), ``samples`` (``all``, ``contact``) and ``errors``:
        ``{estimate: {"tared" | "as_estimated": {"all" | "contact": {"axes", "norm"}}}}``
        for ``forcesense`` (and ``controller``) [N, world axes]; ``ratio`` forcesense /
        controller of the norms where there is a controller; ``reference_constant``: the
        reading never changes (an absent sensor: the errors are the phantom force).
    """
    t = np.asarray(t, float)
    ref = np.asarray(reference, float)[:, :3]
    t0, t1, thr = quiet_interval(t, ref)
    quiet = (t >= t0) & (t <= t1) & np.all(np.isfinite(ref), axis=1)
    bias = ref[quiet].mean(axis=0)
    R = np.asarray(R_world_reference, float)
    truth = np.einsum("nij,nj->ni", R, ref - bias)
    ok = np.asarray(valid, bool) & np.all(np.isfinite(truth), axis=1)
    ests = {"forcesense": np.asarray(estimate_world, float)[:, :3]}
    if controller_world is not None:
        ests["controller"] = np.asarray(controller_world, float)[:, :3]
    for e in ests.values():
        ok &= np.all(np.isfinite(e), axis=1)
    if not (ok & quiet).any():
        raise InputError(f"no valid estimate in the reference's quiet interval {t0:.2f}–"
                         f"{t1:.2f} s to tare on", field="reference")  # fmt: skip
    contact = ok & (np.linalg.norm(ref - bias, axis=1) > thr)
    errors: dict[str, Any] = {}
    for name, e in ests.items():
        tare = e[ok & quiet].mean(axis=0)
        errors[name] = {
            kind: {sel: _rms((x - truth)[mask]) for sel, mask in (("all", ok),
                                                                  ("contact", contact))}
            for kind, x in (("tared", e - tare), ("as_estimated", e))
        }  # fmt: skip
        errors[name]["tare_N"] = tare.tolist()
    out: dict[str, Any] = {
        "axes": "world", "quiet_interval_s": [t0, t1], "contact_threshold_N": thr,
        "bias_N": bias.tolist(), "samples": {"all": int(ok.sum()), "contact": int(contact.sum())},
        "errors": errors,
    }  # fmt: skip
    finite = ref[np.all(np.isfinite(ref), axis=1)]
    # a reading that never changes: the sensor is absent or reads no load; the errors are then
    # the estimates' phantom force
    out["reference_constant"] = bool(np.all(np.ptp(finite, axis=0) == 0.0))
    if "controller" in errors:
        out["ratio"] = {
            kind: {sel: errors["forcesense"][kind][sel]["norm"]
                   / errors["controller"][kind][sel]["norm"] for sel in ("all", "contact")}
            for kind in ("tared", "as_estimated")
        }  # fmt: skip
    return out
