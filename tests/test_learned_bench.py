"""The learned-estimator benchmarks run in quick mode and report finite, sane figures."""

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


def test_bench_learned_ood_quick():
    out = run_quick("bench_learned_ood.py")
    check_finite(out)
    f = out["forcesense"]
    # 3 training recordings of 2 s in quick mode: rates only in range (targets: full run)
    assert 0.0 <= f["in_flagged"] <= 1.0 and 0.0 <= f["out_flagged"] <= 1.0
    assert set(out["pass"]) == {"out_90", "in_5"}


def test_bench_learned_speed_quick():
    out = run_quick("bench_learned_speed.py")
    check_finite(out)
    inf = out["inference"]
    assert inf["numpy"]["median_us"] < 500 and inf["onnxruntime"]["median_us"] < 2000
    assert out["agreement_numpy_torch"] < 1e-4
    assert out["training"]["samples"] == 20_000
