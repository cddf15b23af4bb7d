"""Shared test fixtures: where the robots are, small URDFs written on demand, playback helpers."""

from __future__ import annotations

import base64
import importlib.metadata
import os
import re
from pathlib import Path

import numpy as np
import pytest

# No C compilers of node functions from the suite (ffspace.ocp._compiled): a fresh cache
# (CI) would compile every problem the tests build.  tests/test_ocp_compiled.py switches
# them on, with its own cache folder.
os.environ.setdefault("FFSPACE_COMPILE", "0")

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


# -- playback helpers, shared by test_viz_playback.py and test_commands_play.py ------------------

_HTML_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def paper_motion(servicer, tf: float = 4.0, n: int = 401):
    """Smooth joint motion of the paper's servicer with a base counter-rotation, as a Trajectory."""
    from ffspace.trajectory import Trajectory

    t = np.linspace(0.0, tf, n)
    s = t / tf
    s = 3 * s**2 - 2 * s**3
    q = np.column_stack([0.02 * s, -0.01 * s, -0.3 * s, 1.2 * s - 0.6, 0.5 - 1.0 * s])
    return Trajectory.from_arrays(servicer, t, q)


def paper_with_mesh(folder: Path, filename: str, link: str = "link2") -> Path:
    """``folder/robot.urdf``: the paper's servicer with ``link``'s visual a ``<mesh filename=...>``."""
    text = (REPO_DIR / "robots" / "crain_ulrich_2dof.urdf").read_text()
    start = text.index("<geometry>", text.index(f'<link name="{link}">'))
    end = text.index("</geometry>", start) + len("</geometry>")
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / "robot.urdf"
    urdf.write_text(text[:start] + f'<geometry><mesh filename="{filename}"/></geometry>' + text[end:])
    return urdf


def paper_sharing_a_mesh(folder: Path, subdivisions: int = 3) -> Path:
    """``folder/robot.urdf``: the paper's servicer whose link1 and link2 both draw ``ball.stl``, an icosphere.

    The sphere (radius 0.1 m) has ``20 * 4**subdivisions`` triangles.
    """
    import trimesh

    urdf = paper_with_mesh(folder, "ball.stl", link="link2")
    trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.1).export(folder / "ball.stl")
    text = urdf.read_text()
    start = text.index("<geometry>", text.index('<link name="link1">'))
    end = text.index("</geometry>", start) + len("</geometry>")
    urdf.write_text(text[:start] + '<geometry><mesh filename="ball.stl"/></geometry>' + text[end:])
    return urdf


def previous_results(out: Path, **files: str) -> Path:
    """A results folder an earlier ffspace run wrote at ``out`` (default: ``old.txt``), manifest and all."""
    from ffspace._io import atomic_output_dir

    with atomic_output_dir(out) as tmp:
        for name, text in (files or {"old.txt": "previous results"}).items():
            (tmp / name).write_text(text)
    return out


def html_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in an exported HTML page, decoded."""
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(m)) for m in _HTML_COMMAND.findall(html)]


# -- the Pinocchio backend's exporter ------------------------------------------------------------

def pytest_collection_finish(session):
    """Start compiling the Pinocchio backend's exporter now, so it overlaps the other tests.

    Only when a collected test needs it, and only the first run on a machine (per
    pin/casadi version) compiles; those tests wait through the ``pinocchio_exporter`` fixture.
    """
    if not any("pinocchio_exporter" in getattr(item, "fixturenames", ()) for item in session.items):
        return
    from ffspace.dynamics import start_build

    try:
        start_build()
    except Exception:  # reported by the fixture, which knows whether to fail or skip
        pass


@pytest.fixture(scope="session")
def pinocchio_exporter() -> Path:
    """The compiled exporter of ``backend="pinocchio"``; in CI a failed build fails the test."""
    import os

    from ffspace.dynamics import ExporterBuildError, build_exporter

    try:
        return build_exporter()
    except ExporterBuildError as error:
        if os.environ.get("CI"):
            pytest.fail(f"CI must build the Pinocchio exporter: {error}")
        pytest.skip(f"the Pinocchio backend cannot be built here: {error}")


def pytest_terminal_summary(terminalreporter):
    """The fuzz suite's outcome counts per category (tests/fuzz/_fuzz.py), when it ran."""
    import sys

    fuzz = sys.modules.get("_fuzz")
    if fuzz is not None:
        fuzz.summary(terminalreporter)
