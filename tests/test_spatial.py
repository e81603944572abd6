import numpy as np
import pinocchio as pin
import pytest

from forcesense.errors import FrameMismatchError, InputError, NonFiniteError, ShapeError
from forcesense.spatial import (
    Wrench,
    adjoint,
    check_transform,
    from_pin_force,
    invert_transform,
    make_transform,
    quaternion_to_rotation,
    rotation_to_quaternion,
    rpy_to_rotation,
    shift_wrench,
    skew,
    to_pin_force,
    transform_wrench,
    unskew,
    wrench_adjoint,
)


def random_transform(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return make_transform(quaternion_to_rotation(q), rng.normal(size=3))


def to_se3(T):
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def test_skew_is_cross_product_and_unskew_inverts():
    rng = np.random.default_rng(0)
    for _ in range(10):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
        np.testing.assert_allclose(unskew(skew(a)), a, atol=1e-15)
        np.testing.assert_allclose(skew(a), -skew(a).T, atol=0)
    stack = rng.normal(size=(5, 3))
    assert skew(stack).shape == (5, 3, 3)


def test_wrench_transform_matches_pinocchio_se3_act():
    rng = np.random.default_rng(1)
    for _ in range(20):
        T_a_b = random_transform(rng)
        w_b = rng.normal(size=6)
        expected = to_se3(T_a_b).act(pin.Force(w_b)).vector
        np.testing.assert_allclose(transform_wrench(T_a_b, w_b), expected, atol=1e-12)
        np.testing.assert_allclose(wrench_adjoint(T_a_b), to_se3(T_a_b).dualAction, atol=1e-12)
        np.testing.assert_allclose(adjoint(T_a_b), to_se3(T_a_b).action, atol=1e-12)
        wrench = Wrench.from_vector(w_b, "b").in_frame(T_a_b, "a")
        assert wrench.frame == "a" and wrench.point == "a"
        np.testing.assert_allclose(wrench.vector, expected, atol=1e-12)


def test_power_is_invariant_under_change_of_frame():
    rng = np.random.default_rng(2)
    for _ in range(20):
        T_a_b = random_transform(rng)
        twist_b, wrench_b = rng.normal(size=6), rng.normal(size=6)
        twist_a = adjoint(T_a_b) @ twist_b
        wrench_a = transform_wrench(T_a_b, wrench_b)
        assert twist_a @ wrench_a == pytest.approx(twist_b @ wrench_b, rel=1e-12, abs=1e-12)


def test_round_trip_and_batch():
    rng = np.random.default_rng(3)
    T_a_b = random_transform(rng)
    w = rng.normal(size=(7, 6))
    back = transform_wrench(invert_transform(T_a_b), transform_wrench(T_a_b, w))
    np.testing.assert_allclose(back, w, atol=1e-12)
    np.testing.assert_allclose(invert_transform(T_a_b) @ T_a_b, np.eye(4), atol=1e-12)


def test_pure_translation_lever_arm_by_hand():
    # A 10 N force along +z through b's origin; a's origin lies 0.2 m behind b along x, so about
    # a's origin the torque is r × f = (0.2, 0, 0) × (0, 0, 10) = (0, -2, 0).
    T_a_b = make_transform(np.eye(3), [0.2, 0.0, 0.0])
    w_a = transform_wrench(T_a_b, [0, 0, 10, 0, 0, 0])
    np.testing.assert_allclose(w_a, [0, 0, 10, 0, -2.0, 0], atol=1e-15)
    # Shifting the reference point by r: tau' = tau - r × f.
    np.testing.assert_allclose(
        shift_wrench([0, 0, 10, 0, 0, 0], [0.1, 0, 0]), [0, 0, 10, 0, 1.0, 0], atol=1e-15
    )


def test_shifted_then_in_frame_equals_pinocchio():
    rng = np.random.default_rng(4)
    T_a_b = random_transform(rng)
    r = rng.normal(size=3)
    w = Wrench.from_vector(rng.normal(size=6), "b", point="contact")
    with pytest.raises(FrameMismatchError, match="shifted"):
        w.in_frame(T_a_b, "a")
    # torque about the contact point c = origin + (-r) relative to b: shift by r back to origin.
    at_origin = w.shifted(r, point="b")
    expected = to_se3(T_a_b).act(pin.Force(at_origin.vector)).vector
    np.testing.assert_allclose(at_origin.in_frame(T_a_b, "a").vector, expected, atol=1e-12)


def test_pin_force_conversions_keep_linear_first():
    w = Wrench([1, 2, 3], [4, 5, 6], "sensor")
    f = w.to_pin()
    np.testing.assert_array_equal(f.linear, [1, 2, 3])
    np.testing.assert_array_equal(f.angular, [4, 5, 6])
    back = from_pin_force(f, "sensor")
    assert back == w
    np.testing.assert_array_equal(to_pin_force(np.arange(6.0)).vector, np.arange(6.0))


def test_wrench_is_frozen_and_copies_input():
    force = np.array([1.0, 2.0, 3.0])
    w = Wrench(force, np.zeros(3), "tool")
    force[0] = 99.0
    assert w.force[0] == 1.0
    with pytest.raises(ValueError):
        w.force[0] = 5.0
    with pytest.raises(AttributeError):
        w.frame = "other"  # type: ignore[misc]


def test_wrench_algebra_checks_frames():
    a = Wrench.from_vector(np.ones(6), "sensor")
    np.testing.assert_array_equal((a + a).vector, 2 * np.ones(6))
    np.testing.assert_array_equal((a - a).vector, np.zeros(6))
    with pytest.raises(FrameMismatchError, match="in_frame"):
        a + Wrench.zero("base")


def test_rotations():
    rng = np.random.default_rng(5)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    R = quaternion_to_rotation(q)
    np.testing.assert_allclose(R, pin.Quaternion(q[3], *q[:3]).matrix(), atol=1e-12)
    q2 = rotation_to_quaternion(R)
    np.testing.assert_allclose(quaternion_to_rotation(q2), R, atol=1e-12)
    np.testing.assert_allclose(rpy_to_rotation(0.1, -0.4, 2.0), pin.rpy.rpyToMatrix(0.1, -0.4, 2.0))


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ShapeError, match="wrench_in_b"):
        transform_wrench(np.eye(4), np.zeros(5))
    with pytest.raises(NonFiniteError, match="force"):
        Wrench([np.nan, 0, 0], [0, 0, 0], "sensor")
    with pytest.raises(InputError, match="orthonormal"):
        make_transform(2 * np.eye(3), np.zeros(3))
    with pytest.raises(InputError, match="reflection"):
        make_transform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(InputError, match="unit quaternion"):
        quaternion_to_rotation([0, 0, 0, 2.0])
    bad = np.eye(4)
    bad[3, 0] = 1.0
    with pytest.raises(InputError, match="last row"):
        check_transform(bad)
    with pytest.raises(InputError, match="frame"):
        Wrench(np.zeros(3), np.zeros(3), "")


def test_cross_matches_numpy_over_batches():
    from forcesense.spatial import cross

    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(4, 5, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-14)
    with pytest.raises(ShapeError):
        cross(np.zeros((2, 4)), np.zeros(3))
