"""bench_observer_speed --quick: the momentum observer's compiled core, its floor and a peer."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("mujoco")

from benchutil import check_finite, check_table, run_quick

PER_SAMPLE = {"python_floor", "cpp_floor", "peer", "update", "step", "update_numpy"}
BATCH = {"python_floor", "cpp_floor", "run_1", "run_all", "run_numpy"}
COMPILED_ONLY = {"cpp_floor", "update", "step"}


def test_observer_speed_quick() -> None:
    out = run_quick("bench_observer_speed.py")
    check_finite(out)
    assert out["quick"] is True
    assert out["seed"] == 1
    assert out["rounds"] == 3
    assert out["samples"] == 1000
    assert out["threads"] >= 1
    compiled = out["backend"] == "compiled"
    assert out["backend"] in ("compiled", "numpy")

    agree = out["agreement"]
    assert agree["run_vs_update"] <= 1e-12
    assert agree["step_vs_update"] <= 1e-12
    assert agree["peer_vs_update"] <= 1e-9
    if compiled:
        assert agree["numpy_vs_compiled"] <= 1e-12

    rows = out["per_sample"]
    check_table(rows, PER_SAMPLE, "us", compiled, COMPILED_ONLY)
    assert rows["python_floor"]["x_floor"] == 1.0
    t = out["update_target"]
    assert t["target"] == 1.2 and isinstance(t["pass"], bool)
    assert (t["ratio"] is None) == (not compiled)

    check_table(out["batch"], BATCH, "samples_per_s", compiled, {"cpp_floor"})
    assert out["run_target"]["target"] == 1_000_000.0
    assert isinstance(out["run_target"]["pass"], bool)

    length = out["length_scaling"]
    assert [r["samples"] for r in length["rows"]] == [125, 250, 500, 1000]
    assert all(r["us_per_sample"] > 0.0 for r in length["rows"])
    assert length["linearity"] >= 1.0 and math.isfinite(length["linearity"])

    dof = out["dof_scaling"]
    assert [(r["robot"], r["nv"]) for r in dof] == [
        ("ur5", 6),
        ("panda", 7),
        ("baxter", 19),
        ("talos", 44),
    ]
    for r in dof:
        assert r["floor_us"] > 0.0 and r["update_us"] > 0.0 and r["run_samples_per_s"] > 0.0
        assert r["ratio"] == pytest.approx(r["update_us"] / r["floor_us"])
