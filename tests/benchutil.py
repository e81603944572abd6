"""Helpers for the tests that run benchmarks in quick mode."""

import json
import math
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def run_quick(name, *extra):
    """Run a benchmark with --quick --json --seed 1 (plus ``extra`` arguments); its JSON."""
    proc = subprocess.run(
        [
            sys.executable,
            "-W",
            "error::RuntimeWarning",
            str(BENCH / name),
            "--quick",
            "--json",
            "--seed",
            "1",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def numbers(obj):
    """All numbers (not booleans) in a JSON value."""
    if isinstance(obj, bool):
        return []
    if isinstance(obj, int | float):
        return [obj]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in numbers(v)]
    return []


def check_finite(out):
    nums = numbers(out)
    assert nums
    assert all(math.isfinite(x) for x in nums)


def check_table(rows, names, figure, compiled, compiled_only):
    """A speed benchmark's table: exactly ``names``; every row's ``figure`` and x_floor > 0;
    a row is None only without the compiled core and only if it is in ``compiled_only``."""
    assert set(rows) == set(names)
    for name, row in rows.items():
        if row is None:
            assert not compiled and name in compiled_only
            continue
        assert row[figure] > 0.0 and row["x_floor"] > 0.0
