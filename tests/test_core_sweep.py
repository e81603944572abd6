"""The compiled observer's O(n) sweep: p = M·v and Cᵀ·v − g against Pinocchio's matrices.

The compiled core computes p_j = S_j·H_j, (Cᵀ·v)_j = −(S_j × v_λ(j))·H_j and g_j = −S_j·G_j
in two passes over the joints (observer.hpp, Observer::sweep) where every joint is 1-DOF; the
reference here is CRBA, the Coriolis matrix and the generalized gravity, at random states
(seeded), with a payload on the gravity model, a gravity model of other kinematics (g then
comes from Pinocchio) and a free-flyer robot (the Coriolis path: nq ≠ nv).
"""

import numpy as np
import pinocchio as pin
import pytest

import forcesense._core as core
from forcesense.robot import load_robot

pytestmark = pytest.mark.skipif(core.BACKEND != "compiled", reason="no compiled core here")


def with_payload(model):
    g = model.copy()
    j = model.njoints - 1
    g.inertias[j] = g.inertias[j] + pin.Inertia(1.5, np.array([0.01, -0.02, 0.1]), np.eye(3) * 1e-3)
    return g


def moved(model):
    g = with_payload(model)
    g.jointPlacements[2] = g.jointPlacements[2] * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.03]))
    return g


def check(model, gmodel, seed):
    rng = np.random.default_rng(seed)
    d, gd = model.createData(), gmodel.createData()
    obs = core.observer_core(model, gmodel, np.full(model.nv, 50.0), "compiled")
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    for k in range(40):
        q = pin.normalize(model, rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3)))
        v, tau = rng.normal(0.0, 2.0, model.nv), rng.normal(0.0, 5.0, model.nv)
        assert obs.advance(1e-3 if k else 0.0, q, v, tau) is not None
        _, p, u = np.asarray(obs.state())
        M = pin.crba(model, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, d, q, v)
        g = pin.computeGeneralizedGravity(gmodel, gd, q)
        p_ref, u_ref = M @ v, tau + C.T @ v - g
        np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(p_ref).max()))
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(u_ref).max()))


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "xarm"])
@pytest.mark.parametrize("gravity", ["same", "payload", "other kinematics"])
def test_the_sweep_is_the_matrices(name, gravity):
    m = load_robot(name, load_meshes=False).model
    gm = {"same": m, "payload": with_payload(m), "other kinematics": moved(m)}[gravity]
    check(m, gm, seed=len(name))


def test_a_free_flyer_goes_the_coriolis_path():
    robot = load_robot("panda", load_meshes=False)
    m = pin.buildModelFromUrdf(str(robot.urdf.path), pin.JointModelFreeFlyer())
    assert m.nq == m.nv + 1
    check(m, with_payload(m), seed=3)
