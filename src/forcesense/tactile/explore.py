"""Exploration by touch: contact point clouds, primitive fits and stiffness.

A sensor moved over an object reports contact points in its own (link) frame; with the link pose
``T_world_link`` of each measurement they become a point cloud in the world, weighted by the
contact force. A plane, sphere or cylinder is fitted to the cloud by geometric least squares
(residual = signed distance to the surface [m]), with a parameter covariance from the Jacobian,
a robust loss or RANSAC for outliers, and :func:`fit_best` choosing the primitive by BIC
(:mod:`forcesense.tactile.primitives`).
:func:`estimate_stiffness` turns force against indentation into a spring constant [N/m] or a
Hertz effective modulus [Pa].

Example::

    import numpy as np
    from forcesense.tactile import ContactCloud, fit_best

    rng = np.random.default_rng(0)
    cloud = ContactCloud(min_force=0.05)
    for _ in range(200):  # touches on a sphere of radius 0.03 m centred at (0.4, 0, 0.1)
        d = rng.normal(size=3)
        d[2] = abs(d[2]) + 1.0  # the upper cap only, as a fingertip reaches it
        p = np.array([0.4, 0.0, 0.1]) + 0.03 * d / np.linalg.norm(d)
        T_world_link = np.eye(4)
        T_world_link[:3, 3] = p  # contact at the link origin
        cloud.add([0.0, 0.0, 0.0], T_world_link, force=1.0)
    print(fit_best(cloud.points).best)  # SphereFit, radius ≈ 0.03 m

Conventions: SI units (length [m], force [N], modulus [Pa], angle [rad]); ``T_a_b`` is the pose of
frame b in frame a (``p_a = T_a_b · p_b``); the sample axis leads.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive, readonly, same_length
from forcesense.errors import GeometryError, InputError, ShapeError
from forcesense.spatial import check_rotation
from forcesense.tactile.lsq import (
    BoolArray,
    Loss,
    check_loss,
    inlier_mask,
    inlier_rms,
    parameter_covariance,
    solve_robust,
)
from forcesense.tactile.primitives import ModelSelection, PrimitiveFit, fit_best
from forcesense.tactile.primitives.fits import FITTERS
from forcesense.tactile.primitives.results import Primitive, check_primitive

__all__ = [
    "ContactCloud",
    "StiffnessFit",
    "detect_contact_onset",
    "estimate_stiffness",
]

# --------------------------------------------------------------------------------------------
# Contact cloud
# --------------------------------------------------------------------------------------------


class ContactCloud:
    """Contact points accumulated in the world frame while a sensor explores an object.

    Each measurement gives contact points in the sensor's link frame and the link pose
    ``T_world_link``; the cloud stores ``p_world = R_world_link · p_link + p_world_link``, the
    normals rotated likewise, and the contact force magnitude [N] as the point's weight.
    Measurements with a force below ``min_force`` are counted in :attr:`n_rejected` and dropped.

    Args:
        min_force: smallest contact force [N] a point needs to be kept (noise floor of the
            sensor); points with zero force are always dropped.
    """

    def __init__(self, *, min_force: float = 0.0) -> None:
        self.min_force = positive(min_force, "min_force", allow_zero=True, unit="N")
        self._points: list[FloatArray] = []
        self._normals: list[FloatArray] = []
        self._forces: list[FloatArray] = []
        self.n_rejected = 0

    def add(
        self,
        point_in_link: ArrayLike,
        T_world_link: ArrayLike,
        force: ArrayLike,
        normal_in_link: ArrayLike | None = None,
    ) -> int:
        """Add one contact point or a batch, and return how many passed the force threshold.

        Args:
            point_in_link: contact point(s) in the link frame [m], ``(3,)`` or ``(N, 3)``.
            T_world_link: link pose(s) in the world, ``(4, 4)`` (one pose for all points, e.g.
                the contacts of one tactile frame) or ``(N, 4, 4)``; rigid, proper rotation.
            force: contact force [N]: a magnitude (scalar, or ``(N,)`` for a batch) or a force
                vector in the link frame (``(3,)`` for one point, ``(N, 3)`` for a batch), of
                which the norm is used.
            normal_in_link: optional surface normal(s) in the link frame [-], ``(3,)`` or
                ``(N, 3)``, any non-zero length (normalised here).

        Raises:
            ShapeError: shapes disagree. NonFiniteError: NaN/Inf.
            InputError: a pose is not rigid, a force magnitude is negative, a normal is zero.
        """
        p = as_float_array(point_in_link, "point_in_link", ndim=(1, 2))
        single = p.ndim == 1
        p = as_float_array(p.reshape(1, -1) if single else p, "point_in_link", shape=(None, 3))
        n = p.shape[0]
        T = _check_poses(T_world_link, n)
        f = as_float_array(force, "force", ndim=(0, 1, 2))
        if f.ndim == 0:
            mag = np.full(n, float(f))
        elif single and f.shape == (3,):
            mag = np.array([np.linalg.norm(f)])
        elif not single and f.shape == (n,):
            mag = f
        elif not single and f.shape == (n, 3):
            mag = np.linalg.norm(f, axis=1)
        else:
            want = "a scalar or (3,)" if single else f"a scalar, ({n},) or ({n}, 3)"
            raise ShapeError(f"force must be {want}, got shape {f.shape}", field="force")
        if np.any(mag < 0):
            raise InputError(
                "force magnitudes must be non-negative [N] (give |F|, or the force vector)",
                field="force",
            )
        R, t = T[:, :3, :3], T[:, :3, 3]
        p_world = np.einsum("nij,nj->ni", R, p) + t
        if normal_in_link is None:
            n_world = np.full((n, 3), np.nan)
        else:
            nl = as_float_array(normal_in_link, "normal_in_link", ndim=(1, 2)).reshape(-1, 3)
            if nl.shape[0] == 1 and n > 1:
                nl = np.repeat(nl, n, axis=0)
            if nl.shape != (n, 3):
                raise ShapeError(
                    f"normal_in_link must be (3,) or ({n}, 3), got {nl.shape}",
                    field="normal_in_link",
                )
            length = np.linalg.norm(nl, axis=1)
            if np.any(length < 1e-12):
                raise InputError("normal_in_link holds a zero vector", field="normal_in_link")
            n_world = np.einsum("nij,nj->ni", R, nl / length[:, None])
        keep = (mag >= self.min_force) & (mag > 0)
        self.n_rejected += int(n - keep.sum())
        self._points.append(p_world[keep])
        self._normals.append(n_world[keep])
        self._forces.append(mag[keep])
        return int(keep.sum())

    def __len__(self) -> int:
        return int(sum(len(f) for f in self._forces))

    @property
    def points(self) -> FloatArray:
        """The contact points in the world frame [m], ``(N, 3)``, read-only."""
        return readonly(np.concatenate(self._points) if self._points else np.empty((0, 3)))

    @property
    def forces(self) -> FloatArray:
        """The contact force magnitudes [N], ``(N,)``, read-only: the points' weights."""
        return readonly(np.concatenate(self._forces) if self._forces else np.empty(0))

    @property
    def normals(self) -> FloatArray | None:
        """Unit normals in the world frame [-], ``(N, 3)``; ``None`` unless every point has one."""
        if not self._normals:
            return None
        nrm = np.concatenate(self._normals)
        return None if np.isnan(nrm).any() else readonly(nrm)

    def clear(self) -> None:
        """Forget every point (and the rejection count)."""
        self._points, self._normals, self._forces = [], [], []
        self.n_rejected = 0

    def fit(
        self, primitive: Primitive | Literal["best"] = "best", *, weighted: bool = True
    ) -> PrimitiveFit | ModelSelection:
        """Fit ``primitive`` (or all, choosing by BIC: :func:`fit_best`) to the cloud.

        Args:
            primitive: ``"plane"``, ``"sphere"``, ``"cylinder"`` or ``"best"``.
            weighted: weight each point by its contact force [N] (noise variance ∝ 1/force).
        """
        w = self.forces if weighted else None
        if primitive == "best":
            return fit_best(self.points, weights=w, normals=self.normals)
        return FITTERS[check_primitive(primitive)](self.points, weights=w, normals=self.normals)


