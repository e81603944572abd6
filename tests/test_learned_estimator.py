"""Learned estimators on twin data: hybrid beats model-based, files, ONNX, OOD, bad input."""

import numpy as np
import pytest

pytest.importorskip("torch")

from forcesense.errors import InputError
from forcesense.learned.dataset import make_training_set, split_by_recording
from forcesense.learned.estimator import LearnedEstimator
from forcesense.learned.features import FeatureSpec, FeatureSpecMismatch
from forcesense.learned.generate import GenerationConfig, generate
from forcesense.learned.hybrid import model_based_tau_ext
from forcesense.learned.models import MLPConfig
from forcesense.learned.numpy_mlp import ModelFileError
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


def test_a_stream_equals_the_batch_estimate_sample_by_sample(twin):
    """The ring buffer stacks the same history as FeatureSpec.build (history 3, stride 2)."""
    from forcesense.learned.streaming import LearnedStream

    _, recs, base, _, _ = twin
    spec = FeatureSpec.for_recording(recs[0], ("current", "sin_q", "cos_q", "dq"), history=3,
                                     stride=2)  # fmt: skip
    data = make_training_set(recs[:4], spec, "tau_ext", base=base[:4])
    tr, va, _ = split_by_recording(data, (0.75, 0.25, 0.0), seed=0)
    est = LearnedEstimator.fit(tr, va, model=MLPConfig(hidden=(16,)),
                               config=TrainConfig(epochs=2), n_members=2)  # fmt: skip
    rec, b = recs[5], base[5]
    batch = est.estimate(rec, base=b)
    stream = LearnedStream(est)
    got = []
    for i in range(300):
        s = stream.update(float(rec.t[i]), current=rec.current[i], q=rec.q[i], dq=rec.dq[i],
                          base=b[i])  # fmt: skip
        assert (s is None) == (i < spec.span)
        if s is not None:
            got.append((s.value, s.std, s.ood, s.score))
    n = len(got)
    assert n == 300 - spec.span and np.array_equal(batch.index[:n], np.arange(spec.span, 300))
    assert np.allclose([g[0] for g in got], batch.value[:n], atol=1e-10)
    assert np.allclose([g[1] for g in got], batch.std[:n], atol=1e-10)
    assert np.array_equal([g[2] for g in got], batch.ood[:n])
    assert np.allclose([g[3] for g in got], batch.score[:n], rtol=1e-9)
    # a gap (a lost second) restarts the history: no estimate stacked across it
    assert stream.update(float(rec.t[300]) + 1.0, current=rec.current[300], q=rec.q[300],
                         dq=rec.dq[300], base=b[300]) is None  # fmt: skip


def test_out_of_distribution_inputs_fall_back_to_the_model_based_estimate(twin):
    from forcesense.learned.streaming import LearnedStream

    _, recs, base, _, est = twin
    rec, b = recs[-1], base[-1]
    X = est.spec.build(rec)[0][:40].copy()
    X[20:, est.spec.signals.index("q") * est.spec.nv + 1] += 3.0  # joint 2 far off its range
    keep, safe = est.predict(X, b[:40]), est.predict(X, b[:40], on_ood="base")
    assert keep.ood[20:].all() and not keep.fallback.any()
    assert np.array_equal(safe.fallback, safe.ood)
    assert np.allclose(safe.value[20:], b[20:40]) and not np.allclose(keep.value[20:], b[20:40])
    inside = ~safe.ood
    assert inside.any() and np.allclose(safe.value[inside], keep.value[inside])
    stream = LearnedStream(est, on_ood="base")
    q = rec.q[0] + np.r_[0.0, 3.0, np.zeros(rec.nv - 2)]
    s = stream.update(0.0, current=rec.current[0], q=q, dq=rec.dq[0], ddq=rec.ddq[0], base=b[0])
    assert s is not None and s.ood and s.fallback and np.allclose(s.value, b[0])
    with pytest.raises(InputError, match="on_ood"):
        LearnedStream(est, on_ood="bad")


def test_a_stream_refuses_bad_samples_and_loses_nothing(twin):
    from forcesense.learned.streaming import LearnedStream
    from forcesense.recording import RecordingError

    _, recs, base, _, est = twin
    rec, b = recs[-1], base[-1]
    stream = LearnedStream(est)

    def sample(i, **over):
        kw = dict(current=rec.current[i], q=rec.q[i], dq=rec.dq[i], ddq=rec.ddq[i], base=b[i])
        kw.update(over)
        return stream.update(float(rec.t[i]), **kw)

    first = sample(0)
    assert first is not None
    with pytest.raises(RecordingError, match="not after"):
        sample(0)
    with pytest.raises(InputError, match="ddq="):
        sample(1, ddq=None)
    with pytest.raises(InputError, match="base="):
        sample(1, base=None)
    with pytest.raises(InputError, match="shape"):
        sample(1, q=rec.q[1][:-1])
    with pytest.raises(InputError, match="NaN"):
        sample(1, dq=np.full(rec.nv, np.nan))
    again = sample(1)  # none of the refused samples was stored
    want = est.predict(est.spec.build(rec)[0][1], b[1][None])
    assert np.allclose(again.value, want.value[0], atol=1e-12)
