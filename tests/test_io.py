"""Tests of ffspace._io: atomic results directories and JSON output."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ffspace.errors import FFSpaceError
from ffspace._io import atomic_output_dir, json_safe, write_json


def test_new_dir_appears_only_at_the_end(tmp_path):
    out = tmp_path / "a" / "out"
    with atomic_output_dir(out) as tmp:
        (tmp / "x.txt").write_text("1")
        assert not out.exists() and tmp.parent == out.parent
    assert (out / "x.txt").read_text() == "1"
    assert [p.name for p in out.parent.iterdir()] == ["out"]


def test_existing_dir_is_replaced_as_a_whole(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with atomic_output_dir(out) as tmp:
        (tmp / "new.txt").write_text("new")
    assert [p.name for p in out.iterdir()] == ["new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_failure_leaves_the_old_dir_and_no_temporary(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_dir(out) as tmp:
            (tmp / "half.txt").write_text("half")
            raise KeyboardInterrupt
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_file_in_the_way(tmp_path):
    (tmp_path / "out").write_text("file")
    with pytest.raises(FFSpaceError, match="not a directory"):
        with atomic_output_dir(tmp_path / "out"):
            pass


def test_json_safe(tmp_path):
    data = {"a": np.float64(1.5), "b": np.arange(3), "c": math.inf, "d": np.bool_(True), "e": (np.int64(2),)}
    path = write_json(tmp_path / "x.json", data)
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": True, "e": [2]}
    assert json_safe(float("nan")) is None
