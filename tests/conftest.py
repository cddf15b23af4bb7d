"""Shared test fixtures: where the robots are, and small URDFs written on demand."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import pytest

REPO_DIR = Path(__file__).resolve().parents[1]
ROBOTS_DIR = REPO_DIR / "robots"
PAPER_URDF = ROBOTS_DIR / "crain_ulrich_2dof.urdf"

# example-robot-data ships no Python module, only files under its cmeel prefix.
_ERD_ARMS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
}


def _erd_robots_dir() -> Path | None:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def robots_dir() -> Path:
    """The repository's ``robots/`` folder."""
    return ROBOTS_DIR


@pytest.fixture(scope="session")
def paper_urdf() -> Path:
    """The Crain & Ulrich Table 1 servicer: ``robots/crain_ulrich_2dof.urdf``."""
    return PAPER_URDF


@pytest.fixture(scope="session")
def erd_robots_dir() -> Path:
    """example-robot-data's ``robots/`` folder (a test dependency)."""
    path = _erd_robots_dir()
    if path is None:
        pytest.fail("example-robot-data is not installed (pip install example-robot-data)")
    return path


@pytest.fixture(scope="session")
def erd_arm_urdfs(erd_robots_dir) -> dict[str, Path]:
    """The example-robot-data arms ffspace supports: ur5, panda, kinova, xarm7, z1."""
    return {name: erd_robots_dir / rel for name, rel in _ERD_ARMS.items()}


@pytest.fixture
def write_urdf(tmp_path):
    """Write a URDF string to ``tmp_path``; ``write_urdf(text, name="robot.urdf") -> Path``."""

    def write(text: str, name: str = "robot.urdf") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
