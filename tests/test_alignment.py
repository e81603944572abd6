import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from forcesense.errors import (
    ForcesenseError,
    GeometryError,
    InputError,
    NonFiniteError,
    ObservabilityError,
    ShapeError,
)
from forcesense.ftsensor import (
    AlignmentResult,
    SignReport,
    check_axis_signs,
    estimate_alignment,
)
from forcesense.spatial import (
    Wrench,
    make_transform,
    rpy_to_rotation,
    transform_wrench,
    wrench_adjoint,
)

NOISE = np.array([0.05] * 3 + [0.002] * 3)  # [N, N·m]
RZ_PI = rpy_to_rotation(0.0, 0.0, np.pi)


def loads(rng, n=50):
    """Random wrenches in the sensor frame [N, N·m]."""
    return np.hstack([rng.normal(0.0, 10.0, (n, 3)), rng.normal(0.0, 0.5, (n, 3))])


def scenario(seed, *, p=(0.0, 0.0, 0.0), n=50, noise=NOISE):
    """Return (R_true, p_true, noisy sensor readings, exact reference wrenches)."""
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=rng).as_matrix()
    true_in_sensor = loads(rng, n)
    wrench_in_ref = transform_wrench(make_transform(R, p), true_in_sensor)
    return R, np.asarray(p, float), true_in_sensor + rng.normal(size=(n, 6)) * noise, wrench_in_ref


def rotation_error(R_true, R_est):
    """e with R_true = exp(S(e))·R_est [rad], the convention of rotation_cov."""
    return Rotation.from_matrix(R_true @ R_est.T).as_rotvec()


# ---------------------------------------------------------------- estimation


def test_recovers_random_rotation_with_consistent_uncertainty():
    R, _, ws, wr = scenario(0)
    res = estimate_alignment(ws, wr)
    e = rotation_error(R, res.R_ref_sensor)
    assert np.degrees(np.linalg.norm(e)) < 0.5
    assert np.all(np.abs(e) / res.rotation_std < 4)
    assert e @ np.linalg.solve(res.rotation_cov, e) < chi2.ppf(0.999, 3)
    assert res.n_samples == 50 and res.bias is None
    assert res.parameter_names == ("rotation_x", "rotation_y", "rotation_z")
    np.testing.assert_allclose(res.p_ref_sensor, 0.0)
    np.testing.assert_allclose(res.residual_rms, NOISE, rtol=0.35)


def test_reported_uncertainty_is_calibrated_over_many_draws():
    stats = []
    for seed in range(40):
        R, p, ws, wr = scenario(100 + seed, p=(0.03, -0.02, 0.08))
        res = estimate_alignment(ws, wr, p_ref_sensor=p)
        e = rotation_error(R, res.R_ref_sensor)
        stats.append(e @ np.linalg.solve(res.rotation_cov, e))
    assert 2.0 < np.mean(stats) < 4.5  # χ²(3) has mean 3


def test_forces_only_gives_rotation_without_translation():
    R, _, ws, wr = scenario(1, p=(0.1, 0.2, -0.1))  # torques ignored: the offset is irrelevant
    res = estimate_alignment(ws[:, :3], wr[:, :3])
    assert np.degrees(np.linalg.norm(rotation_error(R, res.R_ref_sensor))) < 0.5
    assert res.p_ref_sensor is None and res.translation_std is None
    np.testing.assert_array_equal(res.T_ref_sensor[:3, 3], 0.0)
    assert res.residual_rms.shape == (3,) and res.sign_report.axis_names == ("Fx", "Fy", "Fz")


def test_recovers_translation_from_torques():
    p_true = (0.031, -0.012, 0.074)
    R, p, ws, wr = scenario(2, p=p_true)
    res = estimate_alignment(ws, wr, estimate_translation=True)
    assert np.max(np.abs(res.p_ref_sensor - p)) < 1e-3
    assert np.all(np.abs(res.p_ref_sensor - p) / res.translation_std < 4)
    assert np.degrees(np.linalg.norm(rotation_error(R, res.R_ref_sensor))) < 0.5
    np.testing.assert_allclose(res.T_ref_sensor, make_transform(res.R_ref_sensor, res.p_ref_sensor))


def test_a_wrong_fixed_offset_shows_in_the_torque_residual():
    _, p, ws, wr = scenario(3, p=(0.05, 0.0, 0.05))
    good = estimate_alignment(ws, wr, p_ref_sensor=p)
    assumed_zero = estimate_alignment(ws, wr)
    assert np.all(assumed_zero.residual_rms[3:] > 20 * good.residual_rms[3:])


