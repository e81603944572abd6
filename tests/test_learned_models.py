"""Tests of forcesense.learned.models / train / export (networks, training, deployment)."""

from __future__ import annotations

import copy
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.learned.models import MLPConfig, SequenceConfig
from forcesense.learned.numpy_mlp import ModelFileError, NumpyMLP, save_mlp_npz

torch = pytest.importorskip("torch")

from forcesense.learned.ensemble import ensemble_predict, train_ensemble  # noqa: E402
from forcesense.learned.train import TrainConfig, train  # noqa: E402


def synthetic(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """y = [sin(x0) + 0.5 x1, x2 x3] with x ~ U(-1.5, 1.5)^4; target std ~0.8."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, size=(n, 4))
    y = np.c_[np.sin(x[:, 0]) + 0.5 * x[:, 1], x[:, 2] * x[:, 3]]
    return x, y


def torch64(result, x: np.ndarray) -> np.ndarray:
    """Reference prediction of the torch model in float64."""
    m = copy.deepcopy(result.model).double().eval()
    xn = (x - result.x_mean) / result.x_std
    with torch.no_grad():
        yn = m(torch.from_numpy(xn)).numpy()
    return yn * result.y_std + result.y_mean


def weights(result) -> dict[str, np.ndarray]:
    return {k: v.detach().numpy().copy() for k, v in result.model.state_dict().items()}


@pytest.fixture(scope="module")
def fitted():
    x, y = synthetic(2000, seed=1)
    cfg = TrainConfig(epochs=120, batch_size=64, lr=3e-3, patience=30, seed=3)
    r = train(x[:1600], y[:1600], x[1600:], y[1600:], MLPConfig(hidden=(32, 32)), cfg)
    return r, x[1600:], y[1600:]


@pytest.fixture(scope="module", params=["tanh", "relu"])
def small_mlp(request):
    x, y = synthetic(400, seed=2)
    y = y * np.array([10.0, 0.1]) + np.array([3.0, -1.0])  # output scales far from 1
    cfg = TrainConfig(epochs=8, batch_size=64, lr=3e-3, seed=0)
    mc = MLPConfig(hidden=(16, 8), activation=request.param)
    return train(x[:300], y[:300], x[300:], y[300:], mc, cfg), x


# ---------------------------------------------------------------- configs


def test_configs_validate() -> None:
    with pytest.raises(InputError, match="activation"):
        MLPConfig(activation="sigmoid")
    with pytest.raises(InputError, match="dropout"):
        MLPConfig(dropout=1.0)
    with pytest.raises(InputError, match="hidden"):
        MLPConfig(hidden=(0,))
    with pytest.raises(InputError, match="kind"):
        SequenceConfig(kind="lstm")
    with pytest.raises(InputError, match="lr_schedule"):
        TrainConfig(lr_schedule="step")
    with pytest.raises(InputError, match="epochs"):
        TrainConfig(epochs=0)


def test_missing_torch_gives_install_hint(monkeypatch) -> None:
    from forcesense.errors import MissingDependencyError
    from forcesense.learned.models import build_mlp

    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingDependencyError, match=r"forcesense\[learn\]"):
        build_mlp(3, 2, MLPConfig())


# ---------------------------------------------------------------- training


def test_mlp_learns_known_mapping(fitted) -> None:
    r, xv, yv = fitted
    assert yv.std(axis=0).min() > 0.6
    rmse = np.sqrt(np.mean((r.predict(xv) - yv) ** 2, axis=0))
    assert np.all(rmse < 0.05), rmse
    assert r.model.training is False
    assert r.x_mean.shape == (4,) and r.y_std.shape == (2,)
    assert len(r.history) >= r.best_epoch + 1
    assert r.best_val_loss == min(h.val_loss for h in r.history)


def test_training_is_bit_reproducible() -> None:
    x, y = synthetic(300, seed=4)
    mc = MLPConfig(hidden=(16,), dropout=0.1)
    cfg = TrainConfig(epochs=6, batch_size=32, seed=7)
    a = train(x[:200], y[:200], x[200:], y[200:], mc, cfg)
    b = train(x[:200], y[:200], x[200:], y[200:], mc, cfg)
    c = train(x[:200], y[:200], x[200:], y[200:], mc, TrainConfig(epochs=6, batch_size=32, seed=8))
    wa, wb, wc = weights(a), weights(b), weights(c)
    assert all(np.array_equal(wa[k], wb[k]) for k in wa)
    assert a.history == b.history
    assert not all(np.array_equal(wa[k], wc[k]) for k in wa)


def test_early_stopping_on_noise_restores_best() -> None:
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(400, 3)), rng.normal(size=(400, 2))
    cfg = TrainConfig(epochs=300, batch_size=50, lr=1e-2, patience=5, seed=0)
    r = train(x[:300], y[:300], x[300:], y[300:], MLPConfig(hidden=(32,)), cfg)
    assert r.stopped_early
    assert len(r.history) < 300
    assert len(r.history) == r.best_epoch + 1 + cfg.patience
    # the kept weights are those of the best epoch
    xn = (x[300:] - r.x_mean) / r.x_std
    yn = (y[300:] - r.y_mean) / r.y_std
    with torch.no_grad():
        out = r.model(torch.from_numpy(xn.astype(np.float32))).numpy()
    assert np.mean((out - yn) ** 2) == pytest.approx(r.best_val_loss, rel=1e-5)


class Stop(Exception):
    pass


@pytest.mark.parametrize("schedule", ["plateau", "cosine"])
def test_checkpoint_resume_equals_uninterrupted(tmp_path, schedule) -> None:
    x, y = synthetic(300, seed=6)
    mc = MLPConfig(hidden=(16,), dropout=0.2)
    cfg = TrainConfig(epochs=10, batch_size=32, patience=3, lr_schedule=schedule, seed=1)
    ref = train(x[:200], y[:200], x[200:], y[200:], mc, cfg)

    def stop_at_4(epoch, train_loss, val_loss):
        if epoch == 4:
            raise Stop

    ck = tmp_path / "run.pt"
    with pytest.raises(Stop):
        train(x[:200], y[:200], x[200:], y[200:], mc, cfg, checkpoint=ck, progress=stop_at_4)
    assert ck.exists()
    seen = []
    res = train(
        x[:200], y[:200], x[200:], y[200:], mc, cfg, checkpoint=ck,
        progress=lambda e, a, b: seen.append(e),
    )  # fmt: skip
    assert seen and seen[0] == 5
    wr, ws = weights(ref), weights(res)
    assert all(np.array_equal(wr[k], ws[k]) for k in wr)
    assert ref.history == res.history and ref.best_epoch == res.best_epoch
    # a checkpoint of other data or settings is refused, not silently reused
    with pytest.raises(InputError, match="other data"):
        train(x[:200], y[:200] + 1, x[200:], y[200:], mc, cfg, checkpoint=ck)
    ck.write_bytes(ck.read_bytes()[:100])
    with pytest.raises(InputError, match="cannot read"):
        train(x[:200], y[:200], x[200:], y[200:], mc, cfg, checkpoint=ck)


def history_task(n: int, window: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows of an iid signal; the target is the value two steps before the newest."""
    s = np.random.default_rng(seed).normal(size=n + window)
    idx = np.arange(n)[:, None] + np.arange(window)[None, :]
    xw = s[idx][:, :, None]  # (n, window, 1), newest last
    return xw, xw[:, -3, :]


@pytest.mark.parametrize("kind", ["gru", "conv"])
def test_sequence_model_beats_mlp_on_history_task(kind, tmp_path) -> None:
    xw, y = history_task(1500, window=6, seed=8)
    cfg = TrainConfig(epochs=40, batch_size=64, lr=1e-2, patience=10, seed=0)
    sc = SequenceConfig(kind=kind, hidden=16, window=6)
    seq = train(xw[:1200], y[:1200], xw[1200:], y[1200:], sc, cfg)
    last = xw[:, -1, :]
    mlp = train(last[:1200], y[:1200], last[1200:], y[1200:], MLPConfig(hidden=(16,)), cfg)
    rmse_seq = np.sqrt(np.mean((seq.predict(xw[1200:]) - y[1200:]) ** 2))
    rmse_mlp = np.sqrt(np.mean((mlp.predict(last[1200:]) - y[1200:]) ** 2))
    assert rmse_seq < 0.3 < 0.8 < rmse_mlp
    with pytest.raises(ShapeError):
        seq.predict(xw[:5, :4])

    ort = pytest.importorskip("onnxruntime")
    assert ort
    from forcesense.learned.export import OnnxEstimator, export_onnx

    path = export_onnx(seq, tmp_path / f"{kind}.onnx", metadata={"window": 6})
    est = OnnxEstimator.load(path)
    assert est.sample_shape == (6, 1) and est.metadata == {"window": 6}
    ref = seq.predict(xw[1200:1300])
    assert np.allclose(est.predict(xw[1200:1300]), ref, atol=1e-5)
    assert np.allclose(est(xw[1200]), ref[0], atol=1e-5)


def test_ensemble_spread_grows_off_distribution() -> None:
    x, y = synthetic(600, seed=9)
    cfg = TrainConfig(epochs=25, batch_size=64, lr=3e-3, seed=10)
    members = train_ensemble(
        x[:500], y[:500], x[500:], y[500:], MLPConfig(hidden=(16, 16)), cfg, n_members=4
    )
    assert [m.seed for m in members] == [10, 11, 12, 13]
    mean_in, std_in = ensemble_predict(members, x[500:])
    _, std_out = ensemble_predict(members, x[500:] + 4.0)
    assert mean_in.shape == std_in.shape == (100, 2)
    assert np.median(std_out) > 2 * np.median(std_in)


def test_bad_training_inputs() -> None:
    x, y = synthetic(50, seed=0)
    mc, cfg = MLPConfig(hidden=(4,)), TrainConfig(epochs=1)
    with pytest.raises(ShapeError, match="rows"):
        train(x, y[:-1], x, y, mc, cfg)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError, match="X_train"):
        train(bad, y, x, y, mc, cfg)
    with pytest.raises(ShapeError, match="X_val"):
        train(x, y, x[:, :3], y, mc, cfg)
    with pytest.raises(ShapeError):
        train(x[:, :, None], y, x, y, mc, cfg)  # 3-D input for an MLP


