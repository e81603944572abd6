"""The learned-estimator benchmarks run in quick mode; their key figures are bounded.

Seeded and deterministic (training is reproducible bit for bit) except for timings; each bound
sits near the figure measured with --seed 1 (given beside it), so that a sign or target bug
breaks it, and timings get generous bounds for shared 2-core machines.
"""

import pytest

from benchutil import check_finite, run_quick

pytest.importorskip("torch")


def test_bench_learned_accuracy_quick():
    out = run_quick("bench_learned_accuracy.py")
    check_finite(out)
    r = out["force_rmse_N"]
    assert set(r) == {"model_based", "pure", "hybrid"} and all(v > 0 for v in r.values())
    assert r["model_based"] < 20.0  # N: the observer works on the twin at all
    assert set(out["pass"]) == {"hybrid_half", "pure_1N"}
    seen = out["force_rmse_observable_N"]
    assert set(seen) == set(r) and 0.0 < out["observable_share"] <= 1.0
    if out["observable_share"] == 1.0:  # no sample excluded: the same figures
        assert seen == pytest.approx(r)
    # 6 recordings of 3 s (targets: full run): measured model-based 4.49 N, pure network
    # 0.82 N (target ≤ 1 N), hybrid 2.47 N, hybrid / model-based 0.55 (target ≤ 0.5); a hybrid
    # that learned the wrong residual (sign, base) is no better than the model
    assert 2.0 < r["model_based"] < 8.0
    assert r["pure"] < 1.5
    assert out["hybrid_over_model_based"] == pytest.approx(r["hybrid"] / r["model_based"])
    assert out["hybrid_over_model_based"] < 0.8


def test_bench_learned_ood_quick():
    out = run_quick("bench_learned_ood.py")
    check_finite(out)
    f = out["forcesense"]
    # 3 training recordings of 2 s in quick mode: rates only in range (targets: full run)
    assert 0.0 <= f["in_flagged"] <= 1.0 and 0.0 <= f["out_flagged"] <= 1.0
    assert set(out["pass"]) == {"out_90", "in_5"}
    # measured: 100 % of the out-of-distribution samples flagged (target ≥ 90 %), 81 % of the
    # in-distribution ones (6 s of training data; full run 2.9 %): a score that flags
    # everything or nothing breaks these
    assert f["out_flagged"] >= 0.9 and out["pass"]["out_90"]
    assert f["in_flagged"] <= 0.95
    # the ensemble spread alone, the baseline, flags none of them
    assert out["baseline_ensemble_std"]["out_flagged"] < f["out_flagged"]


def test_bench_learned_speed_quick():
    out = run_quick("bench_learned_speed.py")
    check_finite(out)
    inf = out["inference"]
    assert out["agreement_numpy_torch"] < 1e-4
    assert out["training"]["samples"] == 20_000
    # timings (medians, loose for shared machines): measured NumPy 11 µs (target ≤ 20 µs),
    # ONNX Runtime 32 µs, a 3-member stream update 62 µs
    assert inf["numpy"]["median_us"] < 100 and inf["onnxruntime"]["median_us"] < 300
    assert inf["stream_update_3_members"]["median_us"] < 1000
    t = out["training"]
    assert t["validation_rmse"] < 0.7 * t["target_std"]  # measured 0.50× after 2 epochs
    # the 5-minute target is judged on the full run projected from the quick one, never passed
    # by construction (measured: 39 s projected, 50 s in a full run; on this 2-core machine
    # busy with other work the 2-thread epochs slow down up to 40×, 255-1650 s projected, so
    # the projection itself is not bound here)
    assert t["full_run_basis"].startswith("projected")
    assert t["target_s"] == 300.0
    assert t["full_run_s"] == pytest.approx(t["first_epoch_s"] + t["later_epoch_s"] * 50 * 21)
    assert out["pass"]["training_5min"] == (t["full_run_s"] <= t["target_s"])