def test_recovers_bias_translation_and_rotation_together():
    bias = np.array([1.5, -2.0, 4.0, 0.12, -0.05, 0.3])
    R, p, ws, wr = scenario(4, p=(0.02, 0.04, -0.03))
    res = estimate_alignment(ws + bias, wr, estimate_translation=True, estimate_bias=True)
    assert np.all(np.abs(res.bias - bias) / res.bias_std < 4)
    assert np.all(np.abs(res.bias - bias) < [0.05] * 3 + [0.005] * 3)
    assert np.max(np.abs(res.p_ref_sensor - p)) < 1e-3
    assert np.degrees(np.linalg.norm(rotation_error(R, res.R_ref_sensor))) < 0.5
    np.testing.assert_allclose(res.apply(ws + bias), wr, atol=0.3)
    assert res.covariance.shape == (12, 12) and res.parameter_names[-1] == "bias_Mz"


def test_round_trip_matches_transform_wrench_exactly():
    rng = np.random.default_rng(5)
    T = make_transform(rpy_to_rotation(0.4, -1.1, 2.5), [0.12, -0.03, 0.25])
    ws = loads(rng, 20)
    wr = transform_wrench(T, ws)
    res = estimate_alignment(ws, wr, estimate_translation=True)
    np.testing.assert_allclose(res.T_ref_sensor, T, atol=1e-10)
    np.testing.assert_allclose(res.apply(ws), wr, atol=1e-9)
    np.testing.assert_allclose(ws @ wrench_adjoint(res.T_ref_sensor).T, wr, atol=1e-9)
    moved = Wrench.from_vector(ws[0], "sensor").in_frame(res.T_ref_sensor, "ref")
    np.testing.assert_allclose(moved.vector, wr[0], atol=1e-9)
    np.testing.assert_allclose(res.residuals, 0.0, atol=1e-9)


def test_angle_and_rpy_follow_the_urdf_convention():
    rng = np.random.default_rng(6)
    rpy = (0.3, -0.2, 1.1)
    R = rpy_to_rotation(*rpy)
    ws = loads(rng, 10)
    res = estimate_alignment(ws, transform_wrench(make_transform(R, np.zeros(3)), ws))
    np.testing.assert_allclose(res.rpy, rpy, atol=1e-10)
    assert res.angle == pytest.approx(np.linalg.norm(Rotation.from_matrix(R).as_rotvec()))
    assert res.force_singular_values.shape == (3,) and res.force_singular_values[2] > 0


def test_torques_make_rotation_observable_when_forces_share_one_direction():
    rng = np.random.default_rng(7)
    R = rpy_to_rotation(0.1, -0.05, 0.2)
    true = np.hstack([np.outer(rng.normal(5, 3, 50), [0, 0, 1.0]), rng.normal(0, 0.5, (50, 3))])
    wr = transform_wrench(make_transform(R, np.zeros(3)), true)
    res = estimate_alignment(true + rng.normal(size=true.shape) * NOISE, wr)
    assert np.degrees(np.linalg.norm(rotation_error(R, res.R_ref_sensor))) < 0.5


def test_zero_weights_drop_samples_and_fixed_torque_scale_agrees():
    R, _, ws, wr = scenario(8)
    ws[:5] += 100.0  # gross outliers, weighted out
    weights = np.r_[np.zeros(5), np.ones(45)]
    res = estimate_alignment(ws, wr, weights=weights)
    fixed = estimate_alignment(ws, wr, weights=weights, torque_scale=0.05)
    assert res.n_samples == 45
    for r in (res, fixed):
        assert np.degrees(np.linalg.norm(rotation_error(R, r.R_ref_sensor))) < 0.5


def test_results_are_frozen_and_read_only():
    _, _, ws, wr = scenario(9)
    res = estimate_alignment(ws, wr, estimate_bias=True)
    assert isinstance(res, AlignmentResult) and isinstance(res.sign_report, SignReport)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.R_ref_sensor = np.eye(3)  # type: ignore[misc]
    for arr in (res.R_ref_sensor, res.T_ref_sensor, res.bias, res.rotation_cov, res.residuals):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        res.sign_report.correlation[0] = 0.0


# ---------------------------------------------------------------- signs


@pytest.fixture()
def signs_data():
    rng = np.random.default_rng(10)
    R = rpy_to_rotation(0.1, -0.05, 0.2)
    true = loads(rng)
    wr = transform_wrench(make_transform(R, np.zeros(3)), true)

    def noisy(ws):
        return ws + rng.normal(size=ws.shape) * NOISE

    return R, true, wr, noisy


def test_clean_data_reports_no_flip(signs_data):
    R, true, wr, noisy = signs_data
    report = check_axis_signs(noisy(true), wr, nominal_R=R)
    assert report.ok and report.reflection_testable and report.torque_is_reflection is False
    assert np.all(report.correlation > 0.99)
    assert "no axis looks reversed" in report.message


