"""Contact wrenches from external joint torques: J_c at any link point, damped least squares.

A wrench W = [f; m] that the environment applies to the robot at a point c of link i (world
axes, moment about c; ``docs/conventions.md``) shows in the joints as τ_ext = J_cᵀ·W, with

    J_c = [[I, −S(p_ic)], [0, I]]·J_i

J_i the link's frame Jacobian in Pinocchio's LOCAL_WORLD_ALIGNED axes and p_ic the vector from
the link origin to c in world axes (:func:`contact_jacobian`). The estimated components are
chosen by a contact model: ``"force"`` (point contact, 3 unknowns, no moment about c),
``"wrench"`` (6) or a mask over [fx fy fz mx my mz]. With J the selected rows (k × nv):

    Ŵ = (J·Jᵀ + λI)⁻¹·J·τ_ext,   cov(Ŵ) = A·Σ_τ·Aᵀ,   A = (J·Jᵀ + λI)⁻¹·J

(damped least squares, :mod:`.solve`; λ = 1e-6 by default or ``"adaptive"``:
:func:`.solve.damping_value`; the covariance is the noise part only, not the damping bias,
which is λ/(σ²+λ) relative along each direction: 1e-4 for σ = 0.1 m). Directions the joints
cannot see (:mod:`.observability`) come back as NaN components, never as numbers.

:func:`end_effector_wrench` gives the wrench at a tool frame in base and tool axes, the product
that Franka reports as ``O_F_ext_hat_K`` / ``K_F_ext_hat_K``. Sign: ours is the wrench the
environment applies to the robot. libfranka's ``include/franka/robot_state.h`` calls
``O_F_ext_hat_K`` the "estimated external wrench (force, torque) acting on stiffness frame,
expressed relative to the base frame" without saying who acts on whom. Its example
``examples/force_control.cpp`` takes τ_J − g(q) (measured minus model) as the joint torque of
the force the robot exerts, driving it to Jᵀ·[0, 0, −m·g, 0, 0, 0] to press down on a table:
at rest that is −(our τ_ext). A user report (frankarobotics/libfranka#26) finds that pulling the
hand along +z_K gives a negative F_z. So libfranka's F_ext is the **opposite** of ours, the
wrench the robot applies to the environment: ours ≈ −``O_F_ext_hat_K`` for the tool frame at K.
Another report (frankarobotics/franka_ros#254) finds the signs of Gazebo and of a real robot
disagree, so check yours with a hanging mass (``docs/conventions.md``) before relying on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._core import BACKEND, default_threads, point_force_core
from forcesense._validate import FloatArray, as_float_array, readonly
from forcesense.errors import GeometryError, InputError
from forcesense.robot.meshes import point_mesh_distance
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.noise import check_torque_noise, noise_cov
from forcesense.sensorless.contact.observability import (
    AXES,
    DEFAULT_RTOL,
    BoolArray,
)
from forcesense.sensorless.contact.solve import (
    DEFAULT_DAMPING,
    ContactWrenchEstimate,
    Damping,
    damping_value,
    solve_weights,
    solve_wrench,
    solver_setup,
)
from forcesense.sensorless.estimation.inputs import joint_arrays
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate, checked_time
from forcesense.spatial import skew

__all__ = [
    "SURFACE_TOL",
    "ContactProblem",
    "ContactWrenchEstimate",
    "ContactWrenchEstimator",
    "build_contact_problem",
    "check_contact_point",
    "contact_jacobian",
    "contact_mask",
    "estimate_contact_wrench",
    "solve_contact_problem",
]

SURFACE_TOL = 5e-3
_LWA = pin.LOCAL_WORLD_ALIGNED
Model = str | ArrayLike


def contact_mask(model: Model) -> BoolArray:
    """(6,) bool mask of the estimated components: ``"force"``, ``"wrench"``, 6 flags or names.

    Names are those of :data:`AXES` (``("fx", "fy", "mz")``). Raises InputError otherwise.
    """
    if isinstance(model, str) and model in ("force", "wrench"):
        return readonly(np.arange(6) < (3 if model == "force" else 6))
    items = [model] if isinstance(model, str) else list(np.asarray(model).ravel())
    if items and all(isinstance(x, str | np.str_) for x in items) and set(items) <= set(AXES):
        mask = np.isin(AXES, items)
    elif len(items) == 6 and all(x in (0, 1) for x in items):
        mask = np.asarray(items, dtype=bool)
    else:
        raise InputError(
            f"model must be 'force', 'wrench', 6 flags or names from {AXES}, got {model!r}",
            field="model",
        )
    if not mask.any():
        raise InputError("model selects no component; estimate at least one", field="model")
    return readonly(mask)


def contact_jacobian(
    robot: RobotModel, q: ArrayLike, link: str, point_in_link: ArrayLike
) -> FloatArray:
    """J_c (6, nv): twist [v; ω] of a point fixed to ``link``, world axes; τ_ext = J_cᵀ·W.

    Built explicitly from the link's LOCAL_WORLD_ALIGNED Jacobian: J_c = [[I, −S(r)], [0, I]]·J_i
    with r = R_world_link·point_in_link [m].
    """
    fid = robot.frame_id(link)
    p = as_float_array(point_in_link, "point_in_link", shape=(3,))
    qq = as_float_array(q, "q", shape=(robot.nv,))
    pin.computeJointJacobians(robot.model, robot.data, qq)
    pin.updateFramePlacements(robot.model, robot.data)
    J = np.array(pin.getFrameJacobian(robot.model, robot.data, fid, _LWA))
    J[:3] -= skew(robot.data.oMf[fid].rotation @ p) @ J[3:]
    return J


def check_contact_point(
    robot: RobotModel, link: str, point_in_link: ArrayLike, tol: float = SURFACE_TOL
) -> float:
    """Return the distance [m] of a point (link frame) to the link's collision mesh.

    Raises:
        InputError: the link has no collision mesh. GeometryError: the point is farther than
            ``tol`` [m] from the surface ("contact point not on link X (distance d mm)").
    """
    meshes = robot.link_meshes
    if link not in meshes:
        raise InputError(
            f"link {link!r} has no collision mesh to check the contact point against (links "
            f"with one: {', '.join(meshes)}); pass check_surface=False",
            field="link",
        )
    p = as_float_array(point_in_link, "point_in_link", shape=(3,))
    d = point_mesh_distance(p, meshes[link].vertices, meshes[link].faces)
    if d > tol:
        raise GeometryError(
            f"contact point not on link {link} (distance {d * 1e3:.1f} mm from its surface, "
            f"tolerance {tol * 1e3:.1f} mm); give a point on the surface in the link frame [m]",
            field="point_in_link",
        )
    return d


@dataclass(frozen=True, eq=False)
class ContactProblem:
    """The matrices of one contact-wrench problem, before solving (all arrays read-only).

    Attributes:
        link, point_in_link: the contact (link frame [m]); point_in_world: the same [m].
        q: (nv,) configuration [rad]. tau_ext: (nv,) external joint torques [N·m].
        contact_jacobian: (6, nv) J_c. model: (6,) bool estimated components.
        jacobian: (k, nv) J = J_c[model]; normal_matrix: (k, k) J·Jᵀ; rhs: (k,) J·τ_ext.
        torque_noise: (nv,) std [N·m] or (nv, nv) covariance [N²·m²] of τ_ext, or None.
        t: time stamp [s] or None. valid: False when the torque estimate was flagged invalid.
    """

    link: str
    point_in_link: FloatArray
    point_in_world: FloatArray
    q: FloatArray
    tau_ext: FloatArray
    contact_jacobian: FloatArray
    model: BoolArray
    jacobian: FloatArray
    normal_matrix: FloatArray
    rhs: FloatArray
    torque_noise: FloatArray | None = None
    t: float | None = None
    valid: bool = True

    @property
    def torque_cov(self) -> FloatArray | None:
        """Σ_τ (nv, nv) [N²·m²], or None."""
        return noise_cov(self.torque_noise)


def _unpack(tau_ext: ArrayLike | ExternalTorqueEstimate, noise: ArrayLike | None) -> tuple:
    if isinstance(tau_ext, ExternalTorqueEstimate):
        std = tau_ext.std if tau_ext.std is not None else noise
        return tau_ext.tau_ext, std, float(tau_ext.t), bool(tau_ext.valid)
    return tau_ext, noise, None, True


def build_contact_problem(
    robot: RobotModel,
    q: ArrayLike,
    link: str,
    point_in_link: ArrayLike,
    tau_ext: ArrayLike | ExternalTorqueEstimate,
    *,
    model: Model = "force",
    torque_noise: ArrayLike | None = None,
    check_surface: bool = False,
    surface_tol: float = SURFACE_TOL,
) -> ContactProblem:
    """Validate the inputs and build J_c, J, J·Jᵀ and J·τ_ext (see the module docstring).

    Args:
        robot: the model.
        q: (nv,) configuration [rad].
        link: the touched link (any frame of the model).
        point_in_link: (3,) contact point in the link frame [m].
        tau_ext: (nv,) external torques [N·m], or an :class:`ExternalTorqueEstimate` (its
            ``std`` becomes the noise, its ``t`` and ``valid`` are passed on).
        model: ``"force"``, ``"wrench"`` or a mask (:func:`contact_mask`).
        torque_noise: std (scalar or (nv,)) [N·m] or (nv, nv) covariance of τ_ext, used when
            ``tau_ext`` carries no std.
        check_surface: check the point lies on the link's collision mesh.
        surface_tol: the distance [m] from the mesh accepted by ``check_surface``.

    Raises:
        ShapeError, NonFiniteError: bad q, τ_ext or point. InputError: unknown link, bad model.
        GeometryError: ``check_surface`` and the point is off the link.
    """
    tau, noise, t, valid = _unpack(tau_ext, torque_noise)
    mask = contact_mask(model)
    p = as_float_array(point_in_link, "point_in_link", shape=(3,), readonly=True)
    if check_surface:
        check_contact_point(robot, link, p, surface_tol)
    Jc = readonly(contact_jacobian(robot, q, link, p))
    T = robot.data.oMf[robot.frame_id(link)]
    tt = as_float_array(tau, "tau_ext", shape=(robot.nv,), readonly=True)
    J = readonly(Jc[mask])
    return ContactProblem(
        link, p, readonly(np.array(T.act(p))), as_float_array(q, "q", readonly=True), tt, Jc,
        mask, J, readonly(J @ J.T), readonly(J @ tt), check_torque_noise(noise, robot.nv)[0], t,
        valid,
    )  # fmt: skip


def _check_thresholds(damping: Damping, rtol: float, max_std: float | None) -> None:
    damping_value(damping, np.ones(1))
    if not (isinstance(rtol, int | float) and 0.0 <= rtol < 1.0):
        raise InputError(f"rtol must be a number in [0, 1), got {rtol!r}", field="rtol")
    if max_std is not None and not (isinstance(max_std, int | float) and max_std > 0):
        raise InputError(f"max_std must be > 0 [N, N·m] or None, got {max_std!r}", field="max_std")


def solve_contact_problem(
    problem: ContactProblem,
    *,
    damping: Damping = DEFAULT_DAMPING,
    rtol: float = DEFAULT_RTOL,
    max_std: float | None = None,
) -> ContactWrenchEstimate:
    """Solve a :class:`ContactProblem` by damped least squares (module docstring).

    Args:
        problem: from :func:`build_contact_problem`.
        damping: λ ≥ 0 added to J·Jᵀ, or ``"adaptive"`` (:func:`.solve.damping_value`).
        rtol: a direction with σ ≤ rtol·σ_max is unobservable (:mod:`.observability`).
        max_std: a direction whose noise std exceeds this [N, N·m] is unobservable (needs a
            torque noise); None: rank criterion only.
    """
    _check_thresholds(damping, rtol, max_std)
    noise = problem.torque_noise
    big = math.nan if noise is None else check_torque_noise(noise, len(problem.q))[1]
    setup = solver_setup(
        problem.link, problem.point_in_link, problem.model, damping, float(rtol), max_std
    )
    return solve_wrench(
        problem.jacobian, problem.tau_ext, noise, big, problem.t, problem.valid, setup
    )


def estimate_contact_wrench(
    robot: RobotModel,
    q: ArrayLike,
    link: str,
    point_in_link: ArrayLike,
    tau_ext: ArrayLike | ExternalTorqueEstimate,
    *,
    model: Model = "force",
    torque_noise: ArrayLike | None = None,
    damping: Damping = DEFAULT_DAMPING,
    rtol: float = DEFAULT_RTOL,
    max_std: float | None = None,
    check_surface: bool = False,
) -> ContactWrenchEstimate:
    """:func:`build_contact_problem` then :func:`solve_contact_problem` (same arguments)."""
    problem = build_contact_problem(
        robot, q, link, point_in_link, tau_ext, model=model, torque_noise=torque_noise,
        check_surface=check_surface,
    )  # fmt: skip
    return solve_contact_problem(problem, damping=damping, rtol=rtol, max_std=max_std)


class ContactWrenchEstimator:
    """Streaming contact-wrench estimation at a fixed link point: ``update(q, tau_ext)``.

    Precomputes a copy of the Pinocchio model with an OP_FRAME at the contact point, so one
    ``pin.computeFrameJacobian`` gives J_c (equal to :func:`contact_jacobian`); a point force
    is then solved by a closed-form 3×3 inverse, with a trace bound that proves observability
    without an SVD (the SVD runs only near a blind direction). Same maths and results as
    :func:`estimate_contact_wrench`.

    Args:
        robot, link, point_in_link, model, torque_noise, damping, rtol, max_std,
            check_surface: as in :func:`estimate_contact_wrench`.
        weighted: weighted least squares, each joint by 1/σ_i of the torque noise in use (an
            estimate's ``std``, which can hold the friction band at rest and the model's own
            error, else ``torque_noise``; a covariance's diagonal): Ŵ = (J·Σ⁻¹·Jᵀ + λI)⁻¹·J·Σ⁻¹·τ,
            the minimum-variance estimate, so an uncertain joint (stuck at rest) counts for
            less. Skipped where it changes nothing (no more joints than unknowns); a sample
            with no usable σ is solved unweighted. The estimate holds the weighted problem
            (:class:`ContactWrenchEstimate` ``weights``) and ``rtol`` judges it: a direction
            only uncertain joints see may come back NaN. Default False.
    """

    def __init__(
        self,
        robot: RobotModel,
        link: str,
        point_in_link: ArrayLike,
        model: Model = "force",
        *,
        torque_noise: ArrayLike | None = None,
        damping: Damping = DEFAULT_DAMPING,
        rtol: float = DEFAULT_RTOL,
        max_std: float | None = None,
        check_surface: bool = False,
        weighted: bool = False,
    ) -> None:
        _check_thresholds(damping, rtol, max_std)
        self.robot, self.link = robot, link
        self.weighted = bool(weighted)
        self._unit = readonly(np.ones(robot.nv))
        self.model_mask = contact_mask(model)
        # weights move the solution only where joints outnumber the unknowns
        self._weigh = self.weighted and int(self.model_mask.sum()) < robot.nv
        self._noise, self._big = check_torque_noise(torque_noise, robot.nv)
        self._damping, self._rtol, self._max_std = damping, float(rtol), max_std
        self._model = robot.model.copy()
        self._link_id = robot.frame_id(link)
        frame = self._model.frames[self._link_id]
        self._fid = self._model.addFrame(
            pin.Frame(f"{link}__contact", frame.parentJoint, self._link_id, pin.SE3.Identity(),
                      pin.FrameType.OP_FRAME)
        )  # fmt: skip
        self._data = self._model.createData()
        idx = np.flatnonzero(self.model_mask)
        lo, hi = int(idx[0]), int(idx[-1]) + 1
        self._rows: Any = slice(lo, hi) if hi - lo == len(idx) else idx
        self._shape = (robot.nv,)
        self.set_point(point_in_link, check_surface=check_surface)

    def set_point(self, point_in_link: ArrayLike, *, check_surface: bool = False) -> None:
        """Move the contact point (link frame [m]), e.g. after contact localization."""
        p = as_float_array(point_in_link, "point_in_link", shape=(3,), readonly=True)
        if check_surface:
            check_contact_point(self.robot, self.link, p)
        link_frame = self._model.frames[self._link_id]
        self._model.frames[self._fid].placement = link_frame.placement * pin.SE3(np.eye(3), p)
        self.point_in_link = p
        self._point_core: Any = None  # the compiled batch solve, built on first use
        self._setup = solver_setup(
            self.link, p, self.model_mask, self._damping, self._rtol, self._max_std
        )

    def update(
        self, q: ArrayLike, tau_ext: ArrayLike | ExternalTorqueEstimate
    ) -> ContactWrenchEstimate:
        """Estimate the contact wrench from one configuration [rad] and τ_ext [N·m].

        ``tau_ext`` may be an :class:`ExternalTorqueEstimate`: its ``std`` (when present)
        replaces the configured noise; ``t`` and ``valid`` are passed on.

        Raises:
            ShapeError: q or τ_ext without nv values. NonFiniteError: NaN/Inf in them.
        """
        t, valid, noise, big = None, True, self._noise, self._big
        if isinstance(tau_ext, ExternalTorqueEstimate):
            t, valid = checked_time(tau_ext.t, "tau_ext.t"), tau_ext.valid
            std = tau_ext.std
            if std is not None and std.shape == self._shape and np.isnan(std).all():
                std = None  # an estimator that states no σ (all NaN): the configured noise
            if std is not None and (std.shape != self._shape or not np.isfinite(std).all()):
                as_float_array(std, "std", shape=self._shape)  # raises, naming the problem
            noise, big = self._noise_of(std)
            tau_ext = tau_ext.tau_ext
        qa, ta = joint_arrays(q, tau_ext, self.robot.nv)  # ta: a copy, kept by the estimate
        return self._solve_checked(qa, ta, noise, big, t, valid)

    def _solve_checked(
        self, q: FloatArray, tau_ext: FloatArray, noise: FloatArray | None, big: float,
        t: float | None, valid: bool,
    ) -> ContactWrenchEstimate:  # fmt: skip
        """:meth:`update` on checked arrays (τ_ext read-only, kept by the estimate)."""
        J = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)[self._rows]
        got = solve_weights(noise) if self._weigh else None
        if got is None:
            return solve_wrench(J, tau_ext, noise, big, t, valid, self._setup)
        w, c = got  # w = 1/(c·σ): the whitened noise is 1/c, λ keeps its meaning
        tw = tau_ext * w
        tw.setflags(write=False)
        inv = 1.0 / c
        wbig = inv if self._max_std is not None else math.nan
        est = solve_wrench(J * w, tw, self._unit * inv, wbig, t, valid, self._setup)
        est.__dict__["weights"] = w
        return est

    def solve_many(
        self, q: ArrayLike, tau_ext: ArrayLike, std: ArrayLike | None = None,
        valid: ArrayLike | None = None, *, threads: int | None = None,
    ) -> tuple[FloatArray, BoolArray]:  # fmt: skip
        """:meth:`update` over many samples: (Ŵ (N, 6) [f; m] world axes [N, N·m], valid (N,)).

        The same numbers as one :meth:`update` per sample (≤ 1e-12 relative): with the
        compiled core, all samples at once, in parallel (weighted or not, any component model,
        fixed or adaptive damping), the samples near a blind direction through a compiled SVD
        with the same criteria; only a sample whose stated std holds NaN goes through the
        per-sample path.

        Args:
            q: (N, nv) configurations [rad].
            tau_ext: (N, nv) external joint torques [N·m].
            std: (N, nv) their std [N·m] (rows of NaN: none stated), or None.
            valid: (N,) the estimates' validity, passed on (default all True).
            threads: cores for the compiled solve (default all this process may use).

        Raises:
            ShapeError: arrays of other shapes. NonFiniteError: NaN/Inf in q or τ_ext.
        """
        nv = self.robot.nv
        Q = as_float_array(q, "q", ndim=2)
        n = len(Q)
        T = as_float_array(tau_ext, "tau_ext", shape=(n, nv))
        Q = as_float_array(Q, "q", shape=(n, nv))
        S = None if std is None else as_float_array(std, "std", shape=(n, nv), finite=False)
        ok = np.ones(n, bool) if valid is None else np.asarray(valid, bool).reshape(n)
        out, todo = np.zeros((n, 6)), np.arange(n)
        if BACKEND == "compiled":  # the per-sample inputs (weights, floors) computed there
            nthreads = default_threads() if threads is None else max(1, int(threads))
            S_in = np.zeros(0) if S is None else np.ascontiguousarray(S)
            W, good = self._batch_core().run(np.ascontiguousarray(Q), np.ascontiguousarray(T),
                                             S_in, nthreads)  # fmt: skip
            if W.shape[1] == 6:
                out = W  # every component estimated: the solve's own array
            else:
                out[:, self.model_mask] = W
            todo = np.flatnonzero(~good)
        for k in todo.tolist():  # a stated std holding NaN (or no compiled core): per sample
            row = None if S is None or np.isnan(S[k]).all() else S[k]  # all NaN: none stated
            noise, bk = self._noise_of(row)
            tau = T[k].copy()
            tau.setflags(write=False)
            out[k] = self._solve_checked(Q[k], tau, noise, bk, None, bool(ok[k])).vector
        return out, ok

    def _batchable(self) -> bool:
        """Numeric damping and the compiled core built: the fused monitor's solve applies."""
        return self._setup["lam"] is not None and BACKEND == "compiled"

    def _batch_core(self) -> Any:
        """The compiled solve at this point (built on first use, again after set_point)."""
        if self._point_core is None:
            rows = [int(i) for i in np.flatnonzero(self.model_mask)]
            self._point_core = point_force_core(
                self._model, self._fid, rows, self._setup["lam"], self._rtol, self._max_std,
                self._noise, self._big, self._weigh,
            )  # fmt: skip
        return self._point_core

    def _fused_constants(self, std: FloatArray | None) -> tuple[float, FloatArray, dict[str, Any]]:
        """The fused monitor step's constants for an estimate std (None: the configured noise).

        floor², the weights of a weighted solve (empty: none) and the static fields of the
        estimates, as :meth:`_solve_checked` and ``solve.solve_wrench`` set them.
        """
        noise, big = self._noise_of(std)
        setup = self._setup
        got = solve_weights(noise) if self._weigh else None
        base: dict[str, Any] = dict(setup["fast"], damping=setup["lam"], noise=noise)
        weights = np.zeros(0)
        if got is not None:
            weights, c = got
            base["noise"], base["weights"] = self._unit * (1.0 / c), weights
            big = 1.0 / c if self._max_std is not None else math.nan
        floor2 = 0.0
        if self._max_std is not None and base["noise"] is not None:
            floor2 = (big / self._max_std) ** 2
            floor2 = floor2 if floor2 == floor2 else math.inf
        return floor2, np.ascontiguousarray(weights, dtype=float), base

    def _noise_of(self, std: FloatArray | None) -> tuple[FloatArray | None, float]:
        """(noise, its max) for an estimate's ``std`` (None: the configured noise)."""
        if std is None:
            return self._noise, self._big
        return std, float(np.max(std)) if self._max_std is not None else math.nan
