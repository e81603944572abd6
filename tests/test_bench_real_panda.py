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
    # The nominal rows need no identification, so they mean something in quick mode too: the
    # nominal model explains the measured torque on every joint (RMS of τ_ext / RMS of τ:
    # measured 0.19-0.92; a sign or frame bug in gravity or the observer exceeds 1) and the
    # online estimators agree with the offline reference (measured within 10 % per joint).
    nominal = rows["observer, nominal, q̇ 30 Hz"]
    assert max(nominal["rel_rms"]) < 1.0 and sum(nominal["rel_rms"]) / nv < 0.6  # 0.44
    ref = rows["offline reference (nominal)"]["rms"]
    for key in ("observer, nominal, q̇ 30 Hz", "observer, nominal, q̇ unfiltered",
                "residual, nominal"):  # fmt: skip
        assert rows[key]["rms"] == pytest.approx(ref, rel=0.15)
    # the residual and the observer on unfiltered q̇ are two forms of one estimate
    assert rows["residual, nominal"]["rms"] == pytest.approx(
        rows["observer, nominal, q̇ unfiltered"]["rms"], rel=0.02
    )


def test_main_prints_table(capsys):
    spec = importlib.util.spec_from_file_location("bench_real_panda_free", BENCH / NAME)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(["--quick"])
    text = capsys.readouterr().out
    assert "RMS of τ_ext [N·m], test part" in text
    assert "observer + friction + base inertials" in text
    assert res["quick"] is True
