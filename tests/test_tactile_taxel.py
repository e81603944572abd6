"""Taxel physics: capacitive and piezoresistive taxels, read-outs, calibration, faulty taxels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcesense.errors import (
    CalibrationFileError,
    GeometryError,
    InputError,
    NonFiniteError,
    ShapeError,
)
from forcesense.tactile.calibration import (
    TaxelCalibration,
    find_dead_taxels,
    find_stuck_taxels,
    fit_taxel_calibration,
)
from forcesense.tactile.taxel import (
    EPSILON_0,
    CapacitiveChain,
    CapacitiveTaxel,
    ForceSensingResistor,
    PiezoresistiveChain,
    RcTimer,
)

E0 = 8.8541878188e-12  # CODATA 2022 [F/m], written out here on purpose
A, B, D0, E, ER, LIM = 2e-3, 3e-3, 100e-6, 500e3, 3.0, 0.5
PRESSURES = np.array([0.0, 1.0, 250.0, 1e3, 1e4, 5e4, 2e5, 1e6, 1e8])


def taxel(fringe: bool = False) -> CapacitiveTaxel:
    return CapacitiveTaxel(A, B, D0, E, ER, LIM, fringe)


# --- capacitive taxel ------------------------------------------------------------------------


def test_parallel_plate_capacitance_matches_hand_numbers():
    assert EPSILON_0 == E0
    t = taxel()
    # 8.8541878188e-12·3·6e-6/1e-4 = 1.59375380738e-12 F
    np.testing.assert_allclose(t.rest_capacitance, 1.593753807384e-12, rtol=1e-12)
    np.testing.assert_allclose(t.capacitance(0.0), E0 * ER * A * B / D0, rtol=1e-12)
    # 50 kPa: ε = 50e3·0.5/(500e3·0.5 + 50e3) = 1/12, d = 11/12·d0
    np.testing.assert_allclose(t.strain(50e3), 1.0 / 12.0, rtol=1e-14)
    np.testing.assert_allclose(t.gap(50e3), D0 * 11.0 / 12.0, rtol=1e-14)
    np.testing.assert_allclose(t.capacitance(50e3), E0 * ER * A * B / (D0 * 11 / 12), rtol=1e-12)


def test_palmer_fringe_correction_matches_formula():
    d = D0 * 11.0 / 12.0
    fa = 1 + d / (math.pi * A) * (1 + math.log(2 * math.pi * A / d))
    fb = 1 + d / (math.pi * B) * (1 + math.log(2 * math.pi * B / d))
    want = E0 * ER * A * B / d * fa * fb
    t = taxel(fringe=True)
    np.testing.assert_allclose(t.capacitance(50e3), want, rtol=1e-12)
    assert 1.0 < t.rest_capacitance / taxel().rest_capacitance < 1.2  # fringe adds a few %


def test_dielectric_stiffens_and_gap_never_closes():
    t = taxel()
    p = np.logspace(0, 12, 200)
    eps = t.strain(p)
    assert np.all(np.diff(eps) > 0) and np.all(eps < LIM)
    assert np.all(t.gap(p) > D0 * (1 - LIM))
    np.testing.assert_allclose(t.strain(1.0), 1.0 / E, rtol=1e-5)  # small strain: p = E·ε
    tangent = np.diff(p) / np.diff(eps)
    assert np.all(np.diff(tangent) > 0)  # strain-stiffening
    assert t.capacitance(1e12) < t.limit_capacitance


@pytest.mark.parametrize("fringe", [False, True])
def test_pressure_capacitance_round_trip(fringe):
    t = taxel(fringe)
    c = t.capacitance(PRESSURES.reshape(3, 3))
    assert c.shape == (3, 3) and np.all(np.diff(c.ravel()) > 0)
    back = t.pressure_from_capacitance(c)
    np.testing.assert_allclose(back.ravel(), PRESSURES, rtol=1e-9, atol=1e-6)


def test_capacitance_inverse_refuses_out_of_range():
    t = taxel(fringe=True)
    below = 0.99 * t.rest_capacitance
    with pytest.raises(InputError, match="below the rest"):
        t.pressure_from_capacitance(below)
    assert t.pressure_from_capacitance(below, clip=True) == 0.0
    with pytest.raises(InputError, match="limit"):
        t.pressure_from_capacitance(t.limit_capacitance, clip=True)


def test_rc_timer_quantization_step_and_error():
    timer = RcTimer(resistance=1e6, clock_hz=100e6, threshold_ratio=0.5)
    step = 1.0 / (100e6 * 1e6 * math.log(2.0))
    np.testing.assert_allclose(timer.capacitance_step, step, rtol=1e-14)
    c = np.linspace(1e-12, 1e-9, 200_001)
    reading = timer.to_counts(c)
    assert not reading.saturated.any()
    np.testing.assert_array_equal(reading.counts, np.floor(1e6 * c * math.log(2.0) * 100e6))
    err = timer.capacitance_from_counts(reading.counts) - c
    assert np.max(np.abs(err)) <= step / 2 * (1 + 1e-9)
    np.testing.assert_allclose(np.std(err), step / math.sqrt(12), rtol=0.02)
    assert reading.counts[0] == 69 and reading.counts[-1] == 69314  # 1 pF .. 1 nF


def test_rc_timer_noise_std_matches_jitter():
    rng = np.random.default_rng(7)
    timer = RcTimer(jitter_rms=200e-9, stray_capacitance=5e-12)  # 20 counts rms
    assert timer.count_noise_rms == pytest.approx(20.0)
    counts = timer.to_counts(np.full(20_000, 100e-12), rng).counts
    np.testing.assert_allclose(np.std(counts), math.sqrt(20.0**2 + 1 / 12), rtol=0.03)
    c_mean = np.mean(timer.capacitance_from_counts(counts))
    np.testing.assert_allclose(c_mean, 100e-12, rtol=2e-3)
    with pytest.raises(InputError, match="rng"):
        timer.to_counts(1e-12)


def test_rc_timer_saturates_and_flags():
    timer = RcTimer(counter_bits=8)
    reading = timer.to_counts([1e-12, 1e-9])
    np.testing.assert_array_equal(reading.saturated, [False, True])
    assert reading.counts[1] == 255
    assert not reading.counts.flags.writeable


def test_capacitive_chain_counts_to_pressure():
    chain = CapacitiveChain(taxel(fringe=True), RcTimer(stray_capacitance=2e-12))
    p = np.linspace(0.0, 2e5, 41)
    reading = chain.measure(p)
    back = chain.pressure_from_counts(reading.counts)
    # one count is ΔC; dp = ΔC/(dC/dp) with dC/dp bounded below by its value at p = 0
    dcdp0 = (chain.taxel.capacitance(1.0) - chain.taxel.rest_capacitance) / 1.0
    assert np.all(np.abs(back - p) <= chain.timer.capacitance_step / dcdp0)
    assert np.all(reading.counts[1:] >= reading.counts[:-1])


# --- piezoresistive taxel --------------------------------------------------------------------


def test_fsr_power_law_and_no_load_resistance():
    fsr = ForceSensingResistor(r0=10e3, f0=1.0, exponent=0.9, r_off=10e6)
    f = np.array([0.0, 0.1, 1.0, 5.0, 20.0])
    want = 1.0 / (1 / 10e6 + (f / 1.0) ** 0.9 / 10e3)
    np.testing.assert_allclose(fsr.resistance(f), want, rtol=1e-14)
    assert fsr.resistance(0.0) == pytest.approx(10e6, rel=1e-14)
    assert np.all(np.diff(fsr.resistance(f)) < 0)
    np.testing.assert_allclose(fsr.force_from_resistance(fsr.resistance(f)), f, rtol=1e-11)
    with pytest.raises(InputError, match="no-load"):
        fsr.force_from_resistance(2e7)
    assert fsr.force_from_resistance([2e7, np.inf], clip=True).tolist() == [0.0, 0.0]


def test_divider_adc_quantization_and_inverse():
    chain = PiezoresistiveChain(load_resistance=10e3, supply=3.3, bits=12)
    f = np.linspace(0.0, 20.0, 2001)
    r = chain.fsr.resistance(f)
    v = chain.voltage(f)
    np.testing.assert_allclose(v, 3.3 * 10e3 / (10e3 + r), rtol=1e-14)
    assert chain.lsb == 3.3 / 4096
    reading = chain.measure(f)
    np.testing.assert_array_equal(reading.counts, np.round(v / chain.lsb))
    assert np.max(np.abs(chain.volts_from_counts(reading.counts) - v)) <= chain.lsb / 2 + 1e-15
    back = chain.force_from_counts(reading.counts)
    dvdf = np.gradient(v, f)
    inside = f > 0.5
    assert np.all(np.abs(back - f)[inside] <= 0.6 * chain.lsb / dvdf[inside])


def test_divider_noise_std_matches_formula():
    chain = PiezoresistiveChain(noise_rms=5e-3)
    counts = chain.measure(np.full(20_000, 2.0), np.random.default_rng(3)).counts
    lsb = chain.lsb
    want = math.sqrt((5e-3 / lsb) ** 2 + 1 / 12)
    np.testing.assert_allclose(np.std(counts), want, rtol=0.03)
    with pytest.raises(InputError, match="rng"):
        chain.measure(1.0)


def test_hysteresis_loading_and_unloading_branches_differ():
    h = 0.1
    fsr = ForceSensingResistor(hysteresis=h)
    up = np.linspace(0.0, 10.0, 101)
    stream = np.concatenate([up, up[::-1][1:]])
    f_eff = fsr.effective_force(stream)
    np.testing.assert_allclose(f_eff[:101], (1 - h) * up, rtol=1e-14)
    down = f_eff[101:]
    # unloading holds at (1 − h)·10 N until (1 + h)·F falls below it, then follows (1 + h)·F
    want_down = np.minimum((1 - h) * 10.0, (1 + h) * up[::-1][1:])
    np.testing.assert_allclose(down, want_down, rtol=1e-14)
    r = fsr.resistance_history(stream)
    at_5n_up, at_5n_down = r[50], r[150]
    assert at_5n_down < at_5n_up  # more conductance on the way down
    assert r[-1] == pytest.approx(fsr.r_off)  # back to no load
    np.testing.assert_array_equal(ForceSensingResistor().effective_force(stream), stream)


def test_creep_grows_conductance_with_load_time():
    fsr = ForceSensingResistor(creep_rate=0.05, creep_time=2.0)
    t = np.linspace(0.0, 100.0, 101)
    force = np.full(101, 5.0)
    r = fsr.resistance_history(force, t)
    assert np.all(np.diff(r) < 0)
    branch = 1 / r - 1 / fsr.r_off
    np.testing.assert_allclose(branch / branch[0], 1 + 0.05 * np.log1p(t / 2.0), rtol=1e-12)
    force[50] = 0.0  # unloading restarts the creep clock
    factor = fsr.creep_factor(force, t)
    assert factor[50] == factor[51] == 1.0  # a new episode starts at its first loaded sample
    assert factor[52] == pytest.approx(1 + 0.05 * np.log1p(1 / 2.0), rel=1e-12)
    with pytest.raises(InputError, match="time"):
        fsr.resistance_history(force)
    with pytest.raises(InputError, match="increasing"):
        fsr.creep_factor(force, t[::-1])


# --- calibration -----------------------------------------------------------------------------

LEVELS = np.array([0.0, 1e3, 2e3, 4e3, 6e3, 8e3, 1e4, 1.3e4, 1.6e4, 2e4])
OFFSETS = np.array([100.0, 250.0, -30.0, 0.0, 512.0])
SCALES = np.array([0.05, 0.08, 0.03, 0.06, 0.1])  # counts per Pa at zero load


def synthetic(loads: np.ndarray, saturation: float = 3e4) -> np.ndarray:
    """Readings of 5 taxels: offset + scale·L/(1 + L/L_s), a saturating monotone response."""
    h = loads / (1 + loads / saturation)
    return OFFSETS + SCALES * h[:, None]


def test_calibration_recovers_offset_gain_and_curve():
    lin = fit_taxel_calibration(synthetic(LEVELS, saturation=np.inf), LEVELS)
    np.testing.assert_allclose(lin.offset, OFFSETS, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lin.gain, 1 / SCALES, rtol=1e-12)
    np.testing.assert_allclose(lin.residual_rms, 0.0, atol=1e-8)

    cal = fit_taxel_calibration(synthetic(LEVELS), LEVELS)
    np.testing.assert_allclose(cal.offset, OFFSETS, atol=1e-12)
    np.testing.assert_allclose(cal.apply(synthetic(LEVELS)), np.tile(LEVELS, (5, 1)).T, atol=1e-7)
    held_out = np.linspace(0.0, 2e4, 77)
    np.testing.assert_allclose(
        cal.apply(synthetic(held_out)), np.tile(held_out, (5, 1)).T, atol=20.0
    )  # PCHIP between 10 levels: within 0.1 % of the 20 kPa full scale
    # the linear part alone misses the nonlinearity: the curve is needed
    assert np.max(np.abs(cal.apply_linear(synthetic(held_out)) - held_out[:, None])) > 300.0
    # one frame (n,) and beyond-range readings (linear extrapolation, monotone)
    assert cal.apply(synthetic(np.array([5e3]))[0]).shape == (5,)
    beyond = cal.apply(synthetic(np.array([2e4, 2.2e4, 2.4e4])))
    assert np.all(np.diff(beyond, axis=0) > 0)


def test_calibration_with_noise_and_repeated_frames():
    rng = np.random.default_rng(11)
    loads = np.repeat(LEVELS, 20)
    readings = synthetic(loads) + rng.normal(0.0, 0.5, (loads.size, 5))
    cal = fit_taxel_calibration(readings, loads)
    np.testing.assert_allclose(cal.offset, OFFSETS, atol=4 * 0.5 / math.sqrt(20))
    err = cal.apply(synthetic(LEVELS)) - LEVELS[:, None]
    assert np.max(np.abs(err)) < 4 * 0.5 / math.sqrt(20) / SCALES.min() * 2


def test_calibration_decreasing_reading_and_per_taxel_loads():
    loads = np.stack([LEVELS, 0.5 * LEVELS], axis=1)
    readings = 1000.0 - 0.02 * loads  # falls with load
    cal = fit_taxel_calibration(readings, loads, load_unit="N")
    np.testing.assert_allclose(cal.gain, -50.0, rtol=1e-12)
    np.testing.assert_allclose(cal.apply(readings), loads, atol=1e-9)


def test_non_monotonic_calibration_curve_is_refused():
    readings = synthetic(LEVELS)
    readings[6, 3] = readings[4, 3]  # taxel 3 goes back down at 1e4 Pa
    with pytest.raises(InputError, match="taxel 3 is not monotonic") as info:
        fit_taxel_calibration(readings, LEVELS)
    assert info.value.field == "readings"
    flat = synthetic(LEVELS)
    flat[2, 0] = flat[1, 0]
    with pytest.raises(InputError, match="not monotonic"):
        fit_taxel_calibration(flat, LEVELS)


def test_tare_moves_offset_and_keeps_curve():
    cal = fit_taxel_calibration(synthetic(LEVELS), LEVELS)
    drift = np.array([3.0, -2.0, 0.5, 0.0, 10.0])
    rng = np.random.default_rng(5)
    unloaded = OFFSETS + drift + rng.normal(0.0, 0.1, (200, 5))
    tared = cal.tared(unloaded)
    np.testing.assert_allclose(tared.offset, OFFSETS + drift, atol=0.05)
    loads = np.array([0.0, 5e3, 1.5e4])
    np.testing.assert_allclose(
        tared.apply(synthetic(loads) + tared.offset - OFFSETS),
        cal.apply(synthetic(loads)),
        rtol=1e-12,
        atol=1e-9,
    )
    with pytest.raises(ShapeError):
        cal.tared(np.zeros((4, 3)))


def test_calibration_save_load_round_trip(tmp_path):
    cal = fit_taxel_calibration(synthetic(LEVELS), LEVELS)
    path = cal.save(tmp_path / "sub" / "taxels.json")
    back = TaxelCalibration.load(path)
    probe = synthetic(np.linspace(0, 2.1e4, 9))
    np.testing.assert_array_equal(back.apply(probe), cal.apply(probe))
    assert back.load_unit == "Pa" and not back.offset.flags.writeable
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(CalibrationFileError):
        TaxelCalibration.load(tmp_path / "bad.json")
    with pytest.raises(CalibrationFileError):
        TaxelCalibration.load(tmp_path / "missing.json")


def test_calibration_bad_inputs():
    with pytest.raises(InputError, match="zero load"):
        fit_taxel_calibration(synthetic(LEVELS[1:]), LEVELS[1:])
    with pytest.raises(ShapeError):
        fit_taxel_calibration(synthetic(LEVELS), LEVELS[:-1])
    with pytest.raises(InputError, match="non-negative"):
        fit_taxel_calibration(synthetic(LEVELS), LEVELS - 1.0)
    bad = synthetic(LEVELS)
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError):
        fit_taxel_calibration(bad, LEVELS)
    cal = fit_taxel_calibration(synthetic(LEVELS), LEVELS)
    with pytest.raises(ShapeError, match="5 columns"):
        cal.apply(np.zeros((3, 4)))


# --- dead and stuck taxels -------------------------------------------------------------------


def test_dead_taxel_detection():
    rng = np.random.default_rng(1)
    unloaded = 100.0 + rng.normal(0.0, 1.0, (50, 6))
    loaded = 100.0 + rng.normal(0.0, 1.0, (50, 6)) + np.array([40, 35, 0, 50, 0, 45])
    unloaded[:, 2] = loaded[:, 2] = 7.0  # no signal at all
    faults = find_dead_taxels(unloaded, loaded, min_response=10.0)
    np.testing.assert_array_equal(faults.mask, [False, False, True, False, True, False])
    assert faults.indices == (2, 4)
    assert "zero variance" in faults.reasons[2]
    assert "no response under load" in faults.reasons[4]
    assert faults.reasons[0] == ""


def test_stuck_taxel_detection():
    rng = np.random.default_rng(2)
    frames = np.clip(2000.0 + rng.normal(0.0, 30.0, (200, 5)), 0, 4095).round()
    frames[:, 1] = 1234.0  # constant
    frames[:, 3] = 4095.0  # pinned at the top code
    frames[:190, 4] = 0.0  # mostly at the bottom rail
    faults = find_stuck_taxels(frames, saturation=(0, 4095))
    np.testing.assert_array_equal(faults.mask, [False, True, False, True, True])
    assert "constant" in faults.reasons[1]
    assert "high rail" in faults.reasons[3]
    assert "low rail" in faults.reasons[4]
    loose = find_stuck_taxels(frames, saturation=(0, 4095), saturated_fraction=1.0)
    assert loose.indices == (1, 3)
    with pytest.raises(ShapeError):
        find_stuck_taxels(frames[:1])


# --- bad inputs ------------------------------------------------------------------------------


def test_bad_physics_inputs():
    t = taxel()
    with pytest.raises(NonFiniteError):
        t.capacitance([1.0, np.nan])
    with pytest.raises(InputError, match="non-negative"):
        t.capacitance(-1.0)
    with pytest.raises(GeometryError):
        CapacitiveTaxel(-1e-3, B, D0, E)
    with pytest.raises(GeometryError):
        CapacitiveTaxel(A, B, D0, E, strain_limit=1.0)
    with pytest.raises(GeometryError, match="fringe"):
        CapacitiveTaxel(A, B, 5e-3, E, fringe=True)
    with pytest.raises(GeometryError):
        RcTimer(threshold_ratio=1.5)
    with pytest.raises(InputError):
        RcTimer(counter_bits=2.5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="integers"):
        RcTimer().capacitance_from_counts([1.5])
    with pytest.raises(InputError, match="non-negative"):
        ForceSensingResistor().resistance([-0.1])
    with pytest.raises(GeometryError):
        ForceSensingResistor(hysteresis=1.0)
    with pytest.raises(ShapeError):
        ForceSensingResistor(creep_rate=0.1).creep_factor(np.ones(5), np.arange(4.0))
    with pytest.raises(InputError):
        CapacitiveChain(t, "timer")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="integers"):
        PiezoresistiveChain().force_from_counts([4096])
