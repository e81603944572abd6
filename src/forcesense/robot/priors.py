"""Prior current-to-torque gains for the joints a free-space identification cannot determine.

A drive identification (:func:`~forcesense.robot.identify.identify_drive`) refuses a gain
whose model torque varies too little next to friction and noise (a wrist whose centre of mass
sits on its axis, a joint that hardly moved). Rather than stop, it can fall back on a prior
gain with a wide stated uncertainty (``refused="fix_gain"``): :func:`identify_with_priors`,
what ``forcesense identify`` runs. Priors come from the user (a datasheet: the motor's torque
constant × gear ratio), else, as a rough default, from the gains the same identification did
determine on the robot's other joints (their median, at twice the stated relative
uncertainty). That default assumes joints of one drive size: for a robot whose wrist drives
differ from its shoulder drives (a Panda's joints 5–7), give the wrist priors.

Not used as a default: the ratio of a controller's logged target torque to the measured motor
current at standstill. The measured current also holds static friction, which the target
torque lacks, so the ratio scatters by tens of per cent (on the UR5 logs of
``ur5_kkufieta``, a wrist's ratio moves from 6 to 19 N·m/A between movements).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ObservabilityError
from forcesense.recording import Recording
from forcesense.robot.identify import DEFAULT_PRIOR_REL_STD, identify_drive
from forcesense.robot.identify_result import DriveIdentification
from forcesense.robot.model import RobotModel

__all__ = [
    "INERTIAL_MODES",
    "PriorIdentification",
    "identify_with_priors",
]

INERTIAL_MODES = ("auto", "on", "off")
CHECK_BLOCKS = 4  # blocks per recording in the inertial check (alternately fit and scored)


@dataclass(frozen=True, eq=False)
class PriorIdentification:
    """The result of :func:`identify_with_priors`.

    Attributes:
        identification: the :class:`DriveIdentification` (with base inertial parameters when
            they were identified).
        prior_gains: (nv,) the prior gains used [N·m/A] (NaN where none was available).
        prior_source: per joint, where its prior came from (``"--prior"``, ``"controller
            ratio (n samples)"``, or ``"none"``).
        warnings: one line per joint that fell back on its prior, and for an inertial
            identification given up; each names the joint and the fix.
    """

    identification: DriveIdentification
    prior_gains: FloatArray
    prior_source: dict[str, str]
    warnings: tuple[str, ...]


def identify_with_priors(
    recordings: Sequence[Recording],
    robot: RobotModel,
    *,
    priors: ArrayLike | None = None,
    prior_rel_std: float = DEFAULT_PRIOR_REL_STD,
    strict: bool = False,
    inertial: str = "auto",
    **kwargs: Any,
) -> PriorIdentification:
    """Identify gains, friction and (when the data allow) base inertials, priors for the rest.

    What ``forcesense identify`` runs. Every joint's gain is identified where the data
    determine it; a joint that moved too little or whose gain stays undetermined keeps a prior
    gain with a stated uncertainty and a warning (its friction is still identified at that
    gain when it moved; ``identify_drive(..., refused="fix_gain")``). The prior: ``priors``
    where given (finite), relative uncertainty ``prior_rel_std``; else the median of the gains
    this identification did determine (the robot's other joints), relative uncertainty
    2·``prior_rel_std``. The inertial identification runs second: its priors (and the torque
    scale, fixed on the joint of largest model torque) are the gains of the first fit, against
    the nominal inertials.

    Whether the data allow the inertial identification (``inertial="auto"``) is checked on the
    data themselves, never on what they will be scored on: every recording is cut in
    :data:`CHECK_BLOCKS` blocks of equal length, both models (nominal inertials, identified
    inertials) are identified on the 1st and 3rd and compared on the 2nd and 4th (so that both
    halves span the whole motion); the inertials are identified (on all the data) only when
    they lower the held-out torque residual (RMS over all joints). The check's figures are in
    ``identification.provenance["inertial_check"]``.

    Args:
        recordings: free-space recordings of ``robot``.
        robot: the nominal model.
        priors: (nv,) prior gains [N·m/A], NaN for "none given"; None: none given. With
            ``signal="tau"`` no prior is needed (gains are 1).
        prior_rel_std: stated relative standard uncertainty of a given prior gain.
        strict: refuse (raise) instead of falling back on priors.
        inertial: ``"auto"`` (identify the base inertial parameters when the data allow:
            see below), ``"on"`` (identify them or raise), ``"off"``.
        **kwargs: passed to :func:`~forcesense.robot.identify.identify_drive` (``signal``,
            ``friction``, ``cutoff``, ``joints``, ``max_gain_rel_std``, ...).

    Raises:
        InputError: bad ``inertial`` mode or ``priors``; a joint refused while no gain at all
            was determined and no prior given (the message names it and the fix).
        ObservabilityError: with ``strict``, any refused joint; else when nothing at all is
            identifiable.
    """
    if inertial not in INERTIAL_MODES:
        raise InputError(
            f"inertial must be one of {INERTIAL_MODES}, got {inertial!r}", field="--inertial"
        )
    names = robot.joint_names
    user = (
        np.full(robot.nv, np.nan)
        if priors is None
        else as_float_array(priors, "priors", shape=(robot.nv,), finite=False)
    )
    if np.any(np.isfinite(user) & ~(user > 0)):
        raise InputError("prior gains must be positive [N·m/A]", field="--prior")
    given = np.isfinite(user)
    source = {n: "--prior" if given[j] else "none" for j, n in enumerate(names)}
    rel = np.where(given, prior_rel_std, 2 * prior_rel_std)
    kw = dict(kwargs)
    current = kw.get("signal", "current") == "current"
    if not strict:
        kw.update(refused="fix_gain")
    notes: list[str] = []

    def run(
        recs: Sequence[Recording], nominal: FloatArray | None, with_inertial: bool = False
    ) -> DriveIdentification:
        k = dict(kw)
        if nominal is not None and not strict and current:
            k["nominal_gains"] = nominal
        return identify_drive(recs, robot, inertial=with_inertial, prior_rel_std=rel, **k)

    prior = np.where(given, user, 1.0)
    first = run(recordings, prior)
    need = [n for n in first.prior_std if not given[names.index(n)]]
    if need:
        determined = [
            f.estimates[0] for f in first.joints if f.name not in first.refused and f.gain_free
        ]
        if not determined:
            raise InputError(
                f"the gains of {', '.join(need)} cannot be identified from these recordings "
                f"({'; '.join(first.refused[n] for n in need)}) and no other joint's gain was "
                "determined to take a prior from: give them with --prior JOINT=GAIN [N·m/A] "
                "(priors=...), or record motion that excites them",
                field="--prior",
            )
        median = float(np.median(determined))
        for n in need:
            prior[names.index(n)] = median
            source[n] = f"median of the {len(determined)} identified gains"
        first = run(recordings, prior)
    ident, check = first, None
    if inertial == "on":
        ident = run(recordings, np.asarray(first.drive.gains, float), True)
    elif inertial == "auto":
        check = _inertial_check(recordings, robot, prior, run)
        if check["kept"]:
            ident = run(recordings, np.asarray(first.drive.gains, float), True)
        else:
            notes.append(
                "base inertial parameters not identified: " + check["reason"] + "; the "
                "model keeps the nominal inertials (--inertial on to identify them anyway)"
            )
    if ident is not first:
        for n in names:
            if n not in first.refused:
                source[n] = "the gain identified against the nominal inertials"
    for n, why in ident.refused.items():
        if n in ident.prior_std:
            j = names.index(n)
            notes.append(
                f"{n}: {why}; its gain falls back on the prior "
                f"{ident.drive.gains[j]:.4g} ± {ident.prior_std[n]:.2g} N·m/A ({source[n]}); "
                "to identify it, move it faster, against gravity or over a wider range, or "
                "give --prior"
            )
        else:
            fit = ident.joints[names.index(n)]
            then = "its friction identified at its fixed gain" if fit.identified else "no friction"
            notes.append(f"{n}: {why}; {then} (record motion that excites it to identify it)")
    prov: dict[str, Any] = {**ident.provenance, "prior_source": dict(source)}
    if check is not None:
        prov["inertial_check"] = check
    ident = replace(ident, provenance=prov)
    return PriorIdentification(ident, prior, source, tuple(notes))


def _inertial_check(
    recordings: Sequence[Recording], robot: RobotModel, prior: FloatArray, run: Any
) -> dict[str, Any]:
    """Identify with and without inertials on blocks 1 and 3 of 4, score on blocks 2 and 4."""
    first: list[Recording] = []
    second: list[Recording] = []
    for r in recordings:
        edges = [len(r) * b // CHECK_BLOCKS for b in range(CHECK_BLOCKS + 1)]
        for b in range(CHECK_BLOCKS):
            (first if b % 2 == 0 else second).append(r.slice(edges[b], edges[b + 1]))

    def score(ident: DriveIdentification) -> FloatArray:
        sq = [ident.evaluate(r, robot).rmse ** 2 for r in second]
        return np.sqrt(np.mean(sq, axis=0))

    try:
        nominal = run(first, prior)
        inert = run(first, np.asarray(nominal.drive.gains, float), True)
    except (InputError, ObservabilityError) as exc:
        return {"kept": False, "reason": f"half of the data does not identify them ({exc})"}
    s_nom, s_id = score(nominal), score(inert)
    total_nom, total_id = float(np.sqrt(np.mean(s_nom**2))), float(np.sqrt(np.mean(s_id**2)))
    kept = total_id < total_nom
    return {
        "split": f"every recording cut in {CHECK_BLOCKS} blocks: identified on the odd ones, "
        "scored on the even ones",
        "nominal_rms_Nm": s_nom.tolist(),
        "identified_rms_Nm": s_id.tolist(),
        "nominal_total_Nm": total_nom,
        "identified_total_Nm": total_id,
        "kept": kept,
        "reason": f"held-out torque residual {total_id:.3g} N·m with identified inertials, "
        f"{total_nom:.3g} N·m with the nominal ones",
    }
