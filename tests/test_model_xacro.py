"""Tests of ffspace.model.xacro: xacro robot descriptions read by ``ffspace mount`` and ``ffspace check``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from ffspace.cli import main
from ffspace.model.xacro import XacroError, expand_xacro, urdf_input

# a tetrahedron: the smallest mesh trimesh reads as STL
_STL = """solid t
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0.1 0 0
  vertex 0 0.1 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 0 0 0.1
  vertex 0.1 0 0
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0.1 0
  vertex 0 0 0.1
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 0.1 0 0
  vertex 0 0 0.1
  vertex 0 0.1 0
 endloop
endfacet
endsolid t
"""

_LINKS = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="half_pi" value="${pi/2}"/>
  <xacro:macro name="arm_link" params="name length mass:=1.0 mesh:=''">
    <link name="${name}">
      <inertial>
        <origin xyz="${length/2} 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="0.01" iyy="${mass*length**2/12 + 0.01}" izz="${mass*length**2/12 + 0.01}"
                 ixy="0" ixz="0" iyz="0"/>
      </inertial>
      <visual><geometry>
        <xacro:if value="${mesh != ''}"><mesh filename="${mesh}"/></xacro:if>
        <xacro:unless value="${mesh != ''}"><box size="${length} 0.05 0.05"/></xacro:unless>
      </geometry></visual>
    </link>
  </xacro:macro>
  <xacro:macro name="hinge" params="name parent child x">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/><child link="${child}"/>
      <origin xyz="${x} 0 0"/><axis xyz="0 0 1"/>
      <limit lower="-${half_pi}" upper="${half_pi}" effort="5" velocity="1"/>
    </joint>
  </xacro:macro>
</robot>
"""

_ARM = """<?xml version="1.0"?>
<robot name="two_link" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default="arm_"/>
  <xacro:arg name="upper_length" default="0.5"/>
  <xacro:include filename="parts/links.xacro"/>
  <xacro:property name="p" value="$(arg prefix)"/>
  <xacro:arm_link name="${p}root" length="0.1" mass="2.0"/>
  <xacro:arm_link name="${p}upper" length="$(arg upper_length)" mesh="$(find my_meshes)/meshes/link.stl"/>
  <xacro:arm_link name="${p}fore" length="0.4" mesh="package://my_meshes/meshes/link.stl"/>
  <xacro:hinge name="${p}shoulder" parent="${p}root" child="${p}upper" x="0.1"/>
  <xacro:hinge name="${p}elbow" parent="${p}upper" child="${p}fore" x="$(arg upper_length)"/>
</robot>
"""


@pytest.fixture
def arm(tmp_path) -> tuple[Path, Path]:
    """A xacro arm (macros in an included file, two arguments) and, apart from it, the package of its meshes."""
    robot = tmp_path / "robot"
    (robot / "parts").mkdir(parents=True)
    (robot / "parts" / "links.xacro").write_text(_LINKS)
    (robot / "arm.urdf.xacro").write_text(_ARM)
    package = tmp_path / "elsewhere" / "meshes_pkg"
    (package / "meshes").mkdir(parents=True)
    (package / "meshes" / "link.stl").write_text(_STL)
    return robot / "arm.urdf.xacro", package


def _joint_x(text: str, joint: str) -> str:
    start = text.index(f'<joint name="{joint}"')
    return text[text.index('<origin xyz="', start) + len('<origin xyz="'):].split()[0]


def test_expands_macros_arguments_includes_and_packages(arm):
    xacro, package = arm
    default = expand_xacro(xacro, package_dirs=[f"my_meshes={package}"])
    assert '<link name="arm_root">' in default.text and _joint_x(default.text, "arm_elbow") == "0.5"
    given = expand_xacro(xacro, ["prefix:=left_", "upper_length:=0.6"], package_dirs=[f"my_meshes={package}"])
    assert '<link name="left_upper">' in given.text and "arm_" not in given.text
    assert _joint_x(given.text, "left_elbow") == "0.6"
    # the include's macros, and the box of a link without a mesh (xacro:unless)
    assert given.text.count("<link ") == 3 and "<box size=\"0.1 0.05 0.05\"/>" in given.text
    # $(find my_meshes) is written back as package://, like the package:// mesh: both judged as package meshes
    assert given.text.count('filename="package://my_meshes/meshes/link.stl"') == 2
    assert given.files == (xacro.resolve(), (xacro.parent / "parts" / "links.xacro").resolve())
    assert given.packages == {"my_meshes": package.resolve()}


