"""Training recordings from the twin: seeded, parallel (processes and Ray) and checked."""

import numpy as np
import pytest

from forcesense.errors import InputError
from forcesense.learned.generate import GenerationConfig, generate, generate_one

CFG = GenerationConfig(duration=1.5, contact_rate=2.0, contact_duration=(0.3, 0.6))


def test_a_recording_has_contacts_truth_and_its_settings():
    rec = generate_one(CFG, 4)
    assert len(rec) == 1500 and rec.robot == "panda"
    for name in ("q", "dq", "ddq", "tau", "current", "tau_ext", "wrench"):
        assert getattr(rec, name) is not None, name
    assert rec.ft_frame == "panda_hand"
    assert len(rec.contacts) >= 1
    # τ_ext is non-zero exactly while some contact is active
    active = np.any([c.active for c in rec.contacts], axis=0)
    assert np.abs(rec.tau_ext[~active]).max() < 1e-9
    assert np.abs(rec.tau_ext[active]).max() > 0.5
    for c in rec.contacts:
        f = np.linalg.norm(c.force_in_world[c.active], axis=1)
        assert f.max() <= CFG.force_range[1] + 1e-9
    meta = rec.metadata["generation"]
    assert meta["seed"] == 4 and meta["mass_mismatch"] == CFG.mass_mismatch
    again = generate_one(CFG, 4)
    assert np.array_equal(again.tau, rec.tau)  # the seed fixes everything


def test_processes_and_ray_give_the_same_recordings():
    one = generate(CFG, 2, seed=10)
    two = generate(CFG, 2, seed=10, workers=2)
    assert [r.metadata["generation"]["seed"] for r in two] == [10, 11]
    for a, b in zip(one, two, strict=True):
        assert np.array_equal(a.tau, b.tau) and np.array_equal(a.tau_ext, b.tau_ext)
    pytest.importorskip("ray")
    on_ray = generate(CFG, 2, seed=10, ray_address="local")
    for a, b in zip(one, on_ray, strict=True):
        assert np.array_equal(a.current, b.current)


def test_half_workspace_and_bad_settings():
    left = GenerationConfig(duration=1.0, contact_rate=0.0, joint1_range=(0.8, 1.2),
                            max_amplitude=0.3)  # fmt: skip
    rec = generate_one(left, 1)
    assert rec.q[:, 0].min() > 0.8 - 0.35 and len(rec.contacts) == 0
    for kwargs in ({"duration": 0.5}, {"dt": 0.1}, {"force_range": (5.0, 1.0)},
                   {"contact_rate": -1.0}, {"mass_mismatch": 1.5},
                   {"contact_duration": (0.1, 0.2)}, {"joint1_range": (1.0,)}):  # fmt: skip
        with pytest.raises(InputError):
            GenerationConfig(**kwargs)
    with pytest.raises(InputError):
        generate(CFG, 0)
    with pytest.raises(InputError):
        generate(CFG, 1, workers=0)
    with pytest.raises(InputError):
        generate("panda", 1)  # type: ignore[arg-type]


def test_one_robot_by_default_or_a_new_one_per_recording():
    cfg = GenerationConfig(duration=1.0, contact_rate=0.0)
    a, b = generate_one(cfg, 1), generate_one(cfg, 2)
    assert a.metadata["mismatch"] == b.metadata["mismatch"]  # robot_seed=0: the same robot
    assert not np.array_equal(a.q, b.q)  # different trajectories
    rnd = GenerationConfig(duration=1.0, contact_rate=0.0, robot_seed=None)
    c, d = generate_one(rnd, 1), generate_one(rnd, 2)
    assert c.metadata["mismatch"] != d.metadata["mismatch"]
    with pytest.raises(InputError):
        GenerationConfig(robot_seed=-1)
