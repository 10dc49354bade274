"""Calibration files are replaced whole: a reader never sees half a file, and a write that
fails leaves the file it was replacing as it was (the cache is shared by every process)."""

from __future__ import annotations

import numpy as np
import pytest

from trrg_bt.sensors.calibration import store
from trrg_bt.sensors.calibration.directory import SETTINGS_FILE, write_settings
from trrg_bt.sensors.calibration.store import FileFormat, load_json, load_npz, save_json, save_npz

FORM = FileFormat("test table", 3, ("table",))


class _Unwritable:
    """An object whose pickling fails, so that the archive's write stops part way."""

    def __reduce__(self):
        raise RuntimeError("cannot be written")


def test_an_npz_round_trips(tmp_path):
    path = save_npz(tmp_path / "t.npz", FORM, {"table": np.arange(4.0)})
    assert np.array_equal(load_npz(path, FORM)["table"], np.arange(4.0))
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]


def test_a_failed_npz_write_leaves_the_old_file_whole_and_nothing_beside_it(tmp_path):
    path = save_npz(tmp_path / "t.npz", FORM, {"table": np.arange(4.0)})
    big = np.zeros(200_000)  # written before the failing entry, so the failure is part way
    with pytest.raises(RuntimeError, match="cannot be written"):
        save_npz(path, FORM, {"table": big, "z": np.array([_Unwritable()], dtype=object)})
    assert np.array_equal(load_npz(path, FORM)["table"], np.arange(4.0))
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]


def test_a_failed_json_write_leaves_the_old_file_whole(tmp_path):
    path = save_json(tmp_path / "t.json", FORM, {"table": [1, 2]})
    with pytest.raises(TypeError):
        save_json(path, FORM, {"table": object()})
    assert load_json(path, FORM)["table"] == [1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]


def test_the_settings_file_is_replaced_whole_too(tmp_path, monkeypatch):
    """A settings write that fails once the new text is out (here: at the rename) leaves
    the old file and nothing beside it."""
    write_settings(tmp_path, 8.0)
    old_text = (tmp_path / SETTINGS_FILE).read_text()

    def failing_replace(source, target):
        raise OSError("disk full")

    monkeypatch.setattr(store.os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        write_settings(tmp_path, 4.0)
    assert (tmp_path / SETTINGS_FILE).read_text() == old_text
    assert [p.name for p in tmp_path.iterdir()] == [SETTINGS_FILE]