def _check_poses(T_world_link: ArrayLike, n: int) -> FloatArray:
    T = as_float_array(T_world_link, "T_world_link", ndim=(2, 3))
    if T.ndim == 2:
        T = np.broadcast_to(T, (n, *T.shape))
    if T.shape != (n, 4, 4):
        raise ShapeError(
            f"T_world_link must be (4, 4) or ({n}, 4, 4), got {T.shape}", field="T_world_link"
        )
    check_rotation(T[:, :3, :3], "T_world_link[..., :3, :3]")
    if not np.allclose(T[:, 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-12):
        raise InputError("T_world_link's last row must be [0, 0, 0, 1]", field="T_world_link")
    return T


# --------------------------------------------------------------------------------------------
# Stiffness from force against indentation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StiffnessFit:
    """Stiffness of a contact from force against indentation.

    Attributes:
        model: ``"linear"``: F = k·(δ − δ0) for δ > δ0; ``"hertz"``: F = 4/3·E*·√R·(δ − δ0)^{3/2}.
        value: k [N/m] (linear) or the effective modulus E* [Pa] (hertz).
        std: standard deviation of ``value`` [N/m or Pa].
        onset: indentation at contact onset δ0 [m] (0 when ``onset="known"``).
        onset_std: its standard deviation [m] (0 when known).
        indenter_radius: R [m] for hertz, ``None`` for linear.
        residuals: measured minus model force for every sample [N], (N,).
        used: (N,) bool, the samples the fit used (in contact, chosen branch, inliers).
        rms: root mean square of the used residuals [N].
        contact_index: the first of 3 consecutive samples whose force exceeds the threshold
            (time order): the detected contact onset.
    """

    model: str
    value: float
    std: float
    onset: float
    onset_std: float
    indenter_radius: float | None
    residuals: FloatArray
    used: BoolArray
    rms: float
    contact_index: int

    @property
    def unit(self) -> str:
        """The unit of :attr:`value`: ``"N/m"`` or ``"Pa"``."""
        return "N/m" if self.model == "linear" else "Pa"

    def predict(self, indentation: ArrayLike) -> FloatArray:
        """Model force [N] at ``indentation`` [m] (zero before the onset)."""
        d = as_float_array(indentation, "indentation")
        z = np.maximum(d - self.onset, 0.0)
        if self.model == "linear":
            return self.value * z
        if self.indenter_radius is None:
            raise InputError("a hertz fit needs indenter_radius [m]", field="indenter_radius")
        return 4.0 / 3.0 * self.value * np.sqrt(self.indenter_radius) * z**1.5

    def youngs_modulus(self, poisson_ratio: float) -> float:
        """Young's modulus E [Pa] of the sample for a rigid indenter: E = E*·(1 − ν²).

        Args:
            poisson_ratio: ν of the sample [-], in [0, 0.5] (0.5 for rubber, silicone, tissue).
        """
        if self.model != "hertz":
            raise InputError("youngs_modulus needs a hertz fit", field="model")
        nu = float(poisson_ratio)
        if not 0.0 <= nu <= 0.5:
            raise InputError(f"poisson_ratio must be in [0, 0.5], got {nu}", field="poisson_ratio")
        return self.value * (1.0 - nu * nu)


def detect_contact_onset(force: ArrayLike, threshold: float, *, n_consecutive: int = 1) -> int:
    """Index of the first sample whose force [N] exceeds ``threshold`` [N].

    Args:
        force: (N,) contact force [N], positive in compression, in time order.
        threshold: contact threshold [N], above the sensor's noise.
        n_consecutive: the force must stay above the threshold for this many samples, so that
            a single spike is not taken for the contact.

    Raises:
        InputError: no run of ``n_consecutive`` samples exceeds the threshold.
    """
    f = as_float_array(force, "force", shape=(None,))
    thr = positive(threshold, "threshold", unit="N")
    n = int(n_consecutive)
    if n < 1:
        raise InputError(f"n_consecutive must be at least 1, got {n}", field="n_consecutive")
    above = (f > thr).astype(int)
    runs = np.convolve(above, np.ones(n, dtype=int), mode="valid") if f.size >= n else above[:0]
    hits = np.flatnonzero(runs == n)
    if hits.size == 0:
        raise InputError(
            f"no {n} consecutive sample(s) exceed the force threshold {thr} N "
            f"(max {f.max(initial=-np.inf)} N): no contact, or a negative sign convention "
            "(give the compressive force as positive)",
            field="force",
        )
    return int(hits[0])


def estimate_stiffness(
    indentation: ArrayLike,
    force: ArrayLike,
    model: Literal["linear", "hertz"] = "linear",
    *,
    indenter_radius: float | None = None,
    onset: Literal["fit", "known"] = "fit",
    force_threshold: float | None = None,
    branch: Literal["all", "loading", "unloading"] = "all",
    loss: Loss = "soft_l1",
    f_scale: float | None = None,
) -> StiffnessFit:
    """Fit a spring constant or a Hertz effective modulus to force against indentation.

    ``"linear"``: F = k·(δ − δ0) [N], k [N/m]. ``"hertz"`` (sphere of radius R on a flat elastic
    sample): F = 4/3·E*·√R·(δ − δ0)^{3/2}, with 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂ [Pa]. With
    ``onset="fit"`` the indentation zero δ0 is unknown: samples whose force exceeds the
    threshold are used, δ0 is initialised from a line fit of F (linear) or F^{2/3} (hertz)
    against δ and refined jointly with the stiffness. Samples need not be sorted: loading and
    unloading may both be present (``branch`` picks the samples before or after the peak
    indentation; hysteresis is not modelled). The refinement uses a robust loss.

    Args:
        indentation: (N,) indenter displacement into the object [m], positive inwards.
        force: (N,) normal contact force [N], positive in compression.
        model: ``"linear"`` or ``"hertz"``.
        indenter_radius: R [m], required for ``"hertz"``.
        onset: ``"fit"`` (δ0 unknown) or ``"known"`` (δ0 = 0: indentation counted from contact).
        force_threshold: contact threshold [N]; default 5 % of the peak force.
        branch: ``"all"``, ``"loading"`` or ``"unloading"`` samples.
        loss: ``"soft_l1"`` (default), another scipy loss, or ``"linear"`` (least squares).
        f_scale: residual scale of the robust loss [N]; default 1.4826·MAD of the first fit.

    Raises:
        ShapeError, NonFiniteError: bad arrays. InputError: unknown option, no contact, fewer
            than 3 contact samples. GeometryError: missing or non-positive ``indenter_radius``.
    """
    d = as_float_array(indentation, "indentation", shape=(None,))
    f = as_float_array(force, "force", shape=(None,))
    same_length(d, "indentation", f, "force")
    if model not in ("linear", "hertz"):
        raise InputError(f"unknown model {model!r}; use one of: hertz, linear", field="model")
    if onset not in ("fit", "known"):
        raise InputError(f"unknown onset {onset!r}; use one of: fit, known", field="onset")
    if branch not in ("all", "loading", "unloading"):
        raise InputError(
            f"unknown branch {branch!r}; use one of: all, loading, unloading", field="branch"
        )
    check_loss(loss)
    radius = None
    if model == "hertz":
        if indenter_radius is None:
            raise GeometryError(
                "the hertz model needs indenter_radius [m]", field="indenter_radius"
            )
        radius = positive(indenter_radius, "indenter_radius", unit="m")
    if d.size < 3:
        raise InputError(f"need at least 3 samples, got {d.size}", field="force")
    peak_force = float(f.max())
    if force_threshold is None:
        if peak_force <= 0:
            raise InputError(
                "no positive force: give the compressive normal force as positive [N]",
                field="force",
            )
        force_threshold = 0.05 * peak_force
    thr = positive(force_threshold, "force_threshold", unit="N")
    i0 = detect_contact_onset(f, thr, n_consecutive=min(3, int(np.sum(f > thr))) or 1)
    peak = int(np.argmax(d))
    idx = np.arange(d.size)
    sel = {"all": idx >= 0, "loading": idx <= peak, "unloading": idx >= peak}[branch]
    used = sel & ((d > 0) if onset == "known" else (f > thr))
    if used.sum() < 3:
        raise InputError(f"only {int(used.sum())} contact samples; need at least 3", field="force")
    du, fu = d[used], f[used]
    expo = 1.0 if model == "linear" else 1.5
    # Initial guess: F^(1/expo) is linear in δ, F^(1/expo) = c^(1/expo)·(δ − δ0).
    if onset == "fit":
        slope, icpt = np.polyfit(du, np.maximum(fu, 0.0) ** (1.0 / expo), 1)
        if slope <= 0:
            raise InputError("force does not grow with indentation; check the signs", field="force")
        theta0 = np.array([slope**expo, -icpt / slope])
    else:
        z = du**expo
        theta0 = np.array([float(z @ fu / (z @ z)), 0.0])
    n_par = 2 if onset == "fit" else 1

    def fun(th: FloatArray, dd: FloatArray = du) -> tuple[FloatArray, FloatArray]:
        delta0 = th[1] if n_par == 2 else 0.0
        z = np.maximum(dd - delta0, 0.0)
        r = th[0] * z**expo
        J = np.column_stack([z**expo, -expo * th[0] * z ** (expo - 1.0)])
        return r, J[:, :n_par]

    def resid(th: FloatArray) -> tuple[FloatArray, FloatArray]:
        model_f, J = fun(th)
        return fu - model_f, -J

    w = np.ones(du.size)
    theta, _ = solve_robust(resid, theta0[:n_par], w, loss, f_scale)
    r, J = resid(theta)
    mask = inlier_mask(r, loss)
    cov = parameter_covariance(r, J, w, mask)
    theta_full = np.r_[theta, 0.0] if n_par == 1 else theta
    scale = 1.0 if radius is None else 3.0 / (4.0 * np.sqrt(radius))
    all_r = f - fun(theta_full[:n_par], d)[0]
    used_final = used.copy()
    used_final[np.flatnonzero(used)[~mask]] = False
    return StiffnessFit(
        model=model,
        value=float(theta[0] * scale),
        std=float(np.sqrt(cov[0, 0]) * scale),
        onset=float(theta_full[1]),
        onset_std=float(np.sqrt(cov[1, 1])) if n_par == 2 else 0.0,
        indenter_radius=radius,
        residuals=readonly(all_r),
        used=readonly(used_final),
        rms=inlier_rms(r, mask),
        contact_index=i0,
    )
