"""ContactWrenchEstimator.solve_many against one update per sample (the reference path).

Random configurations of the Panda (seeded) plus a stretched, singular one, torques of a known
force at the flange plus noise; unweighted and weighted solves, with and without max_std,
per-sample std and a covariance: the batch (compiled where built) must give update's wrench to
1e-10 N and the same NaN pattern where a direction is blind.
"""

import numpy as np
import pytest

from forcesense._core import BACKEND
from forcesense.robot import load_robot
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda", load_meshes=False)


@pytest.fixture(scope="module")
def data(robot):
    rng = np.random.default_rng(4)
    n, nv = 300, robot.nv
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    Q = rng.uniform(lo, hi, (n, nv))
    Q[:5] = 0.0  # stretched up: blind directions
    f = rng.normal(0.0, 10.0, (n, 3))
    T = np.array([robot.point_jacobian(q, "panda_link8", np.zeros(3))[:3].T @ fk
                  for q, fk in zip(Q, f, strict=True)])  # fmt: skip
    T += rng.normal(0.0, 0.05, T.shape)
    S = np.abs(rng.normal(0.05, 0.02, (n, nv))) + 0.01
    S[7] = np.nan  # an estimate that states no std
    return Q, T, S


CASES = [
    dict(),
    dict(max_std=2.0),
    dict(weighted=True),
    dict(weighted=True, max_std=2.0),
    dict(weighted=True, torque_noise=np.diag(np.linspace(0.01, 0.1, 7))),
    dict(model="wrench"),
    dict(model="wrench", max_std=2.0, weighted=True),
    dict(damping="adaptive"),
    dict(damping="adaptive", max_std=2.0),
    dict(max_std=2.0, torque_noise=np.diag(np.linspace(0.01, 0.1, 7))),
]


@pytest.mark.parametrize("kw", CASES)
@pytest.mark.parametrize("with_std", [True, False])
def test_solve_many_is_update_per_sample(robot, data, kw, with_std):
    Q, T, S = data
    kw = dict(kw)
    model = kw.pop("model", "force")
    kw.setdefault("torque_noise", 0.05)
    est = ContactWrenchEstimator(robot, "panda_link8", np.zeros(3), model, **kw)
    valid = np.arange(len(Q)) % 11 != 0
    slow = []  # the samples solved per sample in Python
    per_sample = est._solve_checked
    est._solve_checked = lambda *a: slow.append(1) or per_sample(*a)
    W, ok = est.solve_many(Q, T, S if with_std else None, valid)
    del est._solve_checked
    if BACKEND == "compiled":  # near-blind samples too: the compiled SVD
        assert not slow
    ref = []
    for k in range(len(Q)):
        std = S[k] if with_std and not np.isnan(S[k]).all() else None
        e = ExternalTorqueEstimate(float(k), T[k], std, valid=bool(valid[k]))
        ref.append(est.update(Q[k], e))
    R = np.array([r.vector for r in ref])
    np.testing.assert_array_equal(np.isnan(W), np.isnan(R))
    np.testing.assert_allclose(W, R, rtol=1e-12, atol=1e-10, equal_nan=True)
    assert list(ok) == [r.valid for r in ref]
    assert np.isnan(R).any() or model == "wrench" or kw.get("max_std") is None
    assert np.abs(R[~np.isnan(R)]).max() > 1.0


def test_solve_many_checks_its_input(robot, data):
    Q, T, _ = data
    est = ContactWrenchEstimator(robot, "panda_link8", np.zeros(3), "force")
    with pytest.raises(Exception, match="tau_ext"):
        est.solve_many(Q, T[:, :6])
    bad = T.copy()
    bad[3, 2] = np.nan
    with pytest.raises(Exception, match="tau_ext"):
        est.solve_many(Q, bad)


def test_a_partly_stated_std_goes_the_per_sample_path(robot, data):
    """A std row holding NaN among numbers: update's rules decide (the batch hands it over)."""
    Q, T, S = data
    S = S.copy()
    S[3, 2] = np.nan
    est = ContactWrenchEstimator(robot, "panda_link8", np.zeros(3), "force", max_std=2.0,
                                 torque_noise=0.05)  # fmt: skip
    W, _ = est.solve_many(Q[:10], T[:10], S[:10])
    est2 = ContactWrenchEstimator(robot, "panda_link8", np.zeros(3), "force", max_std=2.0,
                                  torque_noise=0.05)  # fmt: skip
    ref = est2._solve_checked(Q[3], T[3], S[3], float(np.max(S[3])), None, True).vector
    np.testing.assert_array_equal(W[3], ref)
