"""Benchmark: learned estimator speed, inference per sample and training on a million samples.

Inference: one feature vector of the Panda (x = [i, q, q̇, q̈], 28 values) through a 64×64
tanh MLP to τ_ext (7 values), one sample per call on one core: the pure-NumPy path
(:class:`~forcesense.learned.numpy_mlp.NumpyMLP`), ONNX Runtime
(:class:`~forcesense.learned.export.OnnxEstimator`, one thread) and, as the baseline, the
same network in PyTorch (``torch.no_grad``, one thread). Median and 99th percentile of
10,000 calls (quick: 1,000). Beside them, the whole per-sample step of a real-time loop:
:meth:`~forcesense.learned.streaming.LearnedStream.update` of a hybrid estimator with three
such members (input validation, the feature ring buffer, three networks, their mean and
spread, the out-of-distribution score and range test).

Training: one complete :func:`~forcesense.learned.train.train` run of an MLP (64×64, batch
1024, at most 20 epochs, early stopping with patience 3, a validation pass of 100,000
samples per epoch, 2 threads) on 1,000,000 synthetic samples with a known smooth 28 → 7
mapping (the time does not depend on where the samples come from): its wall time, epochs
and validation RMSE (quick: 20,000 samples, 2 epochs).

Targets (issue 8): inference ≤ 20 µs per sample; training on one million samples ≤ 5 minutes
on this 2-core machine. The quick run trains on 50 times fewer samples (training and
validation), so it judges the training target on a projection, printed as such: its first
epoch as measured (it holds the process's one-time warm-up, about 1 s) + its later epoch × 50
(an epoch's cost is its batches, in proportion to the samples) × 21: 20 epochs, the most the
full run does (early stopping may end it sooner), and one for the first epoch's extra cost
(measured here: a first epoch of 100,000–1,000,000 samples takes about two later ones). On
this machine the quick run projected 39 s where a full run took 50 s (20 epochs); with its two
cores busy with other work, 255 s against 550 s: training on 2 threads is only as fast as the
machine is idle.

Usage::

    python benchmarks/bench_learned_speed.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.learned.estimator import LearnedEstimator
from forcesense.learned.export import OnnxEstimator, export_onnx
from forcesense.learned.features import FeatureSpec
from forcesense.learned.models import MLPConfig
from forcesense.learned.numpy_mlp import NumpyMLP, mlp_layers
from forcesense.learned.ood import InputDistribution
from forcesense.learned.streaming import LearnedStream
from forcesense.learned.train import TrainConfig, train

D_IN, D_OUT = 28, 7
FULL_SAMPLES, FULL_EPOCHS = 1_000_000, 20
TARGET_TRAINING_S = 300.0  # [s]: 5 minutes for the full run


def mapping(X: np.ndarray) -> np.ndarray:
    """A smooth known 28 → 7 mapping."""
    W = np.random.default_rng(0).normal(size=(D_IN, D_OUT)) / np.sqrt(D_IN)
    return np.tanh(X @ W) + 0.1 * np.sin(X[:, :D_OUT])


def timed(fn: Any, x: np.ndarray, n: int) -> dict[str, float]:
    for _ in range(200):
        fn(x)
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(x)
        ts[i] = time.perf_counter() - t0
    return {"median_us": 1e6 * float(np.median(ts)), "p99_us": 1e6 * float(np.percentile(ts, 99))}


def stream_timing(result: Any, X: np.ndarray, x: np.ndarray, n: int) -> dict[str, float]:
    """Per-sample LearnedStream.update of a hybrid 3-member estimator (7 joints × 4 signals)."""
    ws, bs, act = mlp_layers(result)
    member = {"weights": ws, "biases": bs, "activation": act, "x_mean": result.x_mean,
              "x_std": result.x_std, "y_mean": result.y_mean, "y_std": result.y_std}  # fmt: skip
    joints = tuple(f"panda_joint{i}" for i in range(1, 8))
    spec = FeatureSpec("panda", joints, ("current", "q", "dq", "ddq"))
    est = LearnedEstimator(spec, "tau_ext", joints, None, True, [member] * 3,
                           InputDistribution.fit(X[:20_000]))  # fmt: skip
    stream = LearnedStream(est)
    i, q, dq, ddq, base = x[:7], x[7:14], x[14:21], x[21:], np.zeros(7)
    clock = [0.0]

    def step(_: np.ndarray) -> Any:
        clock[0] += 1e-3
        return stream.update(clock[0], current=i, q=q, dq=dq, ddq=ddq, base=base)

    return timed(step, x, n)


def full_run_seconds(t_train: float, per_epoch: list[float], n_train: int) -> dict[str, Any]:
    """The full run's training time [s]: measured, or projected from a smaller run (docstring)."""
    if n_train >= FULL_SAMPLES or len(per_epoch) < 2:
        return {"full_run_s": t_train, "full_run_basis": "measured"}
    scale = FULL_SAMPLES / n_train
    first, later = per_epoch[0], float(np.median(per_epoch[1:]))
    return {
        "full_run_s": first + later * scale * (FULL_EPOCHS + 1),
        "first_epoch_s": first,
        "later_epoch_s": later,
        "full_run_basis": f"projected: first epoch {first:.2f} s + {later:.3f} s per later epoch "
        f"× {scale:g} (samples) × {FULL_EPOCHS + 1} (epochs: the most, and the first's extra)",
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1,000 calls, 20,000 samples")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seed", type=int, default=0, help="seed of the data and the network")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed + 1)
    n_train = 20_000 if args.quick else FULL_SAMPLES
    X = rng.normal(size=(n_train, D_IN))
    Y = mapping(X)
    Xv = rng.normal(size=(max(n_train // 10, 1000), D_IN))
    Yv = mapping(Xv)
    epochs = 2 if args.quick else FULL_EPOCHS
    cfg = TrainConfig(epochs=epochs, batch_size=1024, patience=3, seed=args.seed, threads=2)
    per_epoch: list[float] = []
    last = [time.perf_counter()]

    def progress(epoch: int, train_loss: float, val_loss: float) -> None:
        now = time.perf_counter()
        per_epoch.append(now - last[0])
        last[0] = now

    t0 = time.perf_counter()
    result = train(X, Y, Xv, Yv, MLPConfig(hidden=(64, 64)), cfg, progress=progress)
    t_train = time.perf_counter() - t0
    epoch_s = float(np.median(per_epoch)) if per_epoch else t_train / epochs
    rmse = float(np.sqrt(np.mean((result.predict(Xv) - Yv) ** 2)))
    calls = 1000 if args.quick else 10_000
    x = rng.normal(size=D_IN)
    numpy_mlp = NumpyMLP.from_result(result)
    with tempfile.TemporaryDirectory() as tmp:
        onnx = OnnxEstimator.load(export_onnx(result, Path(tmp) / "m.onnx", metadata={}))
    net = result.model
    xt = torch.from_numpy(((x - result.x_mean) / result.x_std).astype(np.float32))[None]

    def torch_call(_: np.ndarray) -> Any:
        with torch.no_grad():
            return net(xt)

    inference = {"numpy": timed(numpy_mlp, x, calls), "onnxruntime": timed(onnx, x, calls),
                 "torch_baseline": timed(torch_call, x, calls),
                 "stream_update_3_members": stream_timing(result, X, x, calls)}  # fmt: skip
    out: dict[str, Any] = {
        "inference": inference,
        "training": {"samples": n_train, "epochs_run": len(result.history),
                     "seconds": t_train, "seconds_per_epoch": epoch_s,
                     "validation_rmse": rmse, "target_std": float(Yv.std()),
                     "target_s": TARGET_TRAINING_S, **full_run_seconds(t_train, per_epoch,
                                                                      n_train)},
        "agreement_numpy_torch": float(np.max(np.abs(numpy_mlp.predict(Xv[:100])
                                                     - result.predict(Xv[:100])))),
    }  # fmt: skip
    best = min(inference["numpy"]["median_us"], inference["onnxruntime"]["median_us"])
    out["pass"] = {"inference_20us": best <= 20.0,
                   "training_5min": out["training"]["full_run_s"] <= TARGET_TRAINING_S}  # fmt: skip
    out["seconds"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print(f"Learned estimator speed: MLP 64×64 tanh, {D_IN} → {D_OUT}, one core per call")
    print(f"  {'inference, one sample':<26}{'median µs':>11}{'p99 µs':>9}")
    for key, label in (("numpy", "NumPy"), ("onnxruntime", "ONNX Runtime"),
                       ("torch_baseline", "PyTorch (baseline)"),
                       ("stream_update_3_members", "stream update, 3 members")):  # fmt: skip
        r = inference[key]
        print(f"  {label:<26}{r['median_us']:>11.1f}{r['p99_us']:>9.1f}")
    print(f"  target ≤ 20 µs: {ok[out['pass']['inference_20us']]}")
    t = out["training"]
    print(f"\n  training on {t['samples']:,} samples (batch 1024, 2 threads): "
          f"{t['epochs_run']} epochs in {t['seconds']:.1f} s ({t['seconds_per_epoch']:.1f} s "
          f"per epoch); validation RMSE {t['validation_rmse']:.4f} (target std "
          f"{t['target_std']:.3f})\n  training on {FULL_SAMPLES:,} samples: "
          f"{t['full_run_s']:.1f} s, {t['full_run_basis']}; target ≤ {TARGET_TRAINING_S:g} s: "
          f"{ok[out['pass']['training_5min']]}")  # fmt: skip
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()
