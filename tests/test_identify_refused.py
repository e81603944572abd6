"""identify_drive(refused="leave_out" | "fix_gain"): identify what the data can, report the rest.

Synthetic UR5 recordings from the Pinocchio model itself (as in ``test_drive``), with the truth
known: the wrist-3 model torque is tiny (the URDF puts its centre of mass on its axis), so with
ten times the current ripple of the other joints its gain is lost in the noise and refused;
the prior gain is then the true one (or a known multiple of it), and everything else must
still be recovered as if the caller had fixed or left out that joint by hand.
"""

import json

import numpy as np
import pytest

from forcesense.errors import InputError, ObservabilityError
from forcesense.robot.drive import DriveModel
from forcesense.robot.excitation import fourier_trajectory, simulate_drive_recording
from forcesense.robot.identify import REFUSAL_MODES, DriveIdentification, identify_drive
from forcesense.robot.model import load_robot
from forcesense.sensorless.estimation.inputs import JointTorqueInput

GAINS = np.array([13.5, 13.5, 11.0, 9.5, 9.5, 9.5])
COULOMB = np.array([8.0, 9.0, 5.0, 1.5, 1.4, 1.2])
VISCOUS = np.array([6.0, 8.0, 4.0, 0.6, 0.5, 0.4])
# current noise [A]: about 1 % of each joint's peak current, ten times that on wrist 3
NOISE = np.array([0.0104, 0.046, 0.0226, 0.0028, 0.0024, 0.0171])
RATE, Q_STEP, DQ_NOISE = 125.0, 2 * np.pi / 2**18, 0.002
W3 = 5  # wrist_3_joint


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5", load_meshes=False)


@pytest.fixture(scope="module")
def drive(robot):
    return DriveModel(robot.joint_names, GAINS, COULOMB, VISCOUS)


def simulate(robot, drive, duration, seed, **motion_kw):
    rng = np.random.default_rng(seed)
    motion = fourier_trajectory(robot, duration, RATE, rng, velocity=1.0, **motion_kw)
    return simulate_drive_recording(
        robot, drive, motion, rng, current_noise=NOISE, q_resolution=Q_STEP, dq_noise=DQ_NOISE
    )


@pytest.fixture(scope="module")
def rec(robot, drive):
    return simulate(robot, drive, 30.0, 1)[0]


def test_the_wrist_3_gain_is_refused_by_default(robot, rec):
    with pytest.raises(ObservabilityError, match="undetermined") as err:
        identify_drive(rec, robot)
    assert list(err.value.unobservable) == ["wrist_3_joint"]
    assert "refused=" in str(err.value)


@pytest.mark.parametrize("scale", [1.0, 1.1])
def test_fix_gain_identifies_friction_at_the_prior(robot, rec, scale):
    prior = GAINS.copy()
    prior[W3] *= scale
    ident = identify_drive(rec, robot, nominal_gains=prior, refused="fix_gain")
    assert list(ident.refused) == ["wrist_3_joint"]
    assert ident.refused["wrist_3_joint"].startswith("gain undetermined (relative uncertainty")
    assert ident.drive.metadata["refused"] == ident.refused
    fit = ident.joints[W3]
    assert fit.identified and not fit.gain_free and fit.std[0] == 0
    assert ident.drive.gains[W3] == prior[W3]
    # k·i − τ_model with the prior k: friction scales with the prior (the model torque is tiny)
    f_c, f_v = ident.drive.coulomb[W3], ident.drive.viscous[W3]
    assert abs(f_c - scale * COULOMB[W3]) < max(4 * fit.std[1], 0.01 * COULOMB[W3])
    assert abs(f_v - scale * VISCOUS[W3]) < max(4 * fit.std[2], 0.03 * VISCOUS[W3])
    # the others: the truth, and exactly what a caller fixing the wrist-3 gain gets
    err = ident.drive.gains[:W3] - GAINS[:W3]
    assert np.all(np.abs(err) < 4 * ident.gains_std[:W3])
    assert np.all(np.abs(err) < 0.01 * GAINS[:W3])
    assert np.allclose(ident.drive.coulomb[:W3], COULOMB[:W3], rtol=0.02)
    fixed = np.full(6, np.nan)
    fixed[W3] = prior[W3]
    by_hand = identify_drive(rec, robot, fixed_gains=fixed)
    assert by_hand.refused == {}
    for name in ("gains", "coulomb", "viscous"):
        assert np.array_equal(getattr(ident.drive, name), getattr(by_hand.drive, name))
    assert np.array_equal(ident.gains_std[:W3], by_hand.gains_std[:W3])
    # the prior's stated uncertainty (prior_rel_std, default 0.25), not a fit's zero
    assert by_hand.gains_std[W3] == 0 and ident.gains_std[W3] == 0.25 * prior[W3]
    assert ident.prior_std == {"wrist_3_joint": 0.25 * prior[W3]}


