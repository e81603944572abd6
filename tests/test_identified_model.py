"""identified_model: a RobotModel whose inertials reproduce identified base parameters β̂.

Truths checked: its RNEA equals Y_B·β̂ (the identification's own model torque) at random
states; with β̂ = β_nom it is the nominal model; its correction π − π_nom is orthogonal to every
direction the torques cannot see; on the MuJoCo twin with wrong inertials and a payload, the
momentum observer with the identified model sees (almost) no external torque in free motion
where the nominal model sees several N·m.
"""

import numpy as np
import pinocchio as pin
import pytest

from forcesense.errors import InputError, NonFiniteError
from forcesense.robot import (
    DriveIdentification,
    identified_model,
    identify_drive,
    inertial_consistency,
    load_robot,
)
from forcesense.robot.base_params import base_parameter_map, standard_parameters
from forcesense.robot.excitation import inverse_dynamics_series
from forcesense.robot.filtering import filter_recording
from forcesense.robot.fit_stats import BaseParameters
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.sensors import ModelMismatch

MISMATCH = ModelMismatch(
    mass_scale=1.1,
    com_shift={"panda_link4": [0.02, 0.0, 0.0]},
    payload_mass=1.0,
    payload_com=[0.0, 0.0, 0.05],
)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", load_meshes=False)


@pytest.fixture(scope="module")
def twin(panda):
    """Free-motion twin runs of a Panda 10 % heavier, with a shifted link 4 and a 1 kg payload."""
    suite = SensorSuite(torque_noise=0.05)
    runs = [
        simulate(
            panda,
            duration=duration,
            sensors=suite,
            seed=seed,
            mismatch=MISMATCH,
            reference=JointReference.random_smooth(panda, seed=seed + 2, velocity_fraction=0.6),
        )
        for duration, seed in ((15.0, 1), (4.0, 2))
    ]
    ident = identify_drive(runs[0], panda, signal="tau", friction="none", inertial=True)
    return ident, identified_model(panda, ident), runs[1]


def base_of(bmap, estimates):
    return BaseParameters(
        bmap.names,
        bmap.expressions(),
        np.asarray(estimates, float),
        np.zeros(bmap.rank),
        bmap.nominal,
        bmap.independent,
        1.0,
        "test",
    )


def random_states(robot, rng, n):
    for _ in range(n):
        yield robot.random_configuration(rng), rng.normal(size=robot.nv), rng.normal(size=robot.nv)


# ------------------------------------------------------------------------------ exactness
def test_rnea_equals_identified_base_parameter_torque(panda, twin):
    ident, model, test = twin
    base = ident.base_parameters
    data = model.model.createData()
    rng = np.random.default_rng(0)
    for q, v, a in random_states(panda, rng, 30):
        Y = pin.computeJointTorqueRegressor(panda.model, panda.data, q, v, a)
        expected = Y[:, base.independent] @ base.estimates
        np.testing.assert_allclose(pin.rnea(model.model, data, q, v, a), expected, atol=1e-10)
    # and the identification's own model torque on a recording (its filtered signals)
    head = test.slice(0, 300)
    f = filter_recording(head, signal=None, cutoff=ident.cutoff, edge_samples=0)
    np.testing.assert_allclose(
        inverse_dynamics_series(model, f.q, f.dq, f.ddq),
        ident.model_torque(head, panda),
        atol=1e-10,
    )


def test_nominal_base_parameters_give_the_nominal_model(panda):
    bmap = base_parameter_map(panda)
    model = identified_model(panda, base_of(bmap, bmap.nominal))
    np.testing.assert_allclose(standard_parameters(model)[0], standard_parameters(panda)[0],
                               atol=1e-12)  # fmt: skip
    rng = np.random.default_rng(1)
    for q, v, a in random_states(panda, rng, 5):
        np.testing.assert_allclose(
            model.inverse_dynamics(q, v, a), panda.inverse_dynamics(q, v, a), atol=1e-10
        )
    # the same robot otherwise: names, limits, frames, URDF
    assert model.joint_names == panda.joint_names and model.name == panda.name
    assert model.frame_names == panda.frame_names and model.urdf is panda.urdf
    np.testing.assert_array_equal(model.q_upper, panda.q_upper)


def test_correction_is_closest_to_nominal_and_leaves_unseen_directions_alone():
    ur5 = load_robot("ur5", load_meshes=False)
    bmap = base_parameter_map(ur5)
    rng = np.random.default_rng(2)
    target = bmap.nominal * (1 + 0.2 * rng.normal(size=bmap.rank)) + 0.05 * rng.normal(
        size=bmap.rank
    )
    model = identified_model(ur5, base_of(bmap, target))
    delta = standard_parameters(model)[0] - standard_parameters(ur5)[0]
    # The torques' null space: directions of π no (q, q̇, q̈) sees.
    Y = np.vstack([ur5.torque_regressor(*s) for s in random_states(ur5, rng, 120)])
    _, sv, Vt = np.linalg.svd(Y)
    null = Vt[np.sum(sv > 1e-8 * sv[0]) :]
    assert len(null) == len(delta) - bmap.rank
    assert np.max(np.abs(null @ delta)) < 1e-10 * np.linalg.norm(delta)
    # and the torques are the target's, also for a robot other than the Panda
    for q, v, a in random_states(ur5, rng, 10):
        Yq = ur5.torque_regressor(q, v, a)
        np.testing.assert_allclose(
            model.inverse_dynamics(q, v, a), Yq[:, bmap.independent] @ target, atol=1e-10
        )