def test_find_uses_the_package_dir_and_nothing_else(arm):
    xacro, package = arm
    with pytest.raises(XacroError) as err:
        expand_xacro(xacro)
    message = str(err.value)
    assert message.startswith(f"{xacro}: xacro: in macro 'arm_link': $(find my_meshes): package 'my_meshes' not "
                              "found")
    assert "--package-dir my_meshes=PATH" in message and "\n" not in message
    # a folder of packages holding a link named like the package, leading out of it: refused
    holder = xacro.parent.parent / "holder"
    holder.mkdir()
    (holder / "my_meshes").symlink_to(package)
    with pytest.raises(XacroError, match=r"resolves to .*, outside .*holder.*through a link"):
        expand_xacro(xacro, package_dirs=[str(holder)])


@pytest.mark.parametrize("body, names", [
    ('<xacro:include filename="parts/links.xacro"/><xacro:arm_lnk name="a" length="1"/>',
     ["unknown macro 'arm_lnk'"]),
    ('<xacro:include filename="parts/links.xacro"/><xacro:arm_link name="a"/>',
     ["in macro 'arm_link'", "parameter(s) length not given"]),
    ('<xacro:include filename="parts/links.xacro"/><xacro:arm_link name="a" length="${lenght}"/>',
     ["name 'lenght' is not defined", "when evaluating expression 'lenght'"]),
    ('<link name="$(arg tool)"/>', ["argument 'tool' is not set", "--xacro-arg tool:=VALUE"]),
    ('<xacro:include filename="parts/missing.xacro"/>', ["include", "parts/missing.xacro", "not found"]),
    ('<xacro:include filename="../outside.xacro"/>', ["outside.xacro", "outside the xacro's folder"]),
    ('<link name="a">', ["malformed XML"]),
])
def test_a_xacro_error_is_one_line_naming_the_file_and_the_macro(arm, capsys, body, names):
    xacro, _ = arm
    (xacro.parent.parent / "outside.xacro").write_text('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"/>')
    bad = xacro.parent / "bad.urdf.xacro"
    bad.write_text(f'<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">{body}</robot>')
    assert main(["check", str(bad), "--base", "planar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"ffspace check: error: {bad}: xacro: "), err
    for name in names:
        assert name in err, err


def test_urdf_errors_of_the_expansion_name_the_xacro(arm, capsys):
    xacro, package = arm
    xacro.write_text(_ARM.replace('parent="${p}root" child="${p}upper"', 'parent="${p}rot" child="${p}upper"'))
    assert main(["check", str(xacro), "--base", "planar", "--package-dir", f"my_meshes={package}"]) == 2
    err = capsys.readouterr().err
    assert f"{xacro} (expanded): joint 'arm_shoulder'" in err and "parent link 'arm_rot'" in err
    assert "ffspace-xacro-" not in err


def test_xacro_args_need_a_xacro_file(paper_urdf):
    with pytest.raises(XacroError, match="not xacro"):
        with urdf_input(paper_urdf, ["a:=1"]):
            pass
    with urdf_input(paper_urdf) as given:
        assert given.path == paper_urdf and given.files == (paper_urdf,)


def test_mount_a_xacro_then_check_the_servicer(arm, tmp_path, capsys):
    xacro, package = arm
    out = tmp_path / "out"
    out.mkdir()
    servicer = out / "servicer.urdf"
    args = ["mount", str(xacro), "--xacro-arg", "prefix:=l_", "--xacro-arg", "upper_length:=0.6",
            "--package-dir", f"my_meshes={package}", "--base-mass", "100", "--base-inertia", "10", "10", "10",
            "--mount-xyz", "0.5", "0", "0", "--planar", "-o", str(servicer)]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "2 arm joints (l_shoulder, l_elbow)" in captured.out, captured
    text = servicer.read_text()
    assert "arm arm.urdf.xacro on a planar base" in text and 'xyz="0.6 0 0"' in text
    # both meshes, found through --package-dir, now resolve from the servicer's folder
    assert text.count('filename="../elsewhere/meshes_pkg/meshes/link.stl"') == 2, text
    assert main(["check", str(servicer), "--samples", "3"]) == 0
    assert "all checks passed" in capsys.readouterr().out
    # and the xacro itself, with a base, checks the same way
    assert main(["check", str(xacro), "--base", "planar", "--samples", "3", "--xacro-arg", "prefix:=l_",
                 "--package-dir", f"my_meshes={package}"]) == 0
    assert "all checks passed" in capsys.readouterr().out


def test_mount_never_writes_over_an_included_file(arm, capsys):
    xacro, package = arm
    included = xacro.parent / "parts" / "links.xacro"
    # even one that carries mount's mark (which a file mount wrote has): it is an input
    included.write_text(_LINKS.replace("?>", "?>\n<!-- Servicer written by ffspace mount -->", 1))
    before = included.read_text()
    assert main(["mount", str(xacro), "--package-dir", f"my_meshes={package}", "--base-mass", "100",
                 "--base-inertia", "10", "10", "10", "--mount-xyz", "0", "0", "0", "--planar",
                 "-o", str(included)]) == 2
    assert "is this run's input" in capsys.readouterr().err
    assert included.read_text() == before


def _trossen() -> Path:
    spec = importlib.util.find_spec("rtbdata")
    if spec is None or not spec.submodule_search_locations:
        pytest.fail("rtb-data is not installed (a test dependency: pip install -e '.[test]')")
    return Path(list(spec.submodule_search_locations)[0]) / "xacro" / "trossen_descriptions"


def test_a_third_party_xacro_arm_mounts_and_checks(tmp_path, capsys):
    """rtb-data's Interbotix PincherX-100: xacro arguments, conditionals, package:// meshes."""
    trossen = _trossen()
    servicer = tmp_path / "px100_servicer.urdf"
    assert main(["mount", str(trossen / "urdf" / "px100.urdf.xacro"), "--xacro-arg", "robot_name:=px100",
                 "--package-dir", f"trossen_descriptions={trossen}", "--fixed-joint", "gripper",
                 "--fixed-joint", "left_finger", "--fixed-joint", "right_finger", "--base-mass", "100",
                 "--base-inertia", "10", "10", "10", "--mount-xyz", "0.3", "0", "0", "--spatial",
                 "-o", str(servicer)]) == 0
    captured = capsys.readouterr()
    assert "4 arm joints (waist, shoulder, elbow, wrist_angle)" in captured.out, captured
    text = servicer.read_text()
    assert '<link name="px100/base_link">' in text and "trossen_descriptions/meshes/meshes_px100" in text
    assert "sphere" not in text  # every mesh found through --package-dir
    assert main(["check", str(servicer), "--samples", "3"]) == 0
    assert "all checks passed" in capsys.readouterr().out


def test_check_paper_of_a_xacro_names_the_xacro(paper_urdf, tmp_path, capsys):
    xacro = tmp_path / "paper.urdf.xacro"
    xacro.write_text(paper_urdf.read_text())
    assert main(["check", str(xacro), "--paper", "--samples", "5"]) == 0
    out = capsys.readouterr().out
    assert f"Appendix A cross-check: {xacro} (model: own backend)" in out and "ffspace-xacro-" not in out


def test_an_argument_the_file_does_not_have_is_warned_about(arm):
    xacro, package = arm
    with pytest.warns(UserWarning, match=r"--xacro-arg prefx: the file declares and reads no such argument, so it is "
                                         r"ignored \(its arguments: prefix, upper_length\)"):
        expansion = expand_xacro(xacro, ["prefx:=l_"], package_dirs=[f"my_meshes={package}"])
    assert '<link name="arm_root">' in expansion.text
