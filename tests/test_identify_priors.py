"""identify_with_priors (what ``forcesense identify`` runs): identify, fall back on priors.

Truth: the MuJoCo twin's drive (MotorDrive gains, JointFriction Coulomb + viscous + Stribeck),
known exactly (``SensorSuite.true_drive``). One joint is held still (its reference amplitude
zeroed): no free-space data can identify it, so it must fall back on its prior, with the
stated uncertainty and a warning that names it and the fix, while the other joints are
identified as if it were not there.
"""

import dataclasses

import numpy as np
import pytest

from benchutil import run_quick
from forcesense.errors import InputError, ObservabilityError
from forcesense.robot import (
    DriveModel,
    identify_with_priors,
    load_drive_file,
    load_robot,
)
from forcesense.robot.identify import identify_drive
from forcesense.robot.identify_result import DriveIdentification
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.sensors import JointFriction, MotorDrive

HELD = 6  # panda_joint7: held still


@pytest.fixture(scope="module")
def twin():
    robot = load_robot("panda", load_meshes=False)
    suite = SensorSuite(
        current_noise=0.01,
        encoder_counts=2**18,
        velocity_noise=0.002,
        friction=JointFriction.typical(robot),
        drive=MotorDrive.typical(robot),
    )
    ref = JointReference.random_smooth(
        robot, seed=3, velocity_fraction=0.6, frequency_range=(0.6, 1.5)
    )
    amplitude = np.array(ref.amplitude)
    amplitude[:, HELD] = 0.0
    ref = dataclasses.replace(ref, amplitude=amplitude)
    rec = simulate(robot, duration=2.0, sensors=suite, seed=1, reference=ref)
    return robot, suite.true_drive(robot), rec


def test_the_twins_gains_and_friction_are_recovered_and_a_still_joint_takes_its_prior(twin):
    robot, truth, rec = twin
    prior = np.full(robot.nv, np.nan)
    prior[HELD] = 1.1 * truth.gains[HELD]  # a datasheet value 10 % off
    res = identify_with_priors([rec], robot, priors=prior, inertial="off", friction="stribeck")
    ident, d = res.identification, res.identification.drive
    moved = np.arange(robot.nv) != HELD
    np.testing.assert_allclose(d.gains[moved], truth.gains[moved], rtol=0.005)
    np.testing.assert_allclose(d.coulomb[moved], truth.coulomb[moved], rtol=0.05)
    np.testing.assert_allclose(d.viscous[moved], truth.viscous[moved], rtol=0.15)
    # the held joint: its prior, the stated uncertainty, no friction model, and a warning
    assert d.gains[HELD] == prior[HELD]
    assert ident.gains_std[HELD] == pytest.approx(0.25 * prior[HELD])
    assert d.coulomb[HELD] == 0.0 and d.viscous[HELD] == 0.0
    assert list(ident.prior_std) == ["panda_joint7"]
    (warning,) = res.warnings
    assert "panda_joint7" in warning and "too little excitation" in warning
    assert "--prior" in warning and res.prior_source["panda_joint7"] == "--prior"
    assert d.metadata["priors"]["panda_joint7"]["gain"] == prior[HELD]
    # the identified gains' uncertainties are those of a fit, far below the prior's
    assert np.all(ident.gains_std[moved] < 0.01 * d.gains[moved])
    # the other joints exactly as if the caller had left the still one out
    by_hand = identify_drive(
        [rec],
        robot,
        friction="stribeck",
        joints=[n for n in robot.joint_names if n != "panda_joint7"],
        nominal_gains=np.where(np.isfinite(prior), prior, 1.0),
    )
    np.testing.assert_allclose(d.gains, by_hand.drive.gains, rtol=1e-12)
    np.testing.assert_allclose(d.coulomb, by_hand.drive.coulomb, rtol=1e-12)


