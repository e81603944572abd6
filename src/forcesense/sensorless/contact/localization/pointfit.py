"""The whitened least-squares fit of one point force at many points of a link's surface.

A point force f [N] (world axes) at an offset r [m] (world axes) from the origin of link i
shows in the whitened torques τ_w = L·τ_ext as

    τ_w ≈ M(r)·f,   M(r) = B_v + B_ω·S(r) = B_v + Σ_k r_k·X_k,   B = L·[J_v; J_ω]ᵀ = [B_v, B_ω]

(X_k = B_ω·S(e_k), :data:`SKEW_BASIS`). The normal equations A(r) = Mᵀ·M, b(r) = Mᵀ·τ_w are
quadratic and linear in r: :func:`link_problems` builds their coefficients once per link and
call (:class:`LinkProblem`, with a base F/T sensor's six equations stacked under the torques:
:func:`base_equations`), :func:`normal_equations` evaluates them at N points and
:func:`solve_sym3` solves the N 3 × 3 systems in closed form. The friction cone is
:mod:`.cone`, the continuous refinement :mod:`.refine`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.spatial import cross

__all__ = [
    "DEFAULT_BASE_NOISE",
    "SKEW_BASIS",
    "LinkProblem",
    "base_equations",
    "link_kinematics",
    "link_problems",
    "normal_equations",
    "solve_sym3",
]

DEFAULT_BASE_NOISE = (0.1, 0.01)  # std of a base F/T sensor's (force [N], moment [N·m])
SKEW_BASIS = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]], [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                       [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=float)  # fmt: skip
"""(3, 3, 3) S(e_k), the skew matrices of the unit vectors: S(r) = Σ_k r_k·S(e_k)."""
_SYM = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # upper triangle of a 3 × 3


def base_equations(wrench: ArrayLike, noise: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(D (6,), D·W_base) for a base F/T wrench and its std (2 or 6 values).

    Args:
        wrench: (6,) [f; m] [N, N·m], world axes, moment about the base origin.
        noise: its std, (σ_f [N], σ_m [N·m]) or six values, all > 0.

    Raises:
        ShapeError, NonFiniteError: a bad wrench. InputError: a bad noise.
    """
    w = as_float_array(wrench, "base_wrench", shape=(6,))
    sd = as_float_array(noise, "base_noise", ndim=1)
    if sd.shape == (2,):
        sd = np.repeat(sd, 3)
    if sd.shape != (6,) or np.any(sd <= 0):
        raise InputError(
            f"base_noise must be (σ_f, σ_m) or six stds [N, N·m], all > 0, got {sd}",
            field="base_noise",
        )
    D = 1.0 / sd
    return D, D * w


