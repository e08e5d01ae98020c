"""Files written whole or not at all, and the full-disk rule (pure: no bus)."""

import os

import pytest

from evomas.bus import files


def test_a_write_that_fails_leaves_neither_half_a_file_nor_its_temporary(tmp_path, monkeypatch):
    target = tmp_path / "result.json"
    target.write_text("old")

    def no_space(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", no_space)
    with pytest.raises(OSError):
        files.write_atomic(target, "new")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_a_disk_is_full_below_the_floor_and_the_folder_need_not_exist_yet(tmp_path, monkeypatch):
    assert files.disk_full(tmp_path / "not" / "yet") is None  # this machine's /tmp has room
    monkeypatch.setattr(files, "MIN_FREE_BYTES", 1 << 62)
    line = files.disk_full(tmp_path / "not" / "yet")
    assert line.startswith(f"the disk of {tmp_path} is full (") and "\n" not in line
