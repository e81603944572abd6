"""read_npz: large archives are read one thread per member, with the same arrays and errors."""

import pathlib

import numpy as np
import pytest

from forcesense import _filecheck
from forcesense._filecheck import read_npz
from forcesense.errors import InputError


def _error(msg: str) -> InputError:
    return InputError(msg)


@pytest.fixture(params=[False, True], ids=["serial", "threads"])
def parallel(request, monkeypatch):
    monkeypatch.setattr(_filecheck, "_PARALLEL_BYTES", 0 if request.param else 2**62)
    return request.param


def test_every_array_comes_back_as_saved(tmp_path, parallel):
    rng = np.random.default_rng(0)
    arrays = {"t": np.arange(5000) * 1e-3, "q": rng.normal(size=(5000, 7)),
              "n": np.arange(12, dtype=np.int32), "s": np.array("text")}  # fmt: skip
    p = tmp_path / "a.npz"
    np.savez_compressed(p, **arrays)
    got = read_npz(p, _error)
    assert list(got) == list(arrays)
    for k, v in arrays.items():
        np.testing.assert_array_equal(got[k], v)
        assert got[k].dtype == v.dtype


def test_a_corrupt_member_is_refused(tmp_path, parallel):
    p = tmp_path / "c.npz"
    rng = np.random.default_rng(1)
    np.savez_compressed(p, a=rng.normal(size=20000), b=rng.normal(size=20000))
    data = bytearray(p.read_bytes())
    mid = len(data) // 4  # inside the first member's compressed stream
    data[mid : mid + 64] = bytes(64)
    p.write_bytes(bytes(data))
    with pytest.raises(InputError, match="corrupt"):
        read_npz(p, _error)


class _Evil:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.path),))


def test_a_pickled_member_is_refused_unread(tmp_path, parallel):
    sentinel = tmp_path / "pwned"
    payload = np.empty(1, dtype=object)
    payload[0] = _Evil(str(sentinel))
    p = tmp_path / "e.npz"
    np.savez(p, a=np.zeros(3), b=payload)
    with pytest.raises(InputError, match="pickled"):
        read_npz(p, _error)
    assert not sentinel.exists()