# ---------------------------------------------------------------- export


def test_numpy_mlp_matches_torch(small_mlp, tmp_path) -> None:
    r, x = small_mlp
    meta = {"features": ["q", "dq"], "units": "N"}
    path = save_mlp_npz(r, tmp_path / "m.npz", metadata=meta)
    m = NumpyMLP.load(path)
    assert m.metadata == meta and m.d_in == 4 and m.d_out == 2
    ref = torch64(r, x)
    scale = np.abs(ref).max()
    assert np.abs(m.predict(x) - ref).max() < 1e-5 * scale
    assert np.abs(m(x) - ref).max() < 1e-5 * scale
    one = m(x[0])
    assert one.shape == (2,)
    assert np.abs(one - ref[0]).max() < 1e-5 * scale
    assert np.array_equal(m(x[0].tolist()), one)
    # the float32 torch path agrees loosely
    assert np.abs(r.predict(x) - ref).max() < 1e-4 * scale
    # single-sample latency (loose bound; the target is ~20 µs)
    xs = np.ascontiguousarray(x[1])
    times = []
    for _ in range(2000):
        t0 = time.perf_counter()
        m(xs)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 200e-6
    with pytest.raises(ShapeError):
        m(x[0, :3])
    with pytest.raises(ShapeError):
        m.predict(x[:, :3])
    bad = x[0].copy()
    bad[2] = np.inf
    with pytest.raises(NonFiniteError):
        m(bad)


