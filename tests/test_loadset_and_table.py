import numpy as np
import pytest

from forcesense.errors import InputError, LinearRangeError, NonFiniteError, ShapeError
from forcesense.ftsensor.adc import SignalChain
from forcesense.ftsensor.loadset import random_loads, simulate_loadset
from forcesense.ftsensor.structures import CrossBeamSensor, ForceSensor3
from forcesense.io.table import read_table, select_columns, write_table


def test_random_loads_stay_in_the_linear_region():
    s = CrossBeamSensor.default()
    w = random_loads(s, 200, np.random.default_rng(0), max_utilization=0.9)
    util = s.utilization(w)
    assert np.all(util <= 0.9 + 1e-12)
    assert np.sum(np.isclose(util, 0.9)) >= 50  # the single-axis loads reach the limit
    # every axis is loaded both ways
    assert np.all(w.max(axis=0) > 0.5 * s.rated_load())
    assert np.all(w.min(axis=0) < -0.5 * s.rated_load())


def test_simulated_signals_are_strain_plus_noise():
    s = ForceSensor3.default()
    rng = np.random.default_rng(1)
    w = random_loads(s, 4000, rng)
    offsets = rng.normal(size=s.n_gauges) * 20e-6
    ls = simulate_loadset(s, w, rng, strain_noise_rms=1e-6, gauge_offsets=offsets)
    err = ls.signals - (s.strains(w) + offsets) * 1e6
    assert abs(err.std() - 1.0) < 0.05  # 1 µε noise; quantization adds ~0.04 µε rms
    assert abs(err.mean()) < 0.05
    assert ls.groups[0] == 0 and ls.groups[-1] == (4000 - 1) // 6
    cols = ls.columns()
    assert list(cols)[:2] == ["s0", "s1"] and "Fz" in cols and "group" in cols


def test_overload_and_clipping_are_flagged_not_converted():
    s = CrossBeamSensor.default()
    rng = np.random.default_rng(2)
    over = np.zeros((1, 6))
    over[0, 2] = 1.05 * s.rated_load()[2]
    with pytest.raises(LinearRangeError):
        simulate_loadset(s, over, rng)
    small = SignalChain.for_strain_range(1e-4, configuration="quarter", strain_noise_rms=0.0)
    load = np.zeros((1, 6))
    load[0, 2] = 0.5 * s.rated_load()[2]
    with pytest.raises(InputError, match="clipped"):
        simulate_loadset(s, load, rng, chain=small)


def test_table_round_trip_and_errors(tmp_path):
    path = write_table(
        tmp_path / "t.csv", {"a": np.arange(3.0), "b": [0.5, 1e-9, -2.0]}, comment="hello"
    )
    t = read_table(path)
    np.testing.assert_array_equal(t["a"], [0, 1, 2])
    np.testing.assert_array_equal(t["b"], [0.5, 1e-9, -2.0])
    assert select_columns(t, ["b", "a"], "x").shape == (3, 2)
    with pytest.raises(InputError, match="not found; the file has a, b"):
        select_columns(t, ["c"], "gauge")
    (tmp_path / "ragged.csv").write_text("a,b\n1,2\n3\n")
    with pytest.raises(ShapeError, match="line 3"):
        read_table(tmp_path / "ragged.csv")
    (tmp_path / "text.csv").write_text("a,b\n1,x\n")
    with pytest.raises(InputError, match="'x' is not a number"):
        read_table(tmp_path / "text.csv")
    (tmp_path / "inf.csv").write_text("a,b\n1,inf\n")
    with pytest.raises(NonFiniteError, match="column 'b'"):
        read_table(tmp_path / "inf.csv")
    (tmp_path / "dup.csv").write_text("a,a\n1,2\n")
    with pytest.raises(InputError, match="duplicate"):
        read_table(tmp_path / "dup.csv")
    (tmp_path / "semi.csv").write_text("a;b\n1;2\n")
    assert read_table(tmp_path / "semi.csv")["b"][0] == 2.0
    with pytest.raises(ShapeError):
        write_table(tmp_path / "bad.csv", {"a": [1, 2], "b": [1]})
    assert not (tmp_path / "bad.csv").exists()


def test_read_table_allows_nan_only_when_asked(tmp_path):
    from forcesense.errors import NonFiniteError
    from forcesense.io.table import read_table

    p = tmp_path / "t.csv"
    p.write_text("a,b\n1,nan\n2,3\n")
    with pytest.raises(NonFiniteError, match="line 2"):
        read_table(p)
    got = read_table(p, allow_nan=True)
    assert np.isnan(got["b"][0]) and got["b"][1] == 3.0
    p.write_text("a,b\n1,inf\n")
    with pytest.raises(NonFiniteError):
        read_table(p, allow_nan=True)