def test_reversed_z_channel_is_a_reflection_named_by_axis(signs_data):
    R, true, wr, noisy = signs_data
    ws = noisy(true * [1, 1, -1, 1, 1, -1])
    report = check_axis_signs(ws, wr, nominal_R=R)
    assert report.is_reflection and not report.ok
    assert report.reflected_axes == ("Fz",)
    assert report.flipped_axes == ("Fz", "Mz")
    assert report.torque_is_reflection is True  # channels reversed, torques mirrored too
    assert "negate Fz" in report.message
    # the fit reports it too, and no proper rotation explains the data
    res = estimate_alignment(ws, wr, nominal_R=R)
    assert res.sign_report.reflected_axes == ("Fz",)
    assert np.all(res.residual_rms[:3] > 20 * NOISE[:3])


def test_mirrored_frame_differs_from_reversed_channels_in_the_torques(signs_data):
    R, true, wr, noisy = signs_data
    # a left-handed frame with z reversed: forces flip like vectors, torques like pseudo-vectors
    report = check_axis_signs(noisy(true * [1, 1, -1, -1, -1, 1]), wr, nominal_R=R)
    assert report.is_reflection and report.reflected_axes == ("Fz",)
    assert report.torque_is_reflection is False
    assert report.flipped_axes == ("Fz", "Mx", "My")
    assert "left-handed" in report.message


def test_whole_wrench_negated_is_reported_as_opposite_sign_convention(signs_data):
    R, true, wr, noisy = signs_data
    ws = noisy(-true)
    report = check_axis_signs(ws, wr, nominal_R=R)
    assert report.is_reflection and report.reflected_axes == ("Fx", "Fy", "Fz")
    assert report.flipped_axes == ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    assert "opposite sign" in report.message
    # The data alone cannot tell it from "Fz and Mz reversed on a sensor turned 180° about z":
    # only the nominal mounting decides.
    other = check_axis_signs(ws, wr, nominal_R=R @ RZ_PI)
    assert other.is_reflection and other.reflected_axes == ("Fz",)
    assert other.flipped_axes == ("Fz", "Mz")


def test_two_reversed_axes_are_a_half_turn_not_a_reflection(signs_data):
    R, true, wr, noisy = signs_data
    ws = noisy(true * [-1, -1, 1, -1, -1, 1])  # = a mounting turned by π about z
    report = check_axis_signs(ws, wr, nominal_R=R)
    assert not report.is_reflection
    assert report.flipped_axes == ("Fx", "Fy", "Mx", "My")
    assert "180° about z" in report.message
    res = estimate_alignment(ws, wr)
    np.testing.assert_allclose(res.R_ref_sensor, R @ RZ_PI, atol=0.01)
    assert res.sign_report.is_reflection is False


def test_planar_forces_cannot_test_for_a_reflection(signs_data):
    R, true, _, _ = signs_data
    planar = true[:, :3] * [1, 1, 0]  # forces in the sensor's x-y plane only, Fx reversed
    report = check_axis_signs(planar, (planar * [-1, 1, 0]) @ R.T, nominal_R=R)
    assert not report.reflection_testable and not report.is_reflection
    assert np.isnan(report.correlation[2])
    assert "cannot be told from a rotation" in report.message
    assert report.flipped_axes == ("Fx",)


def test_sign_check_ignores_a_constant_bias(signs_data):
    R, true, wr, noisy = signs_data
    report = check_axis_signs(noisy(true) + np.array([20, -30, 50, 1, 2, -1]), wr, nominal_R=R)
    assert report.ok


# ---------------------------------------------------------------- errors


def test_forces_along_one_direction_name_the_unobservable_rotation():
    rng = np.random.default_rng(11)
    f = np.outer(rng.normal(5.0, 3.0, 50), [0.0, 0.0, 1.0])
    wr = f @ rpy_to_rotation(0.1, 0.2, 0.3).T
    with pytest.raises(ObservabilityError, match="one direction") as info:
        estimate_alignment(f + rng.normal(0, 0.05, f.shape), wr)
    assert "the sensor's z axis" in str(info.value)
    assert info.value.unobservable[0].startswith("rotation about [")


def test_translation_needs_two_force_directions():
    rng = np.random.default_rng(12)
    f = np.outer(rng.normal(5.0, 3.0, 50), [1.0, 0.0, 0.0])
    ws = np.hstack([f, rng.normal(0, 0.5, (50, 3))])
    wr = transform_wrench(make_transform(np.eye(3), [0.0, 0.05, 0.0]), ws)
    with pytest.raises(ObservabilityError, match="translation along") as info:
        estimate_alignment(ws + rng.normal(size=ws.shape) * NOISE, wr, estimate_translation=True)
    assert "the sensor's x axis" in str(info.value)
    assert any(u.startswith("translation along") for u in info.value.unobservable)