# ------------------------------------------------------------------------------ the twin
def test_observer_with_identified_model_sees_no_torque_in_free_motion(panda, twin):
    ident, model, test = twin
    errors = []
    for robot, drive in ((panda, None), (model, ident.drive)):
        series = MomentumObserver(robot, JointTorqueInput(robot, drive=drive), gain=50.0).run(test)
        err = (series.tau_ext - test.tau_ext)[series.valid]
        errors.append(np.sqrt(np.mean(err**2, axis=0)))
    nominal, identified = errors
    # the mismatch shows as up to several N·m of "external" torque with the nominal model
    assert np.all(nominal[:4] > 2.0) and np.all(nominal[:6] > 0.3)
    assert np.all(identified[:6] < 0.1 * nominal[:6])
    assert np.all(identified < 0.05)  # about the torque sensors' noise through the observer


def test_consistency_report(panda, twin):
    nominal = inertial_consistency(panda)
    assert nominal.consistent and nominal.mass_matrix_positive
    assert nominal.bodies == panda.joint_names
    np.testing.assert_allclose(nominal.mass, [panda.model.inertias[i].mass for i in range(1, 8)])
    report = inertial_consistency(twin[1], n_configurations=20)
    assert report.n_configurations == 20
    assert set(report.inconsistent_bodies) <= set(panda.joint_names)
    assert report.consistent == (not report.inconsistent_bodies)
    # a body with a negative mass is flagged; a point mass sits on the boundary and is not
    pi, _ = standard_parameters(panda)
    model = pin.Model(panda.model)
    model.inertias[3] = pin.Inertia.FromDynamicParameters(np.r_[-1.0, pi[21:30]])
    model.inertias[5] = pin.Inertia(2.0, np.array([0.1, 0.0, 0.0]), np.zeros((3, 3)))
    odd = RobotModel(model, None, panda.urdf, panda.locked_joints, panda.end_effector)
    rep = inertial_consistency(odd, n_configurations=5)
    assert rep.inconsistent_bodies == ("panda_joint3",)
    assert rep.pseudo_inertia_min_eig[4] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InputError, match="n_configurations"):
        inertial_consistency(panda, n_configurations=0)


# ------------------------------------------------------------------------------ errors
def test_refuses_identifications_it_cannot_use(panda, twin, tmp_path):
    ident, model, test = twin
    no_inertial = identify_drive(test, panda, signal="tau", friction="none")
    with pytest.raises(InputError, match="inertial=True") as err:
        identified_model(panda, no_inertial)
    assert err.value.field == "identification"
    ur5 = load_robot("ur5", load_meshes=False)
    with pytest.raises(InputError, match="joints"):
        identified_model(ur5, ident)
    with pytest.raises(InputError, match="another robot"):
        identified_model(ur5, ident.base_parameters)
    bmap = base_parameter_map(panda)
    bad = np.array(bmap.nominal)
    bad[3] = np.nan
    with pytest.raises(NonFiniteError, match=bmap.names[3]):
        identified_model(panda, base_of(bmap, bad))
    with pytest.raises(InputError, match="DriveIdentification"):
        identified_model(panda, {"estimates": bmap.nominal})
    # an identification read back from its file works as the original
    back = DriveIdentification.load(ident.save(tmp_path / "ident.json"))
    np.testing.assert_allclose(
        standard_parameters(identified_model(panda, back))[0],
        standard_parameters(model)[0],
        atol=1e-12,
    )


def test_a_model_file_with_base_parameters_gives_the_identified_model(panda, twin, tmp_path):
    """What ``estimate --drive model.json`` gets: the identified inertials, unless declined."""
    from forcesense.robot import load_drive_file

    ident, model, _ = twin
    path = ident.save(tmp_path / "model.json")
    loaded = load_drive_file(path, panda)
    assert loaded.inertial and loaded.identification is not None
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, dq, ddq = (rng.uniform(-1, 1, panda.nv) for _ in range(3))
        np.testing.assert_allclose(
            loaded.robot.inverse_dynamics(q, dq, ddq), model.inverse_dynamics(q, dq, ddq),
            atol=1e-9,
        )  # fmt: skip
    nominal = load_drive_file(path, panda, inertial=False)
    assert not nominal.inertial and nominal.robot is panda


def test_auto_keeps_the_identified_inertials_of_a_mismatched_twin(panda, twin):
    """``forcesense identify`` at its default on the heavier twin: the inertials win the check."""
    from forcesense.robot import identify_with_priors

    _, _, test = twin
    train = simulate(
        panda,
        duration=8.0,
        sensors=SensorSuite(torque_noise=0.05),
        seed=5,
        mismatch=MISMATCH,
        reference=JointReference.random_smooth(panda, seed=6, velocity_fraction=0.6),
    )
    res = identify_with_priors([train], panda, signal="tau", friction="none")
    ident = res.identification
    check = ident.provenance["inertial_check"]
    assert check["kept"] and ident.base_parameters is not None
    assert check["identified_total_Nm"] < 0.5 * check["nominal_total_Nm"]
    # and on a run it never saw, the identified model is the better one
    nominal = identify_with_priors([train], panda, signal="tau", friction="none", inertial="off")
    held = ident.evaluate(test, panda).rmse
    assert np.sqrt(np.mean(held**2)) < 0.5 * np.sqrt(
        np.mean(nominal.identification.evaluate(test, panda).rmse ** 2)
    )
