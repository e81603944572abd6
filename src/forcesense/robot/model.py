"""The robot model over Pinocchio: dynamics, frames, Jacobians and link surfaces of any URDF.

``RobotModel.from_urdf`` loads a URDF (through :func:`.urdf.read_urdf`), locks chosen joints at
a reference configuration (the Panda's fingers by default for the bundled Panda) and keeps the
joint names and limits, so recordings can be matched by name. Dynamics follow
``M(q)·q̈ + C(q, q̇)·q̇ + g(q) = τ + τ_ext`` with τ the motor (joint) torque and τ_ext the joint
torque of external wrenches; all quantities are in SI, positions in [rad] or [m], Jacobians map
joint velocities to the twist [v; ω] of a point, in world-aligned axes (Pinocchio's
``LOCAL_WORLD_ALIGNED``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ShapeError
from forcesense.robot.bundled import bundled_robot, bundled_urdf, share_dir
from forcesense.robot.meshes import ConvexHull, LinkMesh, convex_hull, load_mesh_file, merge_meshes
from forcesense.robot.urdf import UrdfError, UrdfText, read_urdf
from forcesense.spatial import skew

__all__ = ["RobotModel", "load_robot"]


class RobotModel:
    """A fixed-base robot: Pinocchio model, joint names and limits, link meshes.

    Build it with :meth:`from_urdf` or :func:`load_robot`. Methods take ``q``, ``v``, ``a`` as
    (nv,) arrays in the order of :attr:`joint_names` [rad, rad/s, rad/s² or m, m/s, m/s²].
    """

    def __init__(
        self,
        model: pin.Model,
        geometry: pin.GeometryModel | None,
        urdf: UrdfText,
        locked_joints: tuple[str, ...],
        end_effector: str | None = None,
        name: str | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise InputError(
                f"{urdf.path}: the model has nq = {model.nq} != nv = {model.nv}; forcesense "
                "supports fixed-base robots with revolute and prismatic joints",
                field="urdf",
            )
        self.model = model
        self.data = model.createData()
        self.geometry = geometry
        self.urdf = urdf
        self.locked_joints = locked_joints
        self.name = name or urdf.robot_name
        self.joint_names: tuple[str, ...] = tuple(model.names[i] for i in range(1, model.njoints))
        self.end_effector = end_effector
        self.nv = int(model.nv)

    # ----------------------------------------------------------------------------- loading
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        package_dirs: Sequence[str | os.PathLike[str]] = (),
        *,
        locked_joints: Sequence[str] = (),
        reference_q: ArrayLike | None = None,
        end_effector: str | None = None,
        load_meshes: bool = True,
        name: str | None = None,
    ) -> RobotModel:
        """Load a URDF into Pinocchio, locking ``locked_joints``.

        Args:
            path: the URDF file.
            package_dirs: folders that contain the packages of ``package://`` URIs.
            locked_joints: joints to fix at ``reference_q`` (e.g. gripper fingers).
            reference_q: full configuration (before locking) at which locked joints are fixed
                [rad, m]; default the neutral configuration.
            end_effector: the frame that carries the tool.
            load_meshes: also build the collision geometry (needed for link meshes).
            name: a name for the robot (default the URDF's).

        Raises:
            UrdfError: missing, malformed or mesh-less URDF. InputError: a locked joint that
                does not exist (the message lists the joints).
        """
        urdf = read_urdf(path, package_dirs, require_meshes=load_meshes)
        try:
            model = pin.buildModelFromXML(urdf.text)
            geom = (
                pin.buildGeomFromUrdfString(model, urdf.text, pin.GeometryType.COLLISION)
                if load_meshes
                else None
            )
        except (RuntimeError, ValueError) as exc:
            raise UrdfError(f"Pinocchio cannot build {urdf.path}: {exc}", field="urdf") from None
        names = [model.names[i] for i in range(1, model.njoints)]
        unknown = [j for j in locked_joints if j not in names]
        if unknown:
            raise InputError(
                f"locked joint(s) {unknown} do not exist in {urdf.path}; its joints are "
                f"{', '.join(names)}",
                field="locked_joints",
            )
        if locked_joints:
            q_ref = (
                pin.neutral(model)
                if reference_q is None
                else as_float_array(reference_q, "reference_q", shape=(model.nq,))
            )
            ids = [model.getJointId(j) for j in locked_joints]
            if geom is not None:
                model, geom = pin.buildReducedModel(model, geom, ids, q_ref)
            else:
                model = pin.buildReducedModel(model, ids, q_ref)
        if end_effector is not None and not model.existFrame(end_effector):
            raise InputError(
                f"end-effector frame {end_effector!r} not in {urdf.path}", field="end_effector"
            )
        return cls(model, geom, urdf, tuple(locked_joints), end_effector, name)

    # ----------------------------------------------------------------------------- names
    @property
    def frame_names(self) -> tuple[str, ...]:
        """All Pinocchio frame names."""
        return tuple(f.name for f in self.model.frames)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of the links (Pinocchio BODY frames), base first."""
        return tuple(f.name for f in self.model.frames if f.type == pin.FrameType.BODY)

    def frame_id(self, frame: str) -> int:
        """Return the id of ``frame``; unknown frames raise a list of the links."""
        if not self.model.existFrame(frame):
            raise InputError(
                f"frame {frame!r} not in robot {self.name}; links: {', '.join(self.link_names)}",
                field="frame",
            )
        return int(self.model.getFrameId(frame))

    def joint_order(self, names: Sequence[str]) -> np.ndarray:
        """Return indices that reorder columns named ``names`` into :attr:`joint_names` order.

        Raises:
            InputError: a joint of the model is missing from ``names``.
        """
        missing = [j for j in self.joint_names if j not in names]
        if missing:
            raise InputError(
                f"joints {missing} of robot {self.name} are missing from the data (it has "
                f"{list(names)})",
                field="joint_names",
            )
        return np.array([list(names).index(j) for j in self.joint_names])

    # ----------------------------------------------------------------------------- limits
    @property
    def q_lower(self) -> FloatArray:
        """Lower joint position limits [rad or m]."""
        return np.array(self.model.lowerPositionLimit)

    @property
    def q_upper(self) -> FloatArray:
        """Upper joint position limits [rad or m]."""
        return np.array(self.model.upperPositionLimit)

    @property
    def velocity_limit(self) -> FloatArray:
        """Joint velocity limits from the URDF [rad/s or m/s]."""
        return np.array(self.model.velocityLimit)

    @property
    def torque_limit(self) -> FloatArray:
        """Joint effort limits from the URDF [N·m or N]."""
        return np.array(self.model.effortLimit)

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.1) -> FloatArray:
        """Return a uniformly random q inside the limits, ``margin`` (fraction) from each end."""
        lo, hi = self.q_lower, self.q_upper
        span = hi - lo
        return lo + span * (margin + (1 - 2 * margin) * rng.random(self.nv))

    # ----------------------------------------------------------------------------- dynamics
    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        arr = as_float_array(q, name, ndim=1)
        if arr.shape != (self.nv,):
            raise ShapeError(
                f"{name} must have {self.nv} values (joints {', '.join(self.joint_names)}), "
                f"got {arr.shape}",
                field=name,
            )
        return arr

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """M(q) (nv, nv) [kg·m²], symmetric."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """C(q, q̇) (nv, nv) with Ṁ − 2C skew-symmetric [kg·m²/s]."""
        return np.array(
            pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._q(v, "v"))
        )

    def gravity(self, q: ArrayLike) -> FloatArray:
        """g(q) (nv,) [N·m]: the torque that holds the robot still against gravity."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._q(q)))

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """C(q, q̇)·q̇ + g(q) (nv,) [N·m]."""
        return np.array(pin.nonLinearEffects(self.model, self.data, self._q(q), self._q(v, "v")))

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """τ = M·q̈ + C·q̇ + g (RNEA) (nv,) [N·m]."""
        return np.array(
            pin.rnea(self.model, self.data, self._q(q), self._q(v, "v"), self._q(a, "a"))
        )

    def torque_regressor(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """Y (nv, 10·nbodies) with τ = Y·π for the bodies' inertial parameters π (Pinocchio)."""
        return np.array(
            pin.computeJointTorqueRegressor(
                self.model, self.data, self._q(q), self._q(v, "v"), self._q(a, "a")
            )
        )

    # ----------------------------------------------------------------------------- kinematics
    def frame_pose(self, q: ArrayLike, frame: str) -> FloatArray:
        """T_world_frame (4, 4) at configuration q."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return np.array(self.data.oMf[fid].homogeneous)

    def point_jacobian(self, q: ArrayLike, frame: str, point_in_frame: ArrayLike) -> FloatArray:
        """Jacobian (6, nv) of the twist [v; ω] of a point fixed to ``frame``, world axes.

        Args:
            q: configuration.
            frame: the link (or any frame) the point moves with.
            point_in_frame: (3,) the point in that frame [m].
        """
        fid = self.frame_id(frame)
        p = as_float_array(point_in_frame, "point_in_frame", shape=(3,))
        qq = self._q(q)
        pin.computeJointJacobians(self.model, self.data, qq)
        pin.framesForwardKinematics(self.model, self.data, qq)
        J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        R = self.data.oMf[fid].rotation
        r = R @ p  # from the frame origin to the point, world axes
        J = np.array(J)
        # v_point = v_origin + ω × r: J_point = [[I, −S(r)], [0, I]]·J_frame (the seed's J_c).
        J[:3] -= skew(r) @ J[3:]
        return J

    # ----------------------------------------------------------------------------- surfaces
    @cached_property
    def link_meshes(self) -> dict[str, LinkMesh]:
        """Collision surface mesh of each link that has one, in the link's frame [m]."""
        if self.geometry is None:
            raise InputError("this model was loaded with load_meshes=False", field="meshes")
        parts: dict[str, list[tuple[FloatArray, np.ndarray]]] = {}
        for go in self.geometry.geometryObjects:
            if not go.meshPath or not Path(go.meshPath).is_file():
                continue
            frame = self.model.frames[go.parentFrame]
            link = frame.name
            # geometry placement is relative to the parent joint; express it in the link frame
            T_link_geom = frame.placement.inverse() * go.placement
            v, f = load_mesh_file(go.meshPath, np.asarray(go.meshScale))
            v_link = v @ np.array(T_link_geom.rotation).T + np.array(T_link_geom.translation)
            parts.setdefault(link, []).append((v_link, f))
        return {link: merge_meshes(link, p) for link, p in parts.items()}

    @cached_property
    def link_hulls(self) -> dict[str, ConvexHull]:
        """Convex hull of each link's collision mesh (link frame), where it has a volume."""
        return {k: h for k, m in self.link_meshes.items() if (h := convex_hull(m)) is not None}

    def touchable(
        self, q: ArrayLike, link: str, points_in_link: ArrayLike, clearance: float = 3e-3
    ) -> np.ndarray:
        """Which surface points of ``link`` a finger could touch at ``q``: (N,) bool.

        A point is hidden when it lies inside, or closer than ``clearance`` [m] to, the convex
        hull of another link (links overlap at the joints; a face a neighbour covers cannot be
        touched). Distances outside a hull are measured by its farthest face plane.

        Raises:
            InputError: a model without meshes, an unknown link. ShapeError: points not (N, 3).
        """
        qq = self._q(q)
        pts = as_float_array(points_in_link, "points_in_link", ndim=2)
        if pts.shape[1] != 3:
            raise ShapeError(f"points_in_link must be (N, 3), got {pts.shape}",
                             field="points_in_link")  # fmt: skip
        T_world_link = self.frame_pose(qq, link)
        p_world = pts @ T_world_link[:3, :3].T + T_world_link[:3, 3]
        hidden = np.zeros(len(pts), dtype=bool)
        for other, hull in self.link_hulls.items():
            if other == link:
                continue
            T = self.frame_pose(qq, other)
            x = (p_world - T[:3, 3]) @ T[:3, :3]  # into the other link's frame
            near = np.einsum("ni,ni->n", x - hull.center, x - hull.center) < (
                hull.radius + clearance) ** 2  # fmt: skip
            if near.any():
                hidden[near] |= hull.outside_distance(x[near]) < clearance
        return ~hidden


def load_robot(name: str, *, load_meshes: bool = True) -> RobotModel:
    """Load a bundled robot by name (``forcesense robots`` lists them).

    Raises:
        InputError: unknown name (the message lists the bundled robots).
    """
    info = bundled_robot(name)
    return RobotModel.from_urdf(
        bundled_urdf(info.name),
        [share_dir()],
        locked_joints=info.locked_joints,
        end_effector=info.end_effector,
        load_meshes=load_meshes,
        name=info.name,
    )
