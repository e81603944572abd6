"""Learned estimators on twin data: hybrid beats model-based, files, ONNX, OOD, bad input."""

import numpy as np
import pytest

pytest.importorskip("torch")

from forcesense.errors import InputError
from forcesense.learned.dataset import make_training_set, split_by_recording
from forcesense.learned.estimator import LearnedEstimator
from forcesense.learned.export import ModelFileError
from forcesense.learned.features import FeatureSpec, FeatureSpecMismatch
from forcesense.learned.generate import GenerationConfig, generate
from forcesense.learned.hybrid import model_based_tau_ext
from forcesense.learned.models import MLPConfig
from forcesense.learned.ood import InputDistribution
from forcesense.learned.train import TrainConfig
from forcesense.robot import load_robot

SIGNALS = ("current", "q", "dq", "ddq")


def rmse(e):
    return float(np.sqrt(np.mean(np.square(e))))


@pytest.fixture(scope="module")
def twin():
    """8 recordings of 4 s: ±10 % masses, 5 mm CoM shifts, unmodelled friction, hand pushes."""
    robot = load_robot("panda")
    cfg = GenerationConfig(duration=4.0, contact_rate=0.5, links=("panda_hand",))
    recs = generate(cfg, 8, seed=0, workers=2)
    base = model_based_tau_ext(robot, recs)  # from currents through the nominal drive
    spec = FeatureSpec.for_recording(recs[0], SIGNALS)
    data = make_training_set(recs, spec, "tau_ext", base=base)
    parts = split_by_recording(data, (0.6, 0.2, 0.2), seed=0)
    calls = []
    est = LearnedEstimator.fit(parts[0], parts[1], model=MLPConfig(hidden=(64, 64)),
                               config=TrainConfig(epochs=60, patience=10), n_members=3,
                               progress=lambda *a: calls.append(a))  # fmt: skip
    assert {c[0] for c in calls} == {0, 1, 2} and all(np.isfinite(c[2:]).all() for c in calls)
    return robot, recs, base, parts, est


def test_hybrid_beats_the_model_based_estimate(twin):
    _, _, _, (_, _, test), est = twin
    out = est.predict(test.X, test.base)
    model_based, hybrid = rmse(test.base - test.truth), rmse(out.value - test.truth)
    assert hybrid < 0.8 * model_based, (hybrid, model_based)
    assert out.std.shape == out.value.shape and np.all(out.std >= 0)
    # held-out recordings of the same distribution; 20 s of training data leave narrow
    # feature ranges (bench_learned_ood.py, 96 s: 2.9 %)
    assert out.ood.mean() < 0.25


def test_estimate_a_recording_and_the_file_round_trip(twin, tmp_path):
    _, recs, base, _, est = twin
    series = est.estimate(recs[-1], base=base[-1])
    assert len(series.value) == len(recs[-1]) and np.array_equal(series.t, recs[-1].t)
    path = est.save(tmp_path / "est.npz")
    again = LearnedEstimator.load(path, robot="panda")
    X = est.spec.build(recs[-1])[0][:50]
    b = base[-1][:50]
    assert np.allclose(again.predict(X, b).value, est.predict(X, b).value, atol=1e-12)
    assert again.spec == est.spec and again.hybrid and again.target == "tau_ext"
    with pytest.raises(FeatureSpecMismatch, match="robot"):
        LearnedEstimator.load(path, robot="ur5")
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ModelFileError, match=r"cut\.npz"):
        LearnedEstimator.load(tmp_path / "cut.npz")
    evil = tmp_path / "evil.npz"
    np.savez(evil, meta=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ModelFileError, match="pickled"):
        LearnedEstimator.load(evil)
    with pytest.raises(ModelFileError):
        LearnedEstimator.load(tmp_path / "missing.npz")


def test_onnx_members_match_numpy(twin, tmp_path):
    pytest.importorskip("onnxruntime")
    from forcesense.learned.export import OnnxEstimator

    _, recs, _, _, est = twin
    files = est.export_onnx(tmp_path / "onnx")
    assert len(files) == len(est.members)
    X = est.spec.build(recs[0])[0][::97]
    for f, member in zip(files, est.members, strict=True):
        onnx = OnnxEstimator.load(f)
        want = member.predict(X)
        assert np.allclose(onnx.predict(X), want, atol=1e-5 * (1 + np.abs(want).max()))
        assert onnx.metadata["spec"]["robot"] == "panda"
    loaded = LearnedEstimator.load(est.save(tmp_path / "e.npz"))
    with pytest.raises(InputError, match="after fit"):
        loaded.export_onnx(tmp_path / "x")


def test_bad_inputs_are_refused(twin):
    _, recs, base, (_, val, _), est = twin
    X = est.spec.build(recs[0])[0][:5]
    with pytest.raises(FeatureSpecMismatch, match="columns"):
        est.predict(X[:, :-1], base[0][:5])
    with pytest.raises(InputError, match="base="):
        est.predict(X)
    with pytest.raises(InputError):
        est.predict(np.where(np.ones_like(X, bool), np.nan, X), base[0][:5])
    other = FeatureSpec.for_recording(recs[0], ("q", "dq"))
    with pytest.raises(FeatureSpecMismatch):
        est.estimate(recs[0].reordered(tuple(reversed(recs[0].joint_names))), base=base[0])
    pure = make_training_set(recs[:2], other, "tau_ext")
    with pytest.raises(FeatureSpecMismatch):
        LearnedEstimator.fit(pure, val, n_members=1)


def test_the_ood_flag_separates_the_other_half_of_the_workspace():
    """Trained on joint 1 in [0.6, 1.6] rad, shown joint 1 in [−1.6, −0.6] rad."""
    half = dict(duration=2.0, contact_rate=0.5, max_amplitude=0.4)
    left = generate(GenerationConfig(joint1_range=(0.6, 1.6), **half), 8, seed=30, workers=2)
    right = generate(GenerationConfig(joint1_range=(-1.6, -0.6), **half), 2, seed=40,
                     workers=2)  # fmt: skip
    spec = FeatureSpec.for_recording(left[0], SIGNALS)
    X = [spec.build(r)[0] for r in left]
    dist = InputDistribution.fit(np.vstack(X[:6]))
    inside = np.mean([dist.flag(x).mean() for x in X[6:]])  # held-out, same half
    outside = np.mean([dist.flag(spec.build(r)[0]).mean() for r in right])
    # 12 s of training data here: held-out motion leaves its narrow ranges now and then
    # (bench_learned_ood.py, 96 s of training data: 2.9 % in, 100 % out)
    assert inside <= 0.2 and outside >= 0.9, (inside, outside)
