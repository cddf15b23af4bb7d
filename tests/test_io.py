"""Tests of ffspace._io: atomic writes and the temporaries that killed runs leave."""

from __future__ import annotations

import os
import time

from ffspace._io import atomic_write_text, clean_stale_temporaries
from ffspace.space.results import atomic_output_dir


def _age(path, seconds=3600.0):
    past = time.time() - seconds
    os.utime(path, (past, past))


def test_stale_results_temporaries_are_removed_with_a_message(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "solution.json").write_text("{}")
    stale = [tmp_path / ".run.abc123_x.tmp", tmp_path / ".run.p999999999-k2j3.tmp", tmp_path / ".run.zz9.old"]
    for folder in stale:
        folder.mkdir()
        (folder / "trajectory.csv").write_text("t\n0\n")
        _age(folder)
    with atomic_output_dir(out) as tmp:
        (tmp / "solution.json").write_text('{"new": 1}')
    assert not any(p.exists() for p in stale)
    err = capsys.readouterr().err
    assert all(str(p) in err for p in stale) and "interrupted earlier run" in err
    assert (out / "solution.json").read_text() == '{"new": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_temporaries_of_live_runs_and_other_names_are_kept(tmp_path):
    target = tmp_path / "run"
    live = tmp_path / f".run.p{os.getppid()}-abc.tmp"  # our parent is alive
    other = tmp_path / ".other.abc.tmp"
    fresh = tmp_path / ".run.fresh1.tmp"  # newer than this process
    for folder in (live, other, fresh):
        folder.mkdir()
    _age(live)
    _age(other)
    assert clean_stale_temporaries(target, quiet=True) == []
    assert live.exists() and other.exists() and fresh.exists()


def test_stale_file_temporaries_are_removed_by_the_next_write(tmp_path, capsys):
    target = tmp_path / "s.urdf"
    stale = tmp_path / ".s.urdf.q1w2e3.tmp.urdf"
    stale.write_text("<robot")
    _age(stale)
    atomic_write_text(target, lambda s: s.write("<robot/>"))
    assert not stale.exists() and target.read_text() == "<robot/>"
    assert str(stale) in capsys.readouterr().err
