"""yourdfpy's verdict on a URDF kept on disk (ffspace.model.urdf.yourdfpy_verdict_cached)."""

from __future__ import annotations

import pytest

import ffspace.model.urdf as urdf
from conftest import PAPER_URDF, REPO_DIR


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FFSPACE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "yourdfpy"


def _no_yourdfpy(path):
    raise AssertionError("yourdfpy was asked again although its verdict is on disk")


def test_the_verdict_is_kept_and_read_back_without_yourdfpy(cache, tmp_path, monkeypatch):
    robot = tmp_path / "robot.urdf"
    robot.write_bytes(PAPER_URDF.read_bytes())
    assert urdf.yourdfpy_verdict_cached(robot) == (False, None)
    assert urdf.yourdfpy_problem(robot) is None  # yourdfpy loads it
    assert len(list(cache.iterdir())) == 1
    assert urdf.yourdfpy_verdict_cached(robot) == (True, None)
    monkeypatch.setattr(urdf, "_load_yourdfpy", _no_yourdfpy)
    assert urdf.yourdfpy_problem(robot) is None
    # the same bytes elsewhere: the same verdict
    copy = tmp_path / "copy.urdf"
    copy.write_bytes(robot.read_bytes())
    assert urdf.yourdfpy_verdict_cached(copy) == (True, None)


def test_other_bytes_are_checked_again(cache, tmp_path):
    robot = tmp_path / "robot.urdf"
    robot.write_bytes(PAPER_URDF.read_bytes())
    urdf.yourdfpy_problem(robot)
    robot.write_bytes(PAPER_URDF.read_bytes().replace(b'name="shoulder"', b'name="shoulder2"', 1))
    assert urdf.yourdfpy_verdict_cached(robot) == (False, None)


def test_a_rejection_is_kept_with_its_message(cache, tmp_path, monkeypatch):
    robot = tmp_path / "robot.urdf"
    robot.write_text("<robot name='r'><link name='a'/></robot>")

    def rejects(path):
        raise urdf.UrdfError(path, None, f"{urdf._YOURDFPY_FAILS}a simulated failure")

    monkeypatch.setattr(urdf, "_load_yourdfpy", rejects)
    assert urdf.yourdfpy_problem(robot) == "a simulated failure"  # (no doubled prefix)
    monkeypatch.setattr(urdf, "_load_yourdfpy", _no_yourdfpy)
    assert urdf.yourdfpy_verdict_cached(robot) == (True, "a simulated failure")
    with pytest.raises(urdf.UrdfError, match="yourdfpy cannot load the file: a simulated failure$"):
        urdf._check_with_yourdfpy(robot)


def test_a_broken_cache_file_means_unknown(cache, tmp_path):
    robot = tmp_path / "robot.urdf"
    robot.write_bytes(PAPER_URDF.read_bytes())
    urdf.yourdfpy_problem(robot)
    (entry,) = cache.iterdir()
    entry.write_text("{not json")
    assert urdf.yourdfpy_verdict_cached(robot) == (False, None)


def test_an_unwritable_cache_still_checks(tmp_path, monkeypatch):
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the folder should be")
    monkeypatch.setenv("FFSPACE_CACHE_DIR", str(blocker))
    assert urdf.yourdfpy_problem(PAPER_URDF) is None
    assert urdf.yourdfpy_verdict_cached(PAPER_URDF) == (False, None)


def test_cli_with_a_known_verdict_and_no_figures_starts_no_helper(cache, tmp_path, monkeypatch, capsys):
    import ffspace._background as background
    from ffspace.cli import main

    from test_commands_solve import _quick_problem_file

    urdf.yourdfpy_problem(REPO_DIR / "robots" / "crain_ulrich_2dof.urdf")
    started = []
    original = background.Background.__init__

    def record(self, workers=2, preload=()):
        started.append(workers)
        original(self, workers, preload)

    monkeypatch.setattr(background.Background, "__init__", record)
    monkeypatch.setattr(urdf, "_load_yourdfpy", _no_yourdfpy)
    rc = main(["solve", str(_quick_problem_file(tmp_path)), "--out", str(tmp_path / "res"), "--no-plots",
               "--quiet"])
    assert rc == 0, capsys.readouterr()
    assert started == [0]
