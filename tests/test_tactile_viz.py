"""The tactile PNG: a real PNG of the frames and contacts; the example script writes one."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from forcesense.errors import InputError
from forcesense.tactile.array import ArrayProcessor, TaxelArray
from forcesense.tactile.slip import SlipDetector
from forcesense.viz.tactile import write_tactile_png

PNG = b"\x89PNG\r\n\x1a\n"


def two_contacts(n=60):
    array = TaxelArray.grid(16, 16, 0.002)
    proc = ArrayProcessor(array, threshold=500.0)
    xy = array.positions[:, :2]
    out = []
    for k in range(n):
        p = np.zeros(array.n)
        for c in ((-0.008, -0.004 + 1e-4 * k), (0.007, 0.005)):
            r2 = np.sum((xy - np.array(c)) ** 2, axis=1) / 0.003**2
            p += 3e4 * np.sqrt(np.clip(1 - r2, 0, None))
        out.append(proc.process(p, t=1e-3 * k))
    return array, out


def test_the_png_is_written_whole(tmp_path):
    array, results = two_contacts()
    assert results[10].n_contacts == 2
    states = SlipDetector().run(results)
    path = write_tactile_png(tmp_path / "deep" / "t.png", array, results, states=states,
                             true_slip=np.zeros(len(results)), panels=[0, 59],
                             true_points=np.full((len(results), 3), np.nan))  # fmt: skip
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000
    assert not list(path.parent.glob("*.tmp*"))


def test_bad_inputs(tmp_path):
    array, results = two_contacts(5)
    with pytest.raises(InputError, match="no frames"):
        write_tactile_png(tmp_path / "a.png", array, [])
    with pytest.raises(InputError, match="panels"):
        write_tactile_png(tmp_path / "a.png", array, results, panels=[7])
    with pytest.raises(InputError, match="true_slip"):
        write_tactile_png(tmp_path / "a.png", array, results, true_slip=[0, 1])
    curved = TaxelArray.from_points(array.positions, array.normals, array.areas)
    with pytest.raises(InputError, match="grid"):
        write_tactile_png(tmp_path / "a.png", curved, results)
    assert not (tmp_path / "a.png").exists()


def test_the_example_script(tmp_path):
    pytest.importorskip("mujoco")
    path = Path(__file__).resolve().parents[1] / "examples" / "tactile_frames.py"
    spec = importlib.util.spec_from_file_location("tactile_frames", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(str(tmp_path / "frames.png"))
    assert (tmp_path / "frames.png").read_bytes()[:8] == PNG