def test_bias_needs_forces_off_one_line():
    rng = np.random.default_rng(13)
    two = np.repeat([[0.0, 0.0, -9.8], [9.8, 0.0, 0.0]], 20, axis=0)
    ws = two + rng.normal(0, 0.05, two.shape)
    with pytest.raises(ObservabilityError, match="not on one line"):
        estimate_alignment(ws, two, estimate_bias=True)
    estimate_alignment(ws, two)  # without a bias two directions suffice


def test_zero_forces_and_too_few_samples():
    rng = np.random.default_rng(14)
    with pytest.raises(ObservabilityError, match="zero"):
        estimate_alignment(rng.normal(0, 0.05, (30, 3)), np.zeros((30, 3)))
    with pytest.raises(ObservabilityError, match="at least 2 samples"):
        estimate_alignment([[1.0, 2.0, 3.0]], [[1.0, 2.0, 3.0]])
    with pytest.raises(ObservabilityError, match="at least 3 samples"):
        estimate_alignment(np.eye(3)[:2], np.eye(3)[:2], estimate_bias=True)
    with pytest.raises(ObservabilityError, match="at least 2 samples"):
        estimate_alignment(np.eye(3), np.eye(3), weights=[1.0, 0.0, 0.0])


def test_input_errors():
    _, _, ws, wr = scenario(15)
    bad = ws.copy()
    bad[3, 4] = np.nan
    with pytest.raises(NonFiniteError, match="wrench_in_sensor"):
        estimate_alignment(bad, wr)
    with pytest.raises(NonFiniteError, match="wrench_in_ref"):
        check_axis_signs(ws, np.where(bad, np.inf, wr))
    with pytest.raises(ShapeError, match="columns"):
        estimate_alignment(ws, wr[:, :3])
    with pytest.raises(ShapeError, match="rows"):
        estimate_alignment(ws, wr[:-1])
    with pytest.raises(ShapeError, match=r"\(N, 6\)"):
        estimate_alignment(ws[:, :4], wr[:, :4])
    with pytest.raises(ShapeError):
        estimate_alignment(ws[0], wr[0])
    with pytest.raises(InputError, match="needs torques"):
        estimate_alignment(ws[:, :3], wr[:, :3], estimate_translation=True)
    with pytest.raises(InputError, match="weights"):
        estimate_alignment(ws, wr, weights=-np.ones(len(ws)))
    with pytest.raises(ShapeError, match="weights"):
        estimate_alignment(ws, wr, weights=np.ones(3))
    with pytest.raises(GeometryError, match="torque_scale"):
        estimate_alignment(ws, wr, torque_scale=-1.0)
    with pytest.raises(InputError, match="nominal_R"):
        check_axis_signs(ws, wr, nominal_R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="threshold"):
        check_axis_signs(ws, wr, threshold=1.5)
    with pytest.raises(ShapeError, match="columns"):
        estimate_alignment(ws, wr).apply(ws[:, :3])
    for exc in (NonFiniteError, ShapeError, ObservabilityError, GeometryError):
        assert issubclass(exc, ForcesenseError)


def test_sensor_on_a_flange_from_a_known_hanging_mass():
    from forcesense.ftsensor.calibration import gravity_wrench_in_sensor
    from forcesense.spatial import invert_transform

    rng = np.random.default_rng(16)
    T_flange_sensor = make_transform(rpy_to_rotation(0.02, -0.03, np.pi / 4), [0.0, 0.0, 0.035])
    R_world_flange = Rotation.random(30, random_state=rng).as_matrix()
    # the reference: a 2 kg tool, centre of mass known in the flange, posed by the robot
    wrench_in_flange = gravity_wrench_in_sensor(2.0, [0.01, -0.02, 0.12], R_world_flange)
    bias = np.array([3.0, -1.0, 7.0, 0.2, 0.1, -0.3])
    readings = transform_wrench(invert_transform(T_flange_sensor), wrench_in_flange) + bias
    readings += rng.normal(size=readings.shape) * np.array([0.02] * 3 + [0.001] * 3)
    res = estimate_alignment(
        readings, wrench_in_flange, estimate_translation=True, estimate_bias=True
    )
    np.testing.assert_allclose(res.T_ref_sensor, T_flange_sensor, atol=2e-3)
    np.testing.assert_allclose(res.bias, bias, atol=0.05)
    assert res.sign_report.reflection_testable and not res.sign_report.is_reflection
    # one mass's torques c × f all lie in the plane normal to c: the torque test cannot run
    assert res.sign_report.torque_is_reflection is None
    assert np.all(res.residual_rms < [0.05] * 3 + [0.003] * 3)
