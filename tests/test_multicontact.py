"""Two simultaneous contacts against truth in pure kinematics: τ = J_p1ᵀ·f1 + J_p2ᵀ·f2."""

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.sensorless.contact.localization import ContactLocalizer, SurfaceSampling
from forcesense.sensorless.contact.multicontact import (
    TwoContactLocalization,
    localize_two_contacts,
)
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate
from forcesense.sim.scenarios import into_surface, surface_point

LINKS = ["panda_link3", "panda_link4", "panda_link6", "panda_link7"]
SIGMA = 0.02  # torque noise [N·m]
BASE_SIGMA = np.r_[0.1, 0.1, 0.1, 0.01, 0.01, 0.01]  # base F/T noise [N, N·m]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def localizer(panda):
    sampling = SurfaceSampling.from_robot(panda, LINKS, spacing=0.01)
    return ContactLocalizer(panda, sampling, torque_noise=SIGMA)


def case(robot, seed, links):
    """Random q, 10 N contacts on ``links`` (one link per entry, drawn from each tuple)."""
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    tau, wrench, truth = np.zeros(robot.nv), np.zeros(6), []
    for choices in links:
        link = str(rng.choice(choices))
        p_link, p_world, n_world = surface_point(robot, link, q, rng)
        f = into_surface(n_world, 10.0, rng)
        tau += robot.point_jacobian(q, link, p_link)[:3].T @ f
        wrench += np.r_[f, np.cross(p_world, f)]
        truth.append((link, p_world))
    tau += rng.normal(0.0, SIGMA, robot.nv)
    wrench += rng.normal(0.0, BASE_SIGMA)
    return q, tau, wrench, truth


TWO = [("panda_link3", "panda_link4"), ("panda_link6", "panda_link7")]
ONE = [("panda_link6", "panda_link7")]


def test_two_contacts_with_a_base_wrench_are_localized(panda, localizer):
    good, n = 0, 12
    for seed in range(n):
        q, tau, wrench, truth = case(panda, seed, TWO)
        res = localize_two_contacts(localizer, q, tau, base_wrench=wrench)
        assert isinstance(res, TwoContactLocalization)
        assert res.n_contacts == 2, seed  # no single contact explains two
        assert res.n_equations == 13 and not res.underdetermined
        assert res.score_two < res.score_one - 100
        fit = res.pair
        assert fit.n_parameters == 10 and fit.chi2 < 40
        errors = [np.linalg.norm(c.point_in_world - p) for c, (_, p) in
                  zip(fit.contacts, truth, strict=True)]  # fmt: skip
        good += max(errors) < 0.03
        # the forces add up to the measured base force
        total = sum(c.force_in_world for c in fit.contacts)
        np.testing.assert_allclose(total, wrench[:3], atol=1.5)
        assert set(res.pair_fits) == {("panda_link3", "panda_link4"),
                                      ("panda_link3", "panda_link6"),
                                      ("panda_link3", "panda_link7"),
                                      ("panda_link4", "panda_link6"),
                                      ("panda_link4", "panda_link7"),
                                      ("panda_link6", "panda_link7")}  # fmt: skip
        assert abs(sum(res.pair_probability.values()) - 1.0) < 1e-9
        assert len(res.contacts) == 2
    assert good >= 7, good


def test_one_contact_is_not_mistaken_for_two(panda, localizer):
    ones = 0
    for seed in range(10):
        q, tau, wrench, truth = case(panda, 100 + seed, ONE)
        res = localize_two_contacts(localizer, q, tau, base_wrench=wrench)
        ones += res.n_contacts == 1
        if res.n_contacts == 1:
            (c,) = res.contacts
            assert c.link == res.single.link
            assert np.linalg.norm(c.point_in_world - truth[0][1]) < 0.03
    assert ones >= 9, ones


def test_torques_alone_report_two_contacts_as_underdetermined(panda, localizer):
    for seed in range(6):
        q, tau, _, _ = case(panda, 200 + seed, TWO)
        res = localize_two_contacts(localizer, q, tau)
        assert res.n_equations == 7 and res.underdetermined and res.pair.underdetermined
        assert res.pair.n_parameters == 7
        assert res.ambiguous, seed  # never a confident answer
        assert res.single.chi2 > 10 or res.single.ambiguous


def test_torques_alone_single_distal_contact_stays_single(panda, localizer):
    ones = 0
    for seed in range(6):
        q, tau, _, _ = case(panda, 300 + seed, [("panda_link7",)])
        res = localize_two_contacts(localizer, q, tau)
        ones += res.n_contacts == 1
        if res.n_contacts == 2:
            assert res.ambiguous  # underdetermined two-contact answers are always ambiguous
    assert ones >= 4, ones


def test_estimate_input_and_read_only_results(panda, localizer):
    q, tau, wrench, _ = case(panda, 0, TWO)
    est = ExternalTorqueEstimate(1.5, tau, std=np.full(7, SIGMA), valid=False)
    res = localize_two_contacts(localizer, q, est, base_wrench=wrench, links=LINKS[1:],
                                rounds=1, seeds=4)  # fmt: skip
    assert res.t == 1.5 and res.valid is False
    assert set(res.pair_fits) == {("panda_link4", "panda_link6"), ("panda_link4", "panda_link7"),
                                  ("panda_link6", "panda_link7")}  # fmt: skip
    c = res.pair.contacts[0]
    with pytest.raises(ValueError):
        c.point_in_world[0] = 1.0
    assert res.is_ambiguous(min_margin=np.inf)


def test_bad_inputs_raise_clear_errors(panda, localizer):
    q, tau, wrench, _ = case(panda, 0, TWO)
    with pytest.raises(InputError, match="ContactLocalizer"):
        localize_two_contacts(object(), q, tau)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="two candidate links"):
        localize_two_contacts(localizer, q, tau, links=["panda_link6"])
    with pytest.raises(InputError, match="seeds"):
        localize_two_contacts(localizer, q, tau, seeds=0)
    with pytest.raises(InputError, match="rounds"):
        localize_two_contacts(localizer, q, tau, rounds=True)  # type: ignore[arg-type]
    with pytest.raises(ShapeError):
        localize_two_contacts(localizer, q, tau[:6])
    with pytest.raises(NonFiniteError):
        localize_two_contacts(localizer, q, np.r_[tau[:6], np.nan])
    with pytest.raises(ShapeError):
        localize_two_contacts(localizer, q, tau, base_wrench=wrench[:5])
    with pytest.raises(InputError, match="base_noise"):
        localize_two_contacts(localizer, q, tau, base_wrench=wrench, base_noise=(0.1, -1.0))
    with pytest.raises(InputError, match="not in the sampling"):
        localize_two_contacts(localizer, q, tau, links=["panda_link5", "panda_link7"])
    no_noise = ContactLocalizer(panda, localizer.sampling)
    with pytest.raises(InputError, match="noise"):
        localize_two_contacts(no_noise, q, tau)


def test_the_old_contact_estimate_name_fails_naming_the_new_one():
    with pytest.raises(ImportError, match="LocalizedContact"):
        from forcesense.sensorless.contact.multicontact import ContactEstimate
    with pytest.raises(ImportError, match="LocalizedContact"):
        from forcesense.sensorless.contact import ContactEstimate  # noqa: F401
