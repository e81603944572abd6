"""Identifying a :class:`~forcesense.robot.drive.DriveModel` from free-space recordings.

With no contact (τ_ext ≈ 0) the drive delivers exactly the rigid-body torque, so per joint j

    k_j·i_j − f_c,j·s(q̇_j) − f_v,j·q̇_j [− (f_s,j − f_c,j)·exp(−(q̇_j/v_s,j)²)·s(q̇_j)] = τ_model,j

with τ_model = RNEA(q, q̇, q̈) of the nominal robot model. q, q̇, q̈ and i pass through one
zero-phase low-pass (:mod:`.filtering`; q̈ is differentiated from q̇ unless recorded); the
friction columns, non-linear in q̇, are built from the raw q̇ and then filtered alike (parallel
filtering, :mod:`.friction`), so both sides of the equation see the same linear filter. Edge
samples are dropped, and so are each joint's standstill samples (|q̇_j| < ``min_speed``, where
friction is set-valued and no velocity model fits). The equation is linear in
[k, f_c, f_v, f_s − f_c]; it is solved per joint by least squares with the current as the output
(``i = τ_model/k + F(q̇)·θ/k``, so that current noise does not bias the gain), and the Stribeck
velocity v_s, the only non-linear parameter, by a 1-D search (log grid, then a bounded
refinement) on the residual. Uncertainties are GUM Type A (:mod:`._lsq`: residual scatter,
inflated for serially correlated residuals, propagated to k = 1/a and θ). With
``inertial=True`` the base inertial parameters are identified jointly
(:mod:`.identify_inertial`, :mod:`.base_params`), one reference gain fixing the scale.

Before fitting, :func:`~forcesense.robot.excitation.check_excitation` refuses joints that did
not move enough (and joints with fewer than 20 samples above ``min_speed``), and after it,
joints whose gain stays uncertain (model torque too small next to the residual) are refused by
name. By default a refusal raises :class:`~forcesense.errors.ObservabilityError`; with
``refused="leave_out"`` or ``"fix_gain"`` the identification falls back on the caller's prior
gains (``nominal_gains``) for the refused joints, identifies what the data can identify, and
reports the refused joints and why in :attr:`DriveIdentification.refused
<forcesense.robot.identify_result.DriveIdentification.refused>`: see :func:`identify_drive`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ObservabilityError
from forcesense.recording import Recording
from forcesense.robot.base_params import base_parameter_map, base_regressor
from forcesense.robot.drive import DEFAULT_V_EPS
from forcesense.robot.excitation import check_excitation, inverse_dynamics_series
from forcesense.robot.filtering import DEFAULT_CUTOFF
from forcesense.robot.fit_stats import (
    FRICTION_MODELS,
    BaseParameters,
    JointFit,
    TorqueComparison,
    compare_torques,
)
from forcesense.robot.friction import Stacked, fit_joint, friction_regressors
from forcesense.robot.identify_inertial import JointBlock, solve_inertial
from forcesense.robot.identify_result import DriveIdentification
from forcesense.robot.model import RobotModel

__all__ = [
    "DEFAULT_PRIOR_REL_STD",
    "FRICTION_MODELS",
    "REFUSAL_MODES",
    "BaseParameters",
    "DriveIdentification",
    "JointFit",
    "TorqueComparison",
    "compare_torques",
    "friction_regressors",
    "identify_drive",
]

REFUSAL_MODES = ("raise", "leave_out", "fix_gain")
DEFAULT_PRIOR_REL_STD = 0.25  # stated relative uncertainty of a gain taken from its prior
MIN_MOVING_SAMPLES = 20  # fewest samples above min_speed per identified joint


def identify_drive(
    recordings: Recording | Sequence[Recording],
    robot: RobotModel,
    *,
    signal: str = "current",
    friction: str = "viscous",
    cutoff: float | None = DEFAULT_CUTOFF,
    v_eps: float = DEFAULT_V_EPS,
    joints: Sequence[str] | None = None,
    fixed_gains: ArrayLike | None = None,
    nominal_gains: ArrayLike | None = None,
    min_speed: float | None = None,
    inertial: bool = False,
    scale_joint: str | None = None,
    min_velocity_span: float = 0.2,
    min_reversals: int = 2,
    max_gain_rel_std: float = 0.05,
    use_recorded_ddq: bool = True,
    refused: str = "raise",
    prior_rel_std: float | ArrayLike = DEFAULT_PRIOR_REL_STD,
) -> DriveIdentification:
    """Identify gains and friction (and optionally base inertials) from free-space motion.

    Args:
        recordings: one or more free-space recordings of ``robot`` (joints matched by name).
        robot: the nominal model whose RNEA gives τ_model.
        signal: ``"current"`` [A] (gains identified) or ``"tau"`` [N·m] (measured joint
            torques: gains fixed at 1, friction identified).
        friction: ``"none"``, ``"viscous"`` (Coulomb + viscous) or ``"stribeck"``.
        cutoff: zero-phase low-pass cutoff for every signal [Hz]; None for no filtering.
        v_eps: smooth-sign velocity of the model [rad/s].
        joints: joints to identify (default all); the others keep ``fixed_gains`` or
            ``nominal_gains`` and no friction.
        fixed_gains: (nv,) known gains [N·m/A], NaN for "identify this one".
        nominal_gains: (nv,) prior gains: for joints left out, and the scale reference of
            ``inertial``.
        min_speed: standstill threshold [rad/s] (default 2·v_eps).
        inertial: also identify the base inertial parameters.
        scale_joint: with ``inertial``, the joint whose gain fixes the torque scale (default
            the free joint of largest model torque); its value is ``nominal_gains`` if given,
            else the gain identified against the nominal model.
        min_velocity_span: smallest accepted velocity span per joint [rad/s]
            (:func:`~forcesense.robot.excitation.check_excitation`).
        min_reversals: fewest accepted direction reversals per joint.
        max_gain_rel_std: largest accepted relative standard uncertainty of a gain.
        use_recorded_ddq: use recorded q̈ when present instead of differentiating.
        refused: what to do with the joints the data cannot identify (too little excitation,
            too few samples above ``min_speed``, or a gain whose relative uncertainty exceeds
            ``max_gain_rel_std``):

            * ``"raise"`` (default): raise :class:`~forcesense.errors.ObservabilityError`
              naming them;
            * ``"leave_out"``: leave them out as if not in ``joints``: their gain is their
              ``fixed_gains`` or ``nominal_gains`` value, with no friction model;
            * ``"fix_gain"``: a joint whose gain is undetermined keeps its ``nominal_gains``
              value, as if given in ``fixed_gains``, and its friction is identified at that
              gain; joints that moved too little are left out as with ``"leave_out"``.

            Either fallback needs a prior gain for every joint whose gain is free:
            ``nominal_gains`` is then required (with ``inertial`` it also fixes the scale, see
            ``scale_joint``). The result's ``refused`` maps each refused joint to the reason
            (also stored in ``drive.metadata["refused"]``); the other joints are identified
            exactly as if the refused ones had been left out or fixed by the caller.
        prior_rel_std: the relative standard uncertainty stated for a gain that fell back on
            its ``nominal_gains`` prior, one value or (nv,) (default 0.25: a datasheet-like
            value, not a fit); it
            is the joint's entry of :attr:`DriveIdentification.gains_std` and of
            ``drive.metadata["priors"]``.

    Raises:
        InputError: unknown friction model, signal or ``refused`` mode, missing signal, no
            gain for a joint left out, ``refused`` other than ``"raise"`` without
            ``nominal_gains``. RecordingError: recordings without the robot's joints.
        ObservabilityError: too little excitation or undetermined gains (names the joints),
            with ``refused="raise"``; with the other modes, only when every joint is refused.
    """
    if friction not in FRICTION_MODELS:
        raise InputError(
            f"friction must be one of {FRICTION_MODELS}, got {friction!r}", field="friction"
        )
    if refused not in REFUSAL_MODES:
        raise InputError(
            f"refused must be one of {REFUSAL_MODES}, got {refused!r}", field="refused"
        )
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise InputError("give at least one recording", field="recordings")
    nv, names = robot.nv, robot.joint_names
    fixed = (
        np.full(nv, np.nan)
        if fixed_gains is None
        else as_float_array(fixed_gains, "fixed_gains", shape=(nv,), finite=False)
    )
    if signal == "tau" and fixed_gains is None:
        fixed = np.ones(nv)
    nominal = (
        None
        if nominal_gains is None
        else as_float_array(nominal_gains, "nominal_gains", shape=(nv,))
    )
    sel = list(names) if joints is None else list(joints)
    unknown = [j for j in sel if j not in names]
    if unknown:
        raise InputError(
            f"unknown joints {unknown}; {robot.name} has {list(names)}", field="joints"
        )
    use = np.array([n in sel for n in names])
    for left in np.flatnonzero(~use):
        if np.isnan(fixed[left]):
            if nominal is None:
                raise InputError(
                    f"joint {names[left]} is left out: give its gain in "
                    "nominal_gains or fixed_gains",
                    field="nominal_gains",
                )
            fixed[left] = nominal[left]
    if refused != "raise" and nominal is None and np.any(np.isnan(fixed)):
        raise InputError(
            f"refused={refused!r} falls back on a prior gain for the joints it refuses: give "
            "nominal_gains (or fix every gain with fixed_gains)",
            field="nominal_gains",
        )
    prior = fixed.copy() if nominal is None else nominal
    free_gain = np.isnan(fixed)  # gains the caller left to the data
    min_speed = 2 * v_eps if min_speed is None else float(min_speed)
    data = Stacked(recs, robot, signal, cutoff, use_recorded_ddq)
    q, dq, ddq, cur = data.q, data.dq, data.ddq, data.i
    excitation = check_excitation(
        dq[:, use],
        [n for n, u in zip(names, use, strict=True) if u],
        min_velocity_span=min_velocity_span,
        min_reversals=min_reversals,
        v_eps=v_eps,
    )
    if refused == "raise":
        excitation.raise_if_poor()
    refusals = {
        je.name: f"too little excitation (velocity span {je.velocity_span:.3g} rad/s, "
        f"{je.reversals} reversals; need {excitation.min_velocity_span:g} rad/s and "
        f"{excitation.min_reversals})"
        for je in excitation.joints
        if not je.ok
    }
    moving = np.abs(dq) >= min_speed
    for j in range(nv):
        n_moving = int(moving[:, j].sum())
        if not use[j] or names[j] in refusals or n_moving >= MIN_MOVING_SAMPLES:
            continue
        if refused == "raise":
            raise ObservabilityError(
                f"joint {names[j]} moved faster than min_speed = "
                f"{min_speed:g} rad/s in only {n_moving} samples",
                unobservable=[names[j]],
            )
        refusals[names[j]] = (
            f"too little motion (only {n_moving} samples faster than min_speed = "
            f"{min_speed:g} rad/s; need {MIN_MOVING_SAMPLES})"
        )
    for j in (names.index(name) for name in refusals):  # left out, at their fixed or prior gain
        use[j] = False
        fixed[j] = prior[j] if np.isnan(fixed[j]) else fixed[j]
    tau_model = inverse_dynamics_series(robot, q, dq, ddq)
    vstrib = np.full(nv, np.nan)

    def fit(j: int) -> JointFit:
        gain = None if np.isnan(fixed[j]) else float(fixed[j])
        fr = friction if use[j] else "none"
        rows = moving[:, j] if use[j] else np.ones(len(dq), bool)
        res, vs = fit_joint(data, j, rows, tau_model[rows, j], gain, fr, v_eps)
        vstrib[j] = np.nan if vs is None else vs
        return JointFit.from_lsq(
            names[j],
            bool(use[j]),
            gain,
            fr,
            res,
            cur[rows, j],
            dq[rows, j],
            tau_model[rows, j],
            vs,
            v_eps,
        )

    first = [fit(j) for j in range(nv)]
    while True:  # each pass fixes at least one more gain, so at most nv passes
        fits, base = first, None
        if inertial:
            fits, base = _inertial(
                robot,
                first,
                data,
                use,
                fixed,
                nominal,
                friction,
                v_eps,
                vstrib,
                min_speed,
                scale_joint,
            )
        bad = _undetermined_gains(fits, max_gain_rel_std)
        if not bad:
            break
        if refused == "raise":
            raise _undetermined_gains_error(bad, max_gain_rel_std)
        for f in bad:
            j = names.index(f.name)
            refusals[f.name] = (
                f"gain undetermined (relative uncertainty {f.std[0] / abs(f.estimates[0]):.2g} "
                f"> {max_gain_rel_std:g}; model torque RMS {f.model_torque_rms:.3g} N·m, fit "
                f"residual RMS {f.residual_rms:.3g} N·m)"
            )
            fixed[j] = prior[j]
            use[j] = use[j] and refused == "fix_gain"
            first[j] = fit(j)
    if refusals and not any(f.identified for f in fits):
        raise ObservabilityError(
            "every joint was refused, nothing left to identify: "
            + "; ".join(f"{k}: {v}" for k, v in refusals.items()),
            unobservable=list(refusals),
        )
    metadata: dict[str, Any] = {
        "robot": robot.name,
        "signal": signal,
        "cutoff": cutoff,
        "friction": friction,
        "inertial": inertial,
        "recordings": len(recs),
    }
    rel = np.broadcast_to(np.asarray(prior_rel_std, dtype=float), (nv,))
    prior_std = {
        name: float(rel[names.index(name)] * abs(prior[names.index(name)]))
        for name in refusals
        if free_gain[names.index(name)]
    }
    if refusals:
        metadata["refused"] = dict(refusals)
    if prior_std:
        metadata["priors"] = {
            n: {"gain": float(prior[names.index(n)]), "std": prior_std[n]} for n in prior_std
        }
    drive = DriveIdentification.drive_from_fits(fits, v_eps, friction, metadata)
    return DriveIdentification(
        drive,
        tuple(fits),
        excitation,
        robot.name,
        signal,
        cutoff,
        friction,
        base,
        len(q),
        len(recs),
        min_speed,
        refusals,
        prior_std,
    )


def _undetermined_gains(fits: list[JointFit], max_gain_rel_std: float) -> list[JointFit]:
    """The identified joints whose free gain is more uncertain than ``max_gain_rel_std``."""
    return [
        f
        for f in fits
        if f.identified
        and f.gain_free
        and not (abs(f.std[0]) <= max_gain_rel_std * abs(f.estimates[0]))
    ]


def _undetermined_gains_error(bad: list[JointFit], max_gain_rel_std: float) -> ObservabilityError:
    detail = "; ".join(
        f"{f.name}: k = {f.estimates[0]:.4g} ± {f.std[0]:.2g} N·m/A, model "
        f"torque RMS {f.model_torque_rms:.3g} N·m, residual RMS "
        f"{f.residual_rms:.3g} N·m"
        for f in bad
    )
    return ObservabilityError(
        f"the gains of {', '.join(f.name for f in bad)} are undetermined (relative "
        f"uncertainty above {max_gain_rel_std:g}: {detail}): the model torque of these "
        "joints varies too little next to friction and noise; move them faster or against "
        "gravity (a payload helps), fix their gains (fixed_gains=...), leave them out "
        "(joints=..., with nominal_gains), or let identify_drive do either with their "
        "nominal_gains (refused='fix_gain' or 'leave_out')",
        unobservable=[f.name for f in bad],
    )


def _inertial(
    robot: RobotModel,
    fits: list[JointFit],
    data: Stacked,
    use: np.ndarray,
    fixed: FloatArray,
    nominal: FloatArray | None,
    friction: str,
    v_eps: float,
    vstrib: FloatArray,
    min_speed: float,
    scale_joint: str | None,
) -> tuple[list[JointFit], BaseParameters]:
    names = robot.joint_names
    q, dq, ddq, cur = data.q, data.dq, data.ddq, data.i
    bmap = base_parameter_map(robot)
    Yb = base_regressor(robot, bmap, q, dq, ddq)
    gains = np.array(fixed)
    reference = "fixed gains"
    if np.any(np.isnan(gains)):
        free = [j for j in range(robot.nv) if np.isnan(gains[j])]
        if scale_joint is None:
            j_ref = max(free, key=lambda j: fits[j].model_torque_rms)
        elif scale_joint in names and names.index(scale_joint) in free:
            j_ref = names.index(scale_joint)
        else:
            raise InputError(
                f"scale_joint must be one of the identified joints {[names[j] for j in free]}",
                field="scale_joint",
            )
        if nominal is not None:
            gains[j_ref] = nominal[j_ref]
            reference = f"gain of {names[j_ref]} fixed at its nominal {gains[j_ref]:.6g} N·m/A"
        else:
            gains[j_ref] = fits[j_ref].estimates[0]
            reference = (
                f"gain of {names[j_ref]} fixed at {gains[j_ref]:.6g} N·m/A, its value "
                "identified against the nominal model's inertials"
            )
    blocks = []
    for j in range(robot.nv):
        fr = friction if use[j] else "none"
        F = data.friction(j, fr, v_eps, None if np.isnan(vstrib[j]) else float(vstrib[j]))
        rows = (np.abs(dq[:, j]) >= min_speed) if use[j] else np.ones(len(q), bool)
        g = None if np.isnan(gains[j]) else float(gains[j])
        k0 = fits[j].estimates[0]
        sigma = max(float(np.std(cur[rows, j])), 1e-12)  # first-pass scale [A]
        th0 = np.array(fits[j].estimates[1:])
        if fr == "stribeck":
            th0[2] -= th0[0]  # f_s → f_s − f_c
        blocks.append(JointBlock(cur[:, j], F, rows, g, 1.0 / sigma, k0, th0))
    sol = solve_inertial(blocks, Yb, names, bmap.names, bmap.nominal)
    new_fits = [JointFit.from_inertial(fits[j], sol, j, blocks[j].rows) for j in range(robot.nv)]
    std = np.sqrt(np.diag(sol.beta_cov))
    base = BaseParameters(
        bmap.names,
        bmap.expressions(),
        sol.beta,
        std,
        bmap.nominal,
        bmap.independent,
        sol.condition_number,
        reference,
    )
    return new_fits, base
