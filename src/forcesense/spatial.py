"""Spatial algebra shared by every level: wrenches, skew matrices, rotations, frame changes.

Conventions (see ``docs/conventions.md``): a wrench is ``[force; torque]`` = ``[fx, fy, fz, tx,
ty, tz]`` in [N, N·m]; a twist is ``[linear; angular]`` in [m/s, rad/s]; ``T_a_b`` is the 4×4
homogeneous transform that maps coordinates in frame ``b`` to frame ``a`` (the pose of ``b`` in
``a``), ``R_a_b`` its rotation and ``p_a_b`` its translation [m]. A wrench's torque is taken about
a reference point; :class:`Wrench` records the frame it is expressed in and the point it refers to.

Moving a wrench from frame ``b`` to frame ``a`` (reference point moving from the origin of ``b``
to the origin of ``a``) uses the dual adjoint::

    f_a = R_a_b f_b
    tau_a = R_a_b tau_b + p_a_b × (R_a_b f_b)

which is what Pinocchio's ``SE3.act(Force)`` computes, and keeps power invariant: the twist of a
body moved by the adjoint, dotted with the wrench moved by the dual adjoint, gives the same
number in every frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import FrameMismatchError, InputError, ShapeError

if TYPE_CHECKING:  # pragma: no cover
    import pinocchio as pin

__all__ = [
    "Wrench",
    "adjoint",
    "check_rotation",
    "check_transform",
    "cross",
    "from_pin_force",
    "invert_transform",
    "make_transform",
    "quaternion_to_rotation",
    "rotation_to_quaternion",
    "rpy_to_rotation",
    "shift_wrench",
    "skew",
    "to_pin_force",
    "transform_wrench",
    "unskew",
    "wrench_adjoint",
]

_ROT_TOL = 1e-6


def skew(v: ArrayLike) -> FloatArray:
    """Return the 3×3 skew-symmetric matrix S(v) with S(v)·w = v × w.

    Args:
        v: a 3-vector, or an array of shape (..., 3) for a stack of matrices.
    """
    a = as_float_array(v, "v")
    if a.shape[-1:] != (3,):
        raise ShapeError(f"v must have shape (..., 3), got {a.shape}", field="v")
    x, y, z = a[..., 0], a[..., 1], a[..., 2]
    S = np.zeros((*a.shape, 3))  # filled in place: a few times faster than stacking
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -z, y, -x
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = z, -y, x
    return S


def cross(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Cross products a × b over the last axis of (..., 3) arrays (broadcast against each other).

    The kernel of the batched contact fits: the same products as ``np.cross`` written out per
    component, cheaper on many small vectors. No NaN check (the callers' inputs are checked).

    Raises:
        ShapeError: a last axis that is not of length 3.
    """
    a, b = np.asarray(a), np.asarray(b)
    if a.shape[-1:] != (3,) or b.shape[-1:] != (3,):
        raise ShapeError(f"cross needs (..., 3) arrays, got {a.shape} and {b.shape}", field="a")
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def unskew(S: ArrayLike) -> FloatArray:
    """Return v from a skew-symmetric matrix S(v) (the antisymmetric part is used)."""
    m = as_float_array(S, "S")
    if m.shape[-2:] != (3, 3):
        raise ShapeError(f"S must have shape (..., 3, 3), got {m.shape}", field="S")
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )


def check_rotation(R: ArrayLike, name: str = "R") -> FloatArray:
    """Return ``R`` as a float array after checking it is a proper rotation (RᵀR = I, det +1).

    Raises:
        ShapeError: not 3×3.
        InputError: not orthonormal or a reflection; the message gives the deviation.
    """
    m = as_float_array(R, name)
    if m.shape[-2:] != (3, 3):
        raise ShapeError(f"{name} must have shape (..., 3, 3), got {m.shape}", field=name)
    err = np.max(np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)), initial=0.0)
    if err > _ROT_TOL:
        raise InputError(
            f"{name} is not orthonormal (max |RᵀR − I| = {err:.2e}); "
            "re-orthonormalize it (for example with scipy's Rotation.from_matrix)",
            field=name,
        )
    if np.any(np.linalg.det(m) < 0):
        raise InputError(f"{name} has determinant −1 (a reflection, not a rotation)", field=name)
    return m


