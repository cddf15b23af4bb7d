"""Never ship a file: ``package://`` resolves only against package folders the user named or the URDF's own.

The campaign's three leaks (issue 20), each through the real command a user shares a page
with (``ffspace play --html``), plus the rule's other sides: symbolic links are resolved
before the containment test, a plain path into some ROS package elsewhere is refused, and
what the user names (``--package-dir NAME=PATH``, ``ROS_PACKAGE_PATH``) is used.
A control case shows the page check could fail: an allowed mesh does reach the page.
"""

from __future__ import annotations

import base64
import re
import shutil
from pathlib import Path

import pytest

from ffspace.cli import main
from ffspace.model import load_servicer
from conftest import paper_motion, paper_with_mesh

MARKER = "secretmarker31337"
SECRET_STL = f"""solid {MARKER}
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 0.1 0 0
  vertex 0 0.1 0
 endloop
endfacet
endsolid {MARKER}
"""


def _robot_with_mesh(folder: Path, filename: str) -> Path:
    """The paper's servicer in ``folder`` with link2's visual a mesh named ``filename``."""
    return paper_with_mesh(folder, filename)


def _page(tmp_path: Path, urdf: Path, *extra: str) -> tuple[int, str, str]:
    """``ffspace play --html --full-meshes`` of a short motion of ``urdf``: exit status, the page's decoded payload, stderr.

    With ``--full-meshes`` a mesh file's bytes (its STL solid name, the marker) go into the page as
    they are; a lean page (the default) holds only the simplified triangles of the same files.
    """
    results = tmp_path / "results"
    if not results.exists():
        results.mkdir()
        paper_motion(load_servicer(urdf), n=11).write_csv(results / "trajectory.csv")
    out = tmp_path / "page.html"
    out.unlink(missing_ok=True)
    with pytest.warns(UserWarning) if "--expect-warning" in extra else _nothing():
        rc = main(["play", str(results / "trajectory.csv"), "--urdf", str(urdf), "--html", str(out),
                   "--full-meshes", *[e for e in extra if e != "--expect-warning"]])
    page = out.read_text() if out.exists() else ""
    decoded = [base64.b64decode(b + "=" * (-len(b) % 4)) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", page)]
    return rc, page + b"".join(decoded).decode("latin-1"), ""


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.fixture
def secret(tmp_path):
    """A mesh the user never meant to share: tmp_path/secret/x.stl."""
    folder = tmp_path / "secret"
    folder.mkdir()
    (folder / "x.stl").write_text(SECRET_STL)
    return folder / "x.stl"


def test_control_an_allowed_mesh_reaches_the_page(tmp_path):
    robot = tmp_path / "robot"
    robot.mkdir()
    (robot / "x.stl").write_text(SECRET_STL)
    rc, payload, _ = _page(tmp_path, _robot_with_mesh(robot, "x.stl"))
    assert rc == 0 and MARKER in payload


def test_a_package_named_after_a_top_level_folder(tmp_path, secret, monkeypatch):
    # package://tmp/<dir>/x.stl: "tmp" was found as an ancestor folder of the URDF
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    top = secret.parts[1]
    rest = Path(*secret.parts[2:]).as_posix()
    urdf = _robot_with_mesh(tmp_path / "robot", f"package://{top}/{rest}")
    rc, payload, _ = _page(tmp_path, urdf, "--expect-warning")
    assert rc == 0 and MARKER not in payload


def test_a_sibling_of_an_ancestor_is_no_package(tmp_path, secret, monkeypatch):
    # package://secret/x.stl from tmp_path/a/b/robot: tmp_path/secret was "a package"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    urdf = _robot_with_mesh(tmp_path / "a" / "b" / "robot", "package://secret/x.stl")
    rc, payload, _ = _page(tmp_path, urdf, "--expect-warning")
    assert rc == 0 and MARKER not in payload
    # named by the user, it is used
    rc, payload, _ = _page(tmp_path, urdf, "--package-dir", f"secret={secret.parent}")
    assert rc == 0 and MARKER in payload


def test_a_symlinked_package_folder_is_judged_where_it_points(tmp_path, secret, monkeypatch):
    # robot/pkg -> secret/: the plain path pkg/x.stl was refused, package://pkg/x.stl was not
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    robot = tmp_path / "robot"
    robot.mkdir()
    (robot / "pkg").symlink_to(secret.parent, target_is_directory=True)
    for name in ("pkg/x.stl", "package://pkg/x.stl"):
        urdf = _robot_with_mesh(robot, name)
        rc, payload, _ = _page(tmp_path, urdf, "--expect-warning")
        assert rc == 0 and MARKER not in payload, name


def test_a_link_inside_a_named_package_cannot_leave_it(tmp_path, secret):
    pkg = tmp_path / "ws" / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "x.stl").symlink_to(secret)
    urdf = _robot_with_mesh(tmp_path / "robot", "package://pkg/meshes/x.stl")
    rc, payload, _ = _page(tmp_path, urdf, "--package-dir", f"pkg={pkg}", "--expect-warning")
    assert rc == 0 and MARKER not in payload