def test_leave_out_keeps_the_prior_gain_and_no_friction(robot, rec):
    ident = identify_drive(rec, robot, nominal_gains=GAINS, refused="leave_out")
    assert list(ident.refused) == ["wrist_3_joint"]
    assert [f.identified for f in ident.joints] == [True] * 5 + [False]
    assert ident.drive.gains[W3] == GAINS[W3]
    assert ident.drive.coulomb[W3] == 0 and ident.drive.viscous[W3] == 0
    by_hand = identify_drive(rec, robot, joints=robot.joint_names[:W3], nominal_gains=GAINS)
    for name in ("gains", "coulomb", "viscous"):
        assert np.array_equal(getattr(ident.drive, name), getattr(by_hand.drive, name))


def test_joints_that_did_not_move_are_left_out_in_either_mode(robot, drive):
    rec, _ = simulate(robot, drive, 30.0, 5, moving=robot.joint_names[:3])
    prior = GAINS * 1.05
    for mode in ("leave_out", "fix_gain"):
        ident = identify_drive(rec, robot, nominal_gains=prior, refused=mode)
        assert list(ident.refused) == list(robot.joint_names[3:])
        assert all(why.startswith("too little excitation") for why in ident.refused.values())
        assert [f.identified for f in ident.joints] == [True] * 3 + [False] * 3
        assert np.array_equal(ident.drive.gains[3:], prior[3:])
        assert np.all(ident.drive.coulomb[3:] == 0)
        assert np.allclose(ident.drive.gains[:3], GAINS[:3], rtol=0.01)
        assert ident.excitation.poor == tuple(robot.joint_names[3:])


def test_the_drive_with_a_refused_joint_estimates_the_joint_torque(robot, drive, rec):
    # Downstream (JointTorqueInput) the drive is a full drive: the prior gain stands in.
    ident = identify_drive(rec, robot, nominal_gains=GAINS, refused="fix_gain")
    test, tau = simulate(robot, drive, 20.0, 2)
    inputs = JointTorqueInput(robot, drive=ident.drive)
    est = inputs.torque(np.asarray(test.current), np.asarray(test.dq))
    rmse = np.sqrt(np.mean((est - tau) ** 2, axis=0))
    # the current noise through the gain, plus a little for the friction near standstill
    assert np.all(rmse < 1.5 * GAINS * NOISE + 0.02)


def test_inertial_identification_refuses_and_fixes_too(robot, rec):
    ident = identify_drive(
        rec, robot, nominal_gains=GAINS, refused="fix_gain", inertial=True, max_gain_rel_std=0.05
    )
    assert list(ident.refused) == ["wrist_3_joint"]
    assert ident.base_parameters is not None
    assert ident.drive.gains[W3] == GAINS[W3] and not ident.joints[W3].gain_free
    err = ident.drive.gains[:W3] - GAINS[:W3]
    assert np.all(np.abs(err) <= 4 * ident.gains_std[:W3] + 1e-9)


def test_refusal_settings_are_validated(robot, rec):
    with pytest.raises(InputError, match="refused must be one of") as err:
        identify_drive(rec, robot, refused="skip")
    assert err.value.field == "refused" and "skip" not in REFUSAL_MODES
    for mode in ("leave_out", "fix_gain"):
        with pytest.raises(InputError, match="nominal_gains") as err:
            identify_drive(rec, robot, refused=mode)
        assert err.value.field == "nominal_gains"
    # with every gain fixed there is nothing to fall back on, and none is needed
    ident = identify_drive(rec, robot, fixed_gains=GAINS, refused="leave_out")
    assert ident.refused == {} and np.array_equal(ident.drive.gains, GAINS)


def test_every_joint_refused_is_an_error(robot, rec):
    with pytest.raises(ObservabilityError, match="moved faster than min_speed"):
        identify_drive(rec, robot, min_speed=50.0)
    with pytest.raises(ObservabilityError, match="every joint was refused") as err:
        identify_drive(rec, robot, min_speed=50.0, nominal_gains=GAINS, refused="fix_gain")
    assert set(err.value.unobservable) == set(robot.joint_names)
    assert "too little motion (only 0 samples faster than min_speed = 50" in str(err.value)


def test_refused_joints_survive_a_round_trip(tmp_path, robot, rec):
    ident = identify_drive(rec, robot, nominal_gains=GAINS, refused="fix_gain")
    path = ident.save(tmp_path / "ident.json")
    back = DriveIdentification.load(path)
    assert back.refused == ident.refused
    assert DriveModel.load(path).metadata["refused"] == ident.refused
    d = json.loads(path.read_text())
    del d["refused"]  # files written before the field existed
    assert DriveIdentification.from_dict(d).refused == {}
