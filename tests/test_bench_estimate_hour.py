"""bench_estimate_hour --quick --seconds 10: the CLI end to end, its in-process split and parts."""

from __future__ import annotations

import pytest

from benchutil import check_finite, run_quick

SPLIT = {"load_s", "robot_s", "calibrate_s", "replay_s", "monitor_run_s", "write_s", "total_s"}
PARTS = {"observer_run_us", "solve_many_us", "solve_many_point_force_us", "monitor_run_us",
         "observer_detector_run_us"}  # fmt: skip


def test_estimate_hour_quick() -> None:
    out = run_quick("bench_estimate_hour.py", "--seconds", "10", "--parts", "5000")
    check_finite(out)
    assert out["benchmark"] == "estimate_hour" and out["quick"] is True and out["seed"] == 1
    assert out["samples"] == 10_000 and out["seconds_of_data"] == 10.0
    assert out["contacts"] == 3 and out["threads"] >= 1
    assert out["backend"] in ("compiled", "numpy")
    assert isinstance(out["needs_model"], bool)
    assert out["events"] >= 1 and out["detected_samples"] > 0  # the contacts are found
    assert out["file_mb"] > 0.0 and out["generate_s"] > 0.0 and out["save_s"] > 0.0

    cli = out["cli"]
    assert cli["wall_s"] > 0.0 and cli["samples_per_s"] > 0.0
    assert cli["projected_hour_s"] == pytest.approx(cli["wall_s"] * 360.0)
    assert cli["target_s"] == 30.0 and isinstance(cli["pass"], bool)

    ip = out["in_process"]
    assert SPLIT <= set(ip)
    assert all(ip[k] >= 0.0 for k in SPLIT)
    assert ip["monitor_run_s"] <= ip["replay_s"]
    parts = sum(ip[k] for k in ("load_s", "robot_s", "calibrate_s", "replay_s", "write_s"))
    assert ip["total_s"] == pytest.approx(parts)
    assert ip["samples_per_s_monitor"] > 0.0 and ip["projected_hour_s"] > 0.0
    assert "cli_overhead_s" in out

    p = out["parts"]
    assert p["samples"] == 5000 and p["contact_model"] == "wrench" and p["weighted"] is True
    assert set(p) >= PARTS and all(p[k] > 0.0 for k in PARTS)
    assert "detector_us" in p  # a difference of two timings, may be slightly negative
