"""The one delimiter rule (forcesense.io.delimited) through both CSV readers: tables and logs."""

import numpy as np
import pytest

from forcesense.io import read_table
from forcesense.io.delimited import BLANKS, sniff_delimiter, split_fields
from forcesense.io.logs import LogMapping, StreamSpec, load_log

T = np.arange(20) * 0.01  # 100 Hz: a plausible log rate
A = np.sin(T)
B = np.cos(T)


def _write(path, delimiter, header=("t", "a", "b")):
    lines = [delimiter.join(header)]
    lines += [delimiter.join(f"{x:.6f}" for x in row) for row in zip(T, A, B, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _log(path):
    spec = StreamSpec("q", path.name, "q", time_column="t", columns=("a", "b"), delimiter="auto")
    return load_log(path, LogMapping((spec,), reference="q", joint_names=("j1", "j2")))["q"]


@pytest.mark.parametrize(
    ("delimiter", "name"),
    [(",", "comma"), (";", "semicolon"), ("\t", "tab"), (" ", "space"), ("   ", "blanks")],
)
def test_both_readers_read_the_same_file_the_same_way(tmp_path, delimiter, name):
    path = _write(tmp_path / f"{name}.csv", delimiter)
    table = read_table(path)
    assert list(table) == ["t", "a", "b"]
    np.testing.assert_allclose(table["a"], A, atol=1e-6)
    stream = _log(path)
    np.testing.assert_allclose(stream.t_file, T, atol=1e-6)
    np.testing.assert_allclose(stream.values, np.column_stack([A, B]), atol=1e-6)
    assert stream.report["columns"] == ["a", "b"]


def test_the_rule():
    assert sniff_delimiter("a,b,c") == ","
    assert sniff_delimiter("a;b;c") == ";"
    assert sniff_delimiter("a\tb") == "\t"
    assert sniff_delimiter("a  b   c") == BLANKS
    assert sniff_delimiter("a;b,c") == ","  # a tie: , before ; before tab
    assert sniff_delimiter("t;x,y;z") == ";"  # the most frequent
    # several candidates: the one under which the next line has as many fields
    assert sniff_delimiter("a,b;c;d", ["1,2"]) == ","
    assert sniff_delimiter("a,b;c;d", ["1;2;3"]) == ";"
    # delimiters inside double quotes do not count, and quoted fields stay whole
    assert sniff_delimiter('"x;y;z",w') == ","
    assert split_fields('"Fx, N", "Fy, N",Fz', ",") == ["Fx, N", "Fy, N", "Fz"]
    # a one-column file whose header holds a space: one field per line
    assert sniff_delimiter("my column", ["1.0", "2.0"]) == ","
    assert sniff_delimiter("my column", ["1.0 2.0"]) == BLANKS
    assert sniff_delimiter("1.0 2.0") == BLANKS  # a single line of numbers


def test_quoted_names_and_a_one_column_table(tmp_path):
    path = tmp_path / "quoted.csv"
    path.write_text('"force, x [N]";"t"\n1.5;0\n2.5;1\n')
    table = read_table(path)
    assert list(table) == ["force, x [N]", "t"]
    np.testing.assert_array_equal(table["force, x [N]"], [1.5, 2.5])
    path.write_text("force x\n1.5\n2.5\n")
    table = read_table(path)
    assert list(table) == ["force x"]
    np.testing.assert_array_equal(table["force x"], [1.5, 2.5])
    path.write_text("a,b;c;d\n1,2\n")  # a header name that holds semicolons
    assert list(read_table(path)) == ["a", "b;c;d"]
