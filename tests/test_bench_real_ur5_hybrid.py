"""bench_real_ur5_hybrid.py --quick: on the UR5 subsets in tests/data (never ../shared)."""

from pathlib import Path

import pytest

from benchutil import check_finite, run_quick

pytest.importorskip("torch")
DATA = Path(__file__).resolve().parent / "data" / "ur5_kkufieta"
pytestmark = pytest.mark.skipif(
    not (DATA / "Movement_No10_Standstill_ForceSensor_Fx").is_dir()
    or not (DATA / "Movement_No9_Singularity_Free_NoDist").is_dir(),
    reason="the UR5 subsets in tests/data are absent",
)


def test_benchmark_quick():
    out = run_quick("bench_real_ur5_hybrid.py")
    assert out["quick"] is True and out["test"] == "Movement_No10_Standstill_ForceSensor_Fx"
    check_finite(out["rmse"])
    for key in ("model_based", "hybrid"):
        assert len(out[key]["axes"]) == 3 and out[key]["vector"] >= 0
    assert out["reduction"] == pytest.approx(
        1 - out["hybrid"]["vector"] / out["model_based"]["vector"]
    )
    assert out["model_based"] == out["rmse"]["all"]["model-based (tared)"]
    assert out["hybrid"] == out["rmse"]["all"]["hybrid (tared)"]
    assert 0 < out["contact_samples"] <= out["samples"]
    assert out["rows_train"] > 0 and out["rows_validation"] > 0
    assert 0.0 <= out["ood_share_test"] <= 1.0
    # the guarded hybrid falls back to the model-based force where the input is flagged
    guarded = out["rmse"]["all"]["hybrid, OOD → model-based (tared)"]
    if out["ood_share_test"] == 1.0:
        assert guarded["vector"] == pytest.approx(out["model_based"]["vector"], rel=1e-9)
    # Quick (638 training rows, 5 epochs): measured model-based 7.42 N RMS against the F/T
    # sensor (the UR controller's own log_tcp_force, negated into our sign: 8.84 N), hybrid
    # 7.45 N (reduction −0.4 %; before issue 16's sign and mount fix 7.04 / 8.48 / 7.13 N);
    # a frame or sign bug in the model-based force, or a hybrid that learned the wrong residual,
    # is far off these.
    ur = out["rmse"]["all"]["UR log_tcp_force (tared)"]["vector"]
    assert 4.0 < out["model_based"]["vector"] < min(10.0, ur)
    assert out["reduction"] > -0.25