def make_transform(R_a_b: ArrayLike, p_a_b: ArrayLike) -> FloatArray:
    """Return the 4×4 transform ``T_a_b`` from a rotation [-] and a translation [m]."""
    R = check_rotation(R_a_b, "R_a_b")
    p = as_float_array(p_a_b, "p_a_b", shape=(3,))
    if R.shape != (3, 3):
        raise ShapeError(f"R_a_b must have shape (3, 3), got {R.shape}", field="R_a_b")
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def check_transform(T: ArrayLike, name: str = "T") -> FloatArray:
    """Return ``T`` after checking it is a 4×4 rigid transform with a proper rotation."""
    m = as_float_array(T, name, shape=(4, 4))
    check_rotation(m[:3, :3], f"{name}[:3, :3]")
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-12):
        raise InputError(f"{name}'s last row must be [0, 0, 0, 1], got {m[3]}", field=name)
    return m


def invert_transform(T_a_b: ArrayLike) -> FloatArray:
    """Return ``T_b_a`` = ``T_a_b``⁻¹ (exactly, using Rᵀ)."""
    T = check_transform(T_a_b, "T_a_b")
    R, p = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ p
    return out


def rpy_to_rotation(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Return R = Rz(yaw)·Ry(pitch)·Rx(roll), the URDF/ROS roll-pitch-yaw convention [rad]."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def quaternion_to_rotation(q_xyzw: ArrayLike) -> FloatArray:
    """Return the rotation of a unit quaternion given as [x, y, z, w] (ROS and Pinocchio order).

    Raises:
        InputError: the quaternion's norm is far from 1 (|‖q‖ − 1| > 1e-3).
    """
    q = as_float_array(q_xyzw, "q_xyzw", shape=(4,))
    n = np.linalg.norm(q)
    if abs(n - 1.0) > 1e-3:
        raise InputError(
            f"q_xyzw must be a unit quaternion [x, y, z, w], got norm {n:.6f}", field="q_xyzw"
        )
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quaternion(R: ArrayLike) -> FloatArray:
    """Return the unit quaternion [x, y, z, w] of a rotation, with w ≥ 0."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(check_rotation(R)).as_quat()
    return q if q[3] >= 0 else -q


def adjoint(T_a_b: ArrayLike) -> FloatArray:
    """Return the 6×6 adjoint that maps a twist [v; ω] in ``b`` to frame ``a``.

    ``Ad = [[R, S(p)·R], [0, R]]`` with the twist's linear velocity taken at the frame origin.
    """
    T = check_transform(T_a_b, "T_a_b")
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = skew(p) @ R
    Ad[3:, 3:] = R
    return Ad


def wrench_adjoint(T_a_b: ArrayLike) -> FloatArray:
    """Return the 6×6 dual adjoint X with ``wrench_in_a = X · wrench_in_b``.

    ``X = [[R, 0], [S(p)·R, R]]`` = Ad(T_b_a)ᵀ, for wrenches [f; τ] whose torque is about the
    origin of their frame.
    """
    T = check_transform(T_a_b, "T_a_b")
    R, p = T[:3, :3], T[:3, 3]
    X = np.zeros((6, 6))
    X[:3, :3] = R
    X[3:, :3] = skew(p) @ R
    X[3:, 3:] = R
    return X


def transform_wrench(T_a_b: ArrayLike, wrench_in_b: ArrayLike) -> FloatArray:
    """Move wrench arrays [f; τ] of shape (6,) or (N, 6) from frame ``b`` to frame ``a``.

    The reference point moves from the origin of ``b`` to the origin of ``a``.
    """
    w = as_float_array(wrench_in_b, "wrench_in_b", ndim=(1, 2))
    if w.shape[-1] != 6:
        raise ShapeError(
            f"wrench_in_b must have shape (6,) or (N, 6) as [Fx Fy Fz Mx My Mz], got {w.shape}",
            field="wrench_in_b",
        )
    return w @ wrench_adjoint(T_a_b).T


def shift_wrench(wrench: ArrayLike, r: ArrayLike) -> FloatArray:
    """Move the reference point of wrench arrays by ``r`` [m], expressed in the wrench's frame.

    The torque about the new point ``p + r`` is ``τ − r × f``; the force is unchanged.
    """
    w = as_float_array(wrench, "wrench", ndim=(1, 2))
    if w.shape[-1] != 6:
        raise ShapeError(f"wrench must have shape (6,) or (N, 6), got {w.shape}", field="wrench")
    rr = as_float_array(r, "r", shape=(3,))
    out = w.copy()
    out[..., 3:] = w[..., 3:] - np.cross(rr, w[..., :3])
    return out


@dataclass(frozen=True)
class Wrench:
    """A wrench the environment applies to the robot or sensor, in a named frame.

    Attributes:
        force: [Fx, Fy, Fz] in [N], expressed in ``frame``.
        torque: [Mx, My, Mz] in [N·m], about ``point``, expressed in ``frame``.
        frame: name of the frame the components are expressed in.
        point: name of the reference point the torque is taken about; by default the origin of
            ``frame``. Frame changes with :meth:`in_frame` always refer the result to the origin of
            the new frame.
    """

    force: FloatArray
    torque: FloatArray
    frame: str
    point: str = field(default="")

    def __post_init__(self) -> None:
        f = as_float_array(self.force, "force", shape=(3,), readonly=True)
        t = as_float_array(self.torque, "torque", shape=(3,), readonly=True)
        if not isinstance(self.frame, str) or not self.frame:
            raise InputError("frame must be a non-empty frame name, e.g. 'sensor'", field="frame")
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "torque", t)
        object.__setattr__(self, "point", self.point or self.frame)

    @classmethod
    def from_vector(cls, vector: ArrayLike, frame: str, point: str = "") -> Wrench:
        """Build from a 6-vector [Fx, Fy, Fz, Mx, My, Mz] in [N, N·m]."""
        v = as_float_array(vector, "vector", shape=(6,))
        return cls(v[:3], v[3:], frame, point)

    @classmethod
    def zero(cls, frame: str) -> Wrench:
        """Return the zero wrench in ``frame``."""
        return cls(np.zeros(3), np.zeros(3), frame)

    @property
    def vector(self) -> FloatArray:
        """The 6-vector [f; τ] (a fresh copy)."""
        return np.concatenate([self.force, self.torque])

    def in_frame(self, T_new_self: ArrayLike, new_frame: str) -> Wrench:
        """Express this wrench in ``new_frame``, about that frame's origin.

        Args:
            T_new_self: 4×4 pose of this wrench's frame in ``new_frame`` (maps this frame's
                coordinates to ``new_frame``'s). Only valid when the torque is about this
                frame's origin (``point == frame``); otherwise call :meth:`shifted` first.
            new_frame: name of the frame the result is expressed in.
        """
        if self.point != self.frame:
            raise FrameMismatchError(
                f"this wrench's torque is about {self.point!r}, not the origin of {self.frame!r};"
                " call shifted(r, point=frame) to refer it to the frame origin first",
                field="point",
            )
        return Wrench.from_vector(transform_wrench(T_new_self, self.vector), new_frame)

    def shifted(self, r: ArrayLike, point: str) -> Wrench:
        """Refer the torque to the point ``point`` at offset ``r`` [m] from the current one.

        ``r`` is expressed in this wrench's frame.
        """
        return Wrench.from_vector(shift_wrench(self.vector, r), self.frame, point)

    def __add__(self, other: object) -> Wrench:
        if not isinstance(other, Wrench):
            return NotImplemented
        if (other.frame, other.point) != (self.frame, self.point):
            raise FrameMismatchError(
                f"cannot add a wrench in {other.frame!r} about {other.point!r} to one in "
                f"{self.frame!r} about {self.point!r}; move one with in_frame() first"
            )
        return Wrench(self.force + other.force, self.torque + other.torque, self.frame, self.point)

    def __neg__(self) -> Wrench:
        return Wrench(-self.force, -self.torque, self.frame, self.point)

    def __sub__(self, other: object) -> Wrench:
        if not isinstance(other, Wrench):
            return NotImplemented
        return self + (-other)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Wrench):
            return NotImplemented
        return (
            (self.frame, self.point) == (other.frame, other.point)
            and bool(np.array_equal(self.force, other.force))
            and bool(np.array_equal(self.torque, other.torque))
        )

    __hash__ = None  # type: ignore[assignment]

    def to_pin(self) -> pin.Force:
        """Return the Pinocchio ``pin.Force`` (linear first, like ours)."""
        return to_pin_force(self.vector)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-friendly dict."""
        return {
            "force": self.force.tolist(),
            "torque": self.torque.tolist(),
            "frame": self.frame,
            "point": self.point,
        }


def to_pin_force(wrench: ArrayLike | Wrench) -> pin.Force:
    """Convert a 6-vector [f; τ] or a :class:`Wrench` to ``pin.Force`` (same order)."""
    import pinocchio as pin

    v = (
        wrench.vector
        if isinstance(wrench, Wrench)
        else as_float_array(wrench, "wrench", shape=(6,))
    )
    return pin.Force(np.asarray(v[:3]), np.asarray(v[3:]))


def from_pin_force(force: pin.Force, frame: str, point: str = "") -> Wrench:
    """Convert a ``pin.Force`` to a :class:`Wrench` expressed in ``frame``."""
    return Wrench(np.array(force.linear), np.array(force.angular), frame, point)