def test_onnx_matches_torch(small_mlp, tmp_path) -> None:
    pytest.importorskip("onnxruntime")
    from forcesense.learned.export import OnnxEstimator, export_onnx

    r, x = small_mlp
    meta = {"features": ["tau"], "robot": "panda"}
    est = OnnxEstimator.load(export_onnx(r, tmp_path / "m.onnx", metadata=meta))
    assert est.metadata == meta
    assert est.sample_shape == (4,)
    assert est.model_info["activation"] == r.model_cfg.activation
    ref = torch64(r, x)
    scale = np.abs(ref).max()
    assert np.abs(est.predict(x) - ref).max() < 1e-5 * scale
    assert np.abs(est(x[0]) - ref[0]).max() < 1e-5 * scale
    with pytest.raises(ShapeError):
        est.predict(x[:, :3])
    with pytest.raises(ShapeError):
        est([*x[0, :5].tolist(), 1.0])


def test_numpy_inference_imports_neither_torch_nor_onnx(small_mlp, tmp_path) -> None:
    r, _ = small_mlp
    path = save_mlp_npz(r, tmp_path / "m.npz", metadata={})
    code = (
        "import sys, numpy as np\n"
        "from forcesense.learned.numpy_mlp import NumpyMLP\n"
        f"m = NumpyMLP.load({str(path)!r})\n"
        "m(np.zeros(4)); m.predict(np.zeros((3, 4)))\n"
        "bad = [k for k in ('torch', 'onnx', 'onnxruntime') if k in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_corrupted_and_hostile_npz_are_refused(small_mlp, tmp_path) -> None:
    r, _ = small_mlp
    good = save_mlp_npz(r, tmp_path / "good.npz", metadata={"a": 1})
    data = good.read_bytes()

    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match=r"trunc\.npz"):
        NumpyMLP.load(trunc)

    with pytest.raises(ModelFileError, match="no such"):
        NumpyMLP.load(tmp_path / "missing.npz")

    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}

    # a pickled object array whose unpickling would create a file: must not be loaded
    sentinel = tmp_path / "pwned"
    evil = tmp_path / "evil.npz"
    payload = np.empty(1, dtype=object)
    payload[0] = Evil(str(sentinel))
    np.savez(evil, **{**arrays, "W0": payload})
    with pytest.raises(ModelFileError, match="pickled"):
        NumpyMLP.load(evil)
    assert not sentinel.exists()

    missing = tmp_path / "missing_key.npz"
    np.savez(missing, **{k: v for k, v in arrays.items() if k != "y_std"})
    with pytest.raises(ModelFileError, match="y_std"):
        NumpyMLP.load(missing)

    nan = tmp_path / "nan.npz"
    w = arrays["W1"].copy()
    w[0, 0] = np.nan
    np.savez(nan, **{**arrays, "W1": w})
    with pytest.raises(ModelFileError, match="NaN"):
        NumpyMLP.load(nan)

    shape = tmp_path / "shape.npz"
    np.savez(shape, **{**arrays, "W1": arrays["W1"][:, :-1]})
    with pytest.raises(ModelFileError, match="layer 1"):
        NumpyMLP.load(shape)


class Evil:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.path),))


def test_corrupted_onnx_is_refused(small_mlp, tmp_path) -> None:
    pytest.importorskip("onnxruntime")
    from forcesense.learned.export import OnnxEstimator, export_onnx

    r, _ = small_mlp
    good = export_onnx(r, tmp_path / "good.onnx", metadata={})
    data = good.read_bytes()
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(data[: len(data) // 3])
    with pytest.raises(ModelFileError, match=r"bad\.onnx"):
        OnnxEstimator.load(bad)
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"\x00\xffnot an onnx model" * 10)
    with pytest.raises(ModelFileError, match=r"garbage\.onnx"):
        OnnxEstimator.load(garbage)
    with pytest.raises(InputError, match="JSON"):
        export_onnx(r, tmp_path / "x.onnx", metadata={"a": object()})
