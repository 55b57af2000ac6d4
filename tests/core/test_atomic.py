"""Atomic writes: a reader or a crash sees the old file or the new one, never half of one."""

from __future__ import annotations

import os

import pytest

import uavfleet.core.atomic as atomic
from uavfleet.core.atomic import atomic_write_bytes, atomic_write_text


def test_writes_replace_and_keep_the_mode(tmp_path):
    path = tmp_path / "card.json"
    atomic_write_text(path, "first\n")
    os.chmod(path, 0o640)
    assert atomic_write_text(path, "second é\n") == path
    assert path.read_text(encoding="utf-8") == "second é\n"
    assert path.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["card.json"]


def test_a_new_file_gets_the_umask_mode(tmp_path):
    umask = os.umask(0o027)
    try:
        atomic_write_bytes(tmp_path / "new", b"x")
    finally:
        os.umask(umask)
    assert (tmp_path / "new").stat().st_mode & 0o777 == 0o640


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "results.jsonl"
    path.write_bytes(b"old rows\n")

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", crash)
    with pytest.raises(OSError, match="No space"):
        atomic_write_bytes(path, b"new rows\n")
    assert path.read_bytes() == b"old rows\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.jsonl"]
