"""Which link a collision is on: the joint pattern, refined by a surface-contact localizer.

The rules are those of :mod:`~forcesense.sensorless.events.collision` (**Isolation** and
**Localizer**); :class:`~forcesense.sensorless.events.collision.CollisionDetector` calls these
with its per-event data.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import ForcesenseError
from forcesense.sensorless.contact.localization import ContactLocalizer, ModelError
from forcesense.sensorless.events.reports import Isolation

__all__ = ["PARENT_LEVEL", "isolate", "refine_isolation"]

PARENT_LEVEL = 2.0  # below this peak ratio of the isolated joint the link before is a candidate


def isolate(ratio: FloatArray, groups: list[list[str]], parents: list[int], distal: int,
            joint_names: tuple[str, ...]) -> Isolation:  # fmt: skip
    """The joint pattern: the most distal significant joint's links and ``distal`` more layers.

    Args:
        ratio: (nv,) peak significance of each joint [-] (≥ 1: significant).
        groups: the links each joint moves rigidly (meshed ones first).
        parents: each joint's parent joint index (-1: the base).
        distal: joints beyond the isolated one whose links stay candidates.
        joint_names: the joints' names.
    """
    sig = np.flatnonzero(ratio >= 1.0)
    j = int(sig.max()) if len(sig) else int(np.argmax(ratio))
    cands, layer = list(groups[j]), [j]
    for _ in range(distal):
        layer = [k for k, p in enumerate(parents) if p in layer]
        cands += [name for k in layer for name in groups[k]]
    name = joint_names[j]
    return Isolation(j, name, cands[0] if cands else name, tuple(cands),
                     tuple(int(i) for i in sig), ratio.copy())  # fmt: skip


def refine_isolation(
    iso: Isolation, ratio: FloatArray, localizer: ContactLocalizer, groups: list[list[str]],
    parents: list[int], best: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    base_q: FloatArray, model_error: ModelError | None, overrule_ratio: float,
) -> Isolation:  # fmt: skip
    """The pattern's isolation refined by the localizer (collision module, **Localizer**).

    Args:
        iso: the joint pattern's isolation.
        ratio: (nv,) the peak significance it came from.
        localizer: the surface-contact localizer.
        groups: the links each joint moves rigidly (as in :func:`isolate`).
        parents: each joint's parent joint index (-1: the base).
        best: (q [rad], τ̂ − b [N·m], q̇, q̈) at the event's most significant sample.
        base_q: the configuration the baseline b was averaged at [rad].
        model_error: the estimator's inertial model error, or None.
        overrule_ratio: the likelihood ratio another candidate needs over the pattern's link.
    """
    own = [k for k in groups[iso.joint] if k in localizer.links]
    parent = parents[iso.joint]
    before = groups[parent] if parent >= 0 and ratio[iso.joint] < PARENT_LEVEL else []
    links = [k for k in dict.fromkeys([*iso.candidates, *before]) if k in localizer.links]
    if not links:
        return iso
    best_q, best_tau, best_dq, best_ddq = best
    try:
        found = localizer.localize(best_q, best_tau, links=links, model_error=model_error,
                                   reference_q=base_q, dq=best_dq, ddq=best_ddq)  # fmt: skip
    except ForcesenseError:  # e.g. every candidate point hidden: keep the joint pattern
        return iso
    prob = found.link_probability
    link = iso.link
    if found.link in own:  # links of the isolated joint: the pattern cannot tell them apart
        link = found.link
    elif own and not found.poor_fit:
        best_own = max(own, key=lambda k: prob.get(k, 0.0))
        p_own = prob.get(best_own, 0.0)
        link = best_own
        determined = found.fits[found.link].n_parameters >= 5
        if determined and prob[found.link] >= overrule_ratio * p_own:
            link = found.link
    order = sorted((k for k in links if k != link), key=lambda k: -prob.get(k, 0.0))
    rest = [k for k in iso.candidates if k != link and k not in order]
    return replace(iso, link=link, candidates=(link, *order, *rest), localization=found,
                   pattern_link=iso.link)  # fmt: skip
