"""Atomic writes: whole or nothing, and the permissions an ordinary write would give."""

import os
import stat

import pytest

from forcesense._atomic import atomic_write_bytes, atomic_write_text


def test_new_file_gets_the_umask_mode_and_a_replaced_file_keeps_its_mode(tmp_path):
    old = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "a.txt", "one")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644  # not mkstemp's 0o600
        with open(tmp_path / "plain.txt", "w") as fh:  # what open() gives, for comparison
            fh.write("x")
        assert stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == 0o644
        os.chmod(p, 0o640)
        atomic_write_text(p, "two")
        assert p.read_text() == "two" and stat.S_IMODE(p.stat().st_mode) == 0o640
    finally:
        os.umask(old)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    p = atomic_write_bytes(tmp_path / "b.bin", b"old")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(p, b"new")
    assert p.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["b.bin"]
