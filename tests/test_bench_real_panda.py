"""bench_real_panda_free.py runs in quick mode (tests/data subset) and reports sane figures.

The figures of the quick mode mean nothing (0.75 s of identification); these tests catch rot:
a script that no longer runs, a JSON that lost a field, a NaN, a broken split or a rebuilt
inertial model that no longer reproduces the identification.
"""

import importlib.util

import pytest

from benchutil import BENCH, check_finite, run_quick

NAME = "bench_real_panda_free.py"


@pytest.fixture(scope="module")
def out():
    return run_quick(NAME)


def test_quick_json(out):
    check_finite(out)
    assert out["benchmark"] == "real_panda_free"
    assert out["quick"] is True
    assert out["data"].endswith("tests/data/panda_freespace_cognetti")
    assert out["samples_train"] + out["samples_test"] == out["samples"]
    assert 0 < out["samples_evaluated"] <= out["samples_test"]
    assert out["gain_per_s"] == 50.0
    nv = 7
    assert len(out["measured_torque_rms"]) == nv
    rows = out["estimates"]
    assert {
        "measured torque (no model: −τ)",
        "offline reference (nominal)",
        "residual, nominal",
        "observer + friction",
        "observer + friction + base inertials",
        "residual + friction + base inertials",
    } <= set(rows)
    assert any(k.startswith("observer, nominal, q̇") for k in rows)
    for r in [*rows.values(), out["whole_recording"]]:
        assert {len(r[k]) for k in ("rms", "max_abs", "mean", "rel_rms")} == {nv}
        for rms, mx, mean, rel in zip(r["rms"], r["max_abs"], r["mean"], r["rel_rms"], strict=True):
            assert 0 <= abs(mean) <= rms <= mx
            assert rel >= 0
    # The no-model row is −τ itself: 100 % of the measured torque's RMS.
    assert rows["measured torque (no model: −τ)"]["rel_rms"] == pytest.approx([1.0] * nv)
    assert rows["measured torque (no model: −τ)"]["rms"] == pytest.approx(
        out["measured_torque_rms"]
    )
    # The rebuilt inertials reproduce the identification's Y_B·β̂ to round-off.
    assert out["inertial"]["model_check_max_abs_Nm"] < 1e-8
    assert out["inertial"]["base_parameters"] > 0
    assert all(v > 0 for v in out["seconds_per_sample"].values())


def test_main_prints_table(capsys):
    spec = importlib.util.spec_from_file_location("bench_real_panda_free", BENCH / NAME)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(["--quick"])
    text = capsys.readouterr().out
    assert "RMS of τ_ext [N·m], test part" in text
    assert "observer + friction + base inertials" in text
    assert res["quick"] is True