def test_a_plain_path_into_some_ros_package_is_refused(tmp_path, secret):
    (secret.parent / "package.xml").write_text("<package><name>secret</name></package>")
    urdf = _robot_with_mesh(tmp_path / "robot", str(secret))
    rc, payload, _ = _page(tmp_path, urdf, "--expect-warning")
    assert rc == 0 and MARKER not in payload


def test_ros_package_path_and_the_urdfs_own_package_resolve(tmp_path, secret, monkeypatch):
    ws = tmp_path / "ws"
    (ws / "arm_description" / "meshes").mkdir(parents=True)
    shutil.copy(secret, ws / "arm_description" / "meshes" / "x.stl")
    urdf = _robot_with_mesh(tmp_path / "robot", "package://arm_description/meshes/x.stl")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(ws))
    rc, payload, _ = _page(tmp_path, urdf)
    assert rc == 0 and MARKER in payload
    # the URDF inside its own package (package.xml names it): no setting needed
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    (ws / "arm_description" / "package.xml").write_text("<package><name>arm_description</name></package>")
    own = _robot_with_mesh(ws / "arm_description" / "urdf", "package://arm_description/meshes/x.stl")
    shutil.rmtree(tmp_path / "results")
    rc, payload, _ = _page(tmp_path, own)
    assert rc == 0 and MARKER in payload


def test_a_bad_package_dir_is_one_line(tmp_path, capsys):
    urdf = _robot_with_mesh(tmp_path / "robot", "x.stl")
    with pytest.raises(SystemExit) as info:
        main(["play", str(tmp_path), "--urdf", str(urdf), "--package-dir", f"pkg={tmp_path / 'none'}"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--package-dir" in err and "is not a folder" in err and "Traceback" not in err


def test_example_robot_data_arms_keep_their_meshes_after_mount(tmp_path, erd_arm_urdfs, capsys):
    # its meshes are package://example-robot-data/...: the URDF's own package, installed here
    arm = erd_arm_urdfs["ur5"]
    out = tmp_path / "s.urdf"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no refused mesh, no "outside" warning
        assert main(["mount", str(arm), "--base-mass", "500", "--base-inertia", "50", "50", "50",
                     "--mount-xyz", "0.6", "0", "0.5", "--spatial", "-o", str(out)]) == 0
        capsys.readouterr()
        text = out.read_text()
        assert "package://" not in text and (".stl" in text or ".dae" in text)
        # and the servicer file plays with every mesh, with no option given
        from ffspace.viz.scene import build_robot_scene

        scene = build_robot_scene(load_servicer(out))
    assert scene.visuals and not [v for v in scene.visuals if v.stand_in]