def link_kinematics(
    model: pin.Model, data: pin.Data, q: FloatArray, frame_ids: Sequence[int]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The frames' Jacobians and poses at q: J0 (n, 6, nv), R_world_link (n, 3, 3), o (n, 3).

    J0 is each frame's Jacobian in Pinocchio's LOCAL_WORLD_ALIGNED axes at its origin, o the
    origin in world [m]; ``data`` is updated (joint Jacobians and frame placements).
    """
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J0 = np.stack([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)
                   for i in frame_ids])  # fmt: skip
    R = np.stack([data.oMf[i].rotation for i in frame_ids])
    o = np.stack([data.oMf[i].translation for i in frame_ids])
    return J0, R, o


@dataclass(frozen=True, eq=False)
class LinkProblem:
    """Whitened data of one link at one configuration (module docstring; read-only use)."""

    name: str
    J0: FloatArray  # (6, nv) the link's frame Jacobian, LOCAL_WORLD_ALIGNED
    n_parameters: int  # min(5, rank J0): parameters of a point contact the torques can fit
    B: FloatArray  # (nv, 6) L·J0ᵀ
    tw: FloatArray  # (nv,) τ_w
    R: FloatArray  # R_world_link
    o: FloatArray  # link origin in world [m]
    A0: FloatArray  # (6,) upper triangle of B_vᵀB_v
    A1: FloatArray  # (3, 6) linear terms of A in r
    A2: FloatArray  # (6, 6) quadratic terms of A in the products r_i r_j (i ≤ j)
    b0: FloatArray  # (3,) B_vᵀτ_w
    b1: FloatArray  # (3, 3) row k: X_kᵀτ_w
    damping: float


_IU = tuple(np.array(_SYM).T)  # index of the upper triangle of a 3 × 3
_KM = np.array(_SYM)


def link_problems(names: list[str], J0: FloatArray, L: FloatArray, tw: FloatArray,
                   R: FloatArray, o: FloatArray, base: tuple[FloatArray, FloatArray] | None = None,
                   ) -> list[LinkProblem]:  # fmt: skip
    """The links' problems from their (n, 6, nv) Jacobians and (n, 3, 3), (n, 3) poses.

    ``base`` = (D (6,), D·W_base): the whitening of a base F/T wrench and the whitened wrench;
    its six equations W_base = [f; (o + r) × f] = [[I, 0], [S(o), I]]·[f; r × f] are stacked
    under the torques' (the rows of B and τ_w grow from nv to nv + 6).
    """
    B = np.matmul(L, J0.transpose(0, 2, 1))  # (n, nv, 6)
    if base is not None:
        D, wb = base
        G = np.zeros((len(names), 6, 6))
        G[:, :3, :3] = G[:, 3:, 3:] = np.eye(3)
        G[:, 3:, :3] = cross(o[:, None, :], np.eye(3)[None]).transpose(0, 2, 1)  # S(o)
        B = np.concatenate([B, D[None, :, None] * G], axis=1)  # (n, nv + 6, 6)
        tw = np.concatenate([tw, wb])
    Bv, Bw = B[:, :, :3], B[:, :, 3:]
    X = np.matmul(Bw[:, None], SKEW_BASIS)  # (n, 3, nv, 3): M(r) = B_v + Σ_k r_k·X_k
    A0 = np.matmul(Bv.transpose(0, 2, 1), Bv)[(slice(None), *_IU)]
    C = np.einsum("nvi,nkvj->nkij", Bv, X)
    A1 = (C + C.transpose(0, 1, 3, 2))[(slice(None), slice(None), *_IU)]
    XX = np.einsum("nkvi,nlvj->nklij", X, X)  # (n, 3, 3, 3, 3): X_kᵀ·X_l
    K, M = _KM[:, 0], _KM[:, 1]
    Q = XX[:, K, M] + (K != M)[None, :, None, None] * XX[:, M, K]  # (n, 6, 3, 3)
    A2 = (0.5 * (Q + Q.transpose(0, 1, 3, 2)))[(slice(None), slice(None), *_IU)]
    b0 = np.einsum("nvi,v->ni", Bv, tw)
    b1 = np.einsum("nkvl,v->nkl", X, tw)
    trace = np.einsum("nvi,nvi->n", B, B)
    sv = np.linalg.svd(B, compute_uv=False)
    rank = np.sum(sv > 1e-9 * np.maximum(sv[:, :1], 1e-300), axis=1)
    return [
        LinkProblem(name, J0[k], min(5, int(rank[k])), B[k], tw, R[k], o[k], A0[k], A1[k],
                     A2[k], b0[k], b1[k], 1e-10 * max(float(trace[k]), 1e-30))
        for k, name in enumerate(names)
    ]  # fmt: skip


def normal_equations(P: LinkProblem, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A (N, 6) upper triangles and b (N, 3) at (N, 3) offsets r [m]."""
    rr = np.stack([r[:, k] * r[:, m] for k, m in _SYM], axis=1)
    A = P.A0 + r @ P.A1 + rr @ P.A2
    A[:, [0, 3, 5]] += P.damping
    return A, P.b0 + r @ P.b1


def solve_sym3(A: FloatArray, b: FloatArray) -> FloatArray:
    """A⁻¹·b for (N, 6) symmetric positive definite 3 × 3 matrices (cofactors)."""
    a00, a01, a02, a11, a12, a22 = A.T
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    x, y, z = b.T
    return np.stack([c00 * x + c01 * y + c02 * z, c01 * x + c11 * y + c12 * z,
                     c02 * x + c12 * y + c22 * z], axis=1) / det[:, None]  # fmt: skip