def test_without_a_prior_the_median_of_the_identified_gains_stands_in_twice_as_uncertain(twin):
    robot, _, rec = twin
    res = identify_with_priors([rec], robot, inertial="off")
    ident = res.identification
    median = np.median(np.delete(ident.drive.gains, HELD))
    assert ident.drive.gains[HELD] == pytest.approx(median)
    assert ident.gains_std[HELD] == pytest.approx(0.5 * median)
    assert res.prior_source["panda_joint7"].startswith("median of the 6 identified gains")


def test_strict_refuses_the_still_joint_by_name(twin):
    robot, _, rec = twin
    with pytest.raises(ObservabilityError, match="panda_joint7") as err:
        identify_with_priors([rec], robot, strict=True, inertial="off")
    assert "panda_joint7" in err.value.unobservable


def test_bad_priors_and_modes_are_refused(twin):
    robot, _, rec = twin
    with pytest.raises(InputError, match="positive"):
        identify_with_priors([rec], robot, priors=[-1.0] + [np.nan] * 6)
    with pytest.raises(InputError, match="inertial"):
        identify_with_priors([rec], robot, inertial="maybe")


def test_the_model_file_round_trips_and_old_drive_files_still_load(twin, tmp_path):
    robot, truth, rec = twin
    prior = np.full(robot.nv, np.nan)
    prior[HELD] = truth.gains[HELD]
    ident = identify_with_priors([rec], robot, priors=prior, inertial="off").identification
    ident = dataclasses.replace(ident, provenance={"inputs": ["a.npz"], "software": "x"})
    path = ident.save(tmp_path / "model.json")
    back = DriveIdentification.load(path)
    again = back.save(tmp_path / "again.json")  # what is read is what was written
    assert again.read_text(encoding="utf-8") == path.read_text(encoding="utf-8")
    assert back.prior_std == ident.prior_std and back.provenance == ident.provenance
    np.testing.assert_array_equal(back.gains_std, ident.gains_std)
    loaded = load_drive_file(path, robot)
    assert not loaded.inertial and loaded.robot is robot
    np.testing.assert_array_equal(loaded.drive.gains, ident.drive.gains)
    # a plain drive file (format forcesense-drive, version 1) loads as before
    plain = truth.save(tmp_path / "drive.json")
    old = load_drive_file(plain, robot)
    assert old.identification is None and old.robot is robot
    np.testing.assert_array_equal(old.drive.gains, truth.gains)
    np.testing.assert_array_equal(DriveModel.load(path).gains, ident.drive.gains)


def test_a_model_file_of_another_robot_is_refused(twin, tmp_path):
    _, truth, _ = twin
    path = truth.save(tmp_path / "drive.json")
    with pytest.raises(InputError, match="identify a model of this robot"):
        load_drive_file(path, load_robot("ur5", load_meshes=False))


def test_auto_gives_up_the_inertials_when_half_the_data_cannot_identify_them(twin):
    robot, truth, rec = twin
    prior = np.full(robot.nv, np.nan)
    prior[HELD] = truth.gains[HELD]
    res = identify_with_priors([rec], robot, priors=prior, inertial="auto")
    check = res.identification.provenance["inertial_check"]
    if "identified_total_Nm" in check:  # the blocks were long enough to fit both models
        assert check["kept"] == (check["identified_total_Nm"] < check["nominal_total_Nm"])
    assert (res.identification.base_parameters is not None) == check["kept"]
    if not check["kept"]:
        assert any("base inertial parameters not identified" in w for w in res.warnings)


def test_bench_identification_lomo_quick():
    out = run_quick("bench_identification_lomo.py")
    assert set(out["ur5"]["folds"]) == {"first half", "second half"}
    for row in out["ur5"]["folds"].values():
        assert len(row["nominal"]["residual_rms_Nm"]) == 6
    pa = out["panda"]
    assert pa["identified"]["inertial"] and not pa["nominal"]["inertial"]
    # the auto row is one of the other two: the split of the training half decides
    same = "identified" if pa["auto"]["inertial"] else "nominal"
    assert pa["auto"]["residual_rms_Nm"] == pa[same]["residual_rms_Nm"]
