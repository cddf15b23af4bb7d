"""Tests of ffspace.model.urdf: validate_urdf on good and bad files."""

from __future__ import annotations

import pytest
import yourdfpy

from ffspace.errors import FFSpaceError, UrdfError
from ffspace.model.urdf import JOINT_TYPES, TRIANGLE_RTOL, validate_urdf, yourdfpy_problem


def _inertial(mass="1.0", ixx="0.1", iyy="0.1", izz="0.1", ixy="0", ixz="0", iyz="0"):
    return (
        f'<inertial><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>'
        "</inertial>"
    )


def _link(name, inertial=None):
    body = _inertial() if inertial is None else inertial
    return f'<link name="{name}">{body}</link>'


def _joint(name, parent, child, jtype="revolute", axis="0 0 1", limit=True):
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if limit else ""
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
        f'<child link="{child}"/><origin xyz="0.1 0 0" rpy="0 0 0"/>'
        f'<axis xyz="{axis}"/>{lim}</joint>'
    )


def _robot(*parts):
    return '<?xml version="1.0"?>\n<robot name="test">\n' + "\n".join(parts) + "\n</robot>\n"


def _chain(link2_inertial=None, joint2_type="revolute"):
    """base -j1-> l1 -j2-> l2, every link massive unless told otherwise."""
    return _robot(
        _link("base"),
        _link("l1"),
        _link("l2", link2_inertial),
        _joint("j1", "base", "l1"),
        _joint("j2", "l1", "l2", jtype=joint2_type),
    )


def _raises(path, element_part, problem_part) -> UrdfError:
    with pytest.raises(UrdfError) as info:
        validate_urdf(path)
    err = info.value
    assert err.path == str(path)
    if element_part is None:
        assert err.element is None or "line" in err.element
    else:
        assert err.element is not None and element_part in err.element, err.element
    assert problem_part in err.problem, err.problem
    # The one-line message carries all three parts.
    assert str(path) in str(err) and problem_part in str(err)
    return err


def test_good_chain_loads_as_yourdfpy(write_urdf):
    robot = validate_urdf(write_urdf(_chain()))
    assert isinstance(robot, yourdfpy.URDF)
    assert robot.base_link == "base"
    assert set(robot.actuated_joint_names) == {"j1", "j2"}


def test_yourdfpy_step_on_its_own(write_urdf, tmp_path):
    good = write_urdf(_chain())
    assert validate_urdf(good, yourdfpy_check=False) is None  # our checks only
    assert yourdfpy_problem(good) is None
    message = yourdfpy_problem(tmp_path / "missing.urdf")
    assert isinstance(message, str) and message
    # (yourdfpy recovers from truncated XML; our own parser, which runs without
    # the yourdfpy step too, does not)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>", encoding="utf-8")
    with pytest.raises(UrdfError, match="line 1"):
        validate_urdf(bad, yourdfpy_check=False)


def test_joint_types_as_written(paper_urdf):
    from ffspace.model.urdf import urdf_joint_types

    assert urdf_joint_types(paper_urdf) == {"base_float": "planar", "shoulder": "revolute", "elbow": "revolute",
                                            "ee_fixed": "fixed"}


def test_paper_robot_passes(paper_urdf):
    robot = validate_urdf(paper_urdf)
    assert robot.base_link == "world"
    assert robot.actuated_joint_names == ["base_float", "shoulder", "elbow"]


@pytest.mark.parametrize("arm", ["ur5", "panda", "kinova", "xarm7", "z1"])
def test_example_robot_data_arms_pass(erd_arm_urdfs, arm):
    robot = validate_urdf(erd_arm_urdfs[arm])
    assert len(robot.actuated_joint_names) >= 6


def test_missing_file(tmp_path):
    path = tmp_path / "nope.urdf"
    err = _raises(path, None, "file not found")
    assert err.element is None


def test_error_is_an_ffspace_error(tmp_path):
    with pytest.raises(FFSpaceError):
        validate_urdf(tmp_path / "nope.urdf")


def test_malformed_xml_reports_line(write_urdf):
    text = _chain().replace('<link name="l1">', '<link name="l1"', 1)
    path = write_urdf(text)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if 'name="l1"' in s)
    err = _raises(path, f"line {line}", "malformed XML")
    assert "column" in err.element


def test_root_element_must_be_robot(write_urdf):
    _raises(write_urdf("<sdf><model/></sdf>"), "<sdf>", "root element must be <robot>")


def test_joint_refers_to_undefined_child_link(write_urdf):
    text = _robot(_link("base"), _link("l1"), _joint("j1", "base", "l1"), _joint("j2", "l1", "ghost"))
    _raises(write_urdf(text), "joint 'j2'", "child link 'ghost' is not defined")


def test_joint_refers_to_undefined_parent_link(write_urdf):
    text = _robot(_link("base"), _link("l1"), _joint("j1", "basis", "l1"))
    _raises(write_urdf(text), "joint 'j1'", "parent link 'basis' is not defined")


def test_joint_without_child(write_urdf):
    text = _robot(
        _link("base"),
        '<joint name="j1" type="fixed"><parent link="base"/></joint>',
    )
    _raises(write_urdf(text), "joint 'j1'", "missing <child link=...>")


def test_several_root_links(write_urdf):
    text = _robot(_link("base"), _link("l1"), _link("stray"), _joint("j1", "base", "l1"))
    err = _raises(write_urdf(text), "<robot>", "several root links")
    assert "'base'" in err.problem and "'stray'" in err.problem


def test_link_with_two_parents(write_urdf):
    text = _robot(
        _link("base"),
        _link("l1"),
        _link("l2"),
        _joint("j1", "base", "l1"),
        _joint("j2", "l1", "l2"),
        _joint("j3", "base", "l2"),
    )
    err = _raises(write_urdf(text), "link 'l2'", "two parent joints")
    assert "'j2'" in err.problem and "'j3'" in err.problem


def test_closed_loop_detached_from_root(write_urdf):
    text = _robot(
        _link("base"),
        _link("a"),
        _link("b"),
        _joint("j1", "a", "b"),
        _joint("j2", "b", "a"),
    )
    err = _raises(write_urdf(text), "link", "closed kinematic loop")
    assert "'a'" in err.problem and "'b'" in err.problem


def test_loop_without_any_root(write_urdf):
    text = _robot(_link("a"), _link("b"), _joint("j1", "a", "b"), _joint("j2", "b", "a"))
    _raises(write_urdf(text), "<robot>", "no root link")


def test_unknown_joint_type_lists_valid_types(write_urdf):
    err = _raises(write_urdf(_chain(joint2_type="hinge")), "joint 'j2'", "unknown joint type 'hinge'")
    for jtype in JOINT_TYPES:
        assert jtype in err.problem


def test_duplicate_link(write_urdf):
    text = _robot(_link("base"), _link("base"))
    _raises(write_urdf(text), "link 'base'", "defined twice")


def test_inertial_without_mass(write_urdf):
    inertial = '<inertial><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
    _raises(write_urdf(_chain(inertial)), "link 'l2'", "has no <mass>")


def test_mass_not_a_number(write_urdf):
    _raises(write_urdf(_chain(_inertial(mass="heavy"))), "link 'l2'", "'heavy' is not a number")


def test_zero_mass_with_inertia(write_urdf):
    _raises(write_urdf(_chain(_inertial(mass="0"))), "link 'l2'", "mass 0 kg must be positive")


def test_negative_mass(write_urdf):
    _raises(write_urdf(_chain(_inertial(mass="-2.5"))), "link 'l2'", "mass -2.5 kg must be positive")


def test_inertial_element_line_is_reported(write_urdf):
    text = _chain(_inertial(mass="-1"))
    line = next(i for i, s in enumerate(text.splitlines(), 1) if 'value="-1"' in s)
    err = _raises(write_urdf(text), f"line {line}", "must be positive")
    assert "link 'l2'" in err.element


def test_inertia_with_a_negative_moment(write_urdf):
    # (a micrometre's radius of gyration is the floor: -1e-10 kg m^2 on 1 kg is no round-off)
    _raises(write_urdf(_chain(_inertial(ixx="-1e-10", iyy="0", izz="0"))), "link 'l2'", "negative principal moment")
    err = _raises(
        write_urdf(_chain(_inertial(ixx="-0.1"))), "link 'l2'", "negative principal moment"
    )
    # the message gives the link's mass and principal moments
    assert "mass 1 kg" in err.problem and "(-0.1, 0.1, 0.1)" in err.problem
    # and says what to do about it
    assert "fix the link's <inertia>" in err.problem and "point mass" in err.problem


@pytest.mark.parametrize("inertial", [
    _inertial(ixx="1", iyy="1", izz="2", ixy="1"),  # rank 2 (0, 2, 2): a thin rod
    _inertial(ixx="0", iyy="0", izz="0"),  # a point mass
    _inertial(ixx="0", iyy="0.1", izz="0.1"),  # a rod along x
    # a point mass with round-off (trial 4: iCub's links, moments -2.4e-35, 0, 2.4e-35 and
    # -1.4e-20, 0, 1.4e-20 kg m^2 were "repaired" with a warning each)
    _inertial(ixx="0", iyy="0", izz="0", ixy="2.41e-35"),
    _inertial(mass="0.2675", ixx="1e-20", iyy="0", izz="0", ixy="1.0e-20"),
])
def test_semidefinite_inertias_are_physical(write_urdf, inertial):
    validate_urdf(write_urdf(_chain(inertial)))


@pytest.mark.parametrize("name, rel, link", [
    ("talos arm", "talos_data/robots/talos_left_arm.urdf", None),
    ("baxter", "baxter_description/urdf/baxter.urdf", None),
    ("so-101", "so_arm_description/urdf/so101.urdf", None),
    ("finger_edu", "finger_edu_description/robots/finger_edu.urdf", None),
    ("tiago", "tiago_description/robots/tiago.urdf", "base_antenna_left_link"),
    ("anymal-kinova", "anymal_b_simple_description/robots/anymal-kinova.urdf", "base"),
])
def test_example_robot_data_inertias(erd_robots_dir, name, rel, link):
    path = erd_robots_dir / rel
    if link is None:
        validate_urdf(path, yourdfpy_check=False)
        return
    with pytest.raises(UrdfError) as info:
        validate_urdf(path, yourdfpy_check=False)
    assert f"link {link!r}" in info.value.element
    assert "mass 1e-06 kg, principal moments (" in info.value.problem


def test_inertia_breaking_triangle_inequality(write_urdf):
    err = _raises(
        write_urdf(_chain(_inertial(ixx="0.1", iyy="0.1", izz="0.5"))),
        "link 'l2'",
        "triangle inequality",
    )
    assert "0.5" in err.problem


def test_triangle_inequality_uses_principal_moments(write_urdf):
    # Diagonal entries (1, 1, 1) look fine, but the off-diagonal terms give
    # principal moments (0.6, 0.6, 1.8): no rigid body.
    inertial = _inertial(ixx="1", iyy="1", izz="1", ixy="0.4", ixz="0.4", iyz="0.4")
    _raises(write_urdf(_chain(inertial)), "link 'l2'", "triangle inequality")


def test_flat_plate_on_the_boundary_passes(write_urdf):
    # A thin plate has I1 + I2 = I3 exactly; rounded files land just below.
    izz = 0.3 * (1.0 - 0.5 * TRIANGLE_RTOL)
    validate_urdf(write_urdf(_chain(_inertial(ixx="0.1", iyy="0.2", izz=f"{izz:.9f}"))))


def test_inertia_attribute_missing(write_urdf):
    inertial = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/></inertial>'
    _raises(write_urdf(_chain(inertial)), "link 'l2'", "missing attribute 'inertia ixy'")


def test_movable_joint_moving_no_mass(write_urdf):
    err = _raises(write_urdf(_chain("")), "joint 'j2'", "moves no mass")
    assert "singular" in err.problem


def test_movable_joint_moving_only_massless_frames(write_urdf):
    zero = _inertial(mass="0", ixx="0", iyy="0", izz="0")
    text = _robot(
        _link("base"),
        _link("l1"),
        _link("l2", zero),
        '<link name="tip"/>',
        _joint("j1", "base", "l1"),
        _joint("j2", "l1", "l2"),
        _joint("tip_fixed", "l2", "tip", jtype="fixed"),
    )
    _raises(write_urdf(text), "joint 'j2'", "moves no mass")


def test_massless_leaf_on_fixed_joint_is_fine(write_urdf):
    zero = _inertial(mass="0", ixx="0", iyy="0", izz="0")
    text = _robot(
        _link("base"),
        _link("l1"),
        _link("tip", zero),
        '<link name="tool"/>',
        _joint("j1", "base", "l1"),
        _joint("tip_fixed", "l1", "tip", jtype="fixed"),
        _joint("tool_fixed", "tip", "tool", jtype="fixed"),
    )
    validate_urdf(write_urdf(text))


def test_massless_intermediate_link_with_massive_child_is_fine(write_urdf):
    # A gimbal: the first joint moves a massless link that carries the mass
    # through the second joint, so it still moves mass.
    text = _robot(
        _link("base"),
        '<link name="gimbal"/>',
        _link("l2"),
        _joint("j1", "base", "gimbal"),
        _joint("j2", "gimbal", "l2", axis="0 1 0"),
    )
    validate_urdf(write_urdf(text))


def test_limit_lower_above_upper(write_urdf):
    text = _chain().replace('lower="-1" upper="1"', 'lower="1" upper="-1"', 1)
    _raises(write_urdf(text), "joint 'j1'", "lower=1 is above upper=-1")


def test_zero_joint_axis(write_urdf):
    text = _chain().replace('axis xyz="0 0 1"', 'axis xyz="0 0 0"', 1)
    _raises(write_urdf(text), "joint 'j1'", "zero vector")


def test_bad_origin(write_urdf):
    text = _chain().replace('xyz="0.1 0 0"', 'xyz="0.1 0"', 1)
    _raises(write_urdf(text), "joint 'j1'", "origin xyz='0.1 0' must be 3 finite numbers")


def test_revolute_without_limit(write_urdf):
    text = _chain().replace('<limit lower="-1" upper="1" effort="1" velocity="1"/>', "", 1)
    _raises(write_urdf(text), "joint 'j1'", "revolute joint has no <limit>")


def test_continuous_without_limit_is_fine(write_urdf):
    text = _robot(_link("base"), _link("l1"), _joint("j1", "base", "l1", jtype="continuous", limit=False))
    validate_urdf(write_urdf(text))


@pytest.mark.parametrize("attr", ["effort", "velocity"])
def test_limit_without_effort_or_velocity(write_urdf, attr):
    text = _chain().replace(f' {attr}="1"', "", 1)
    _raises(write_urdf(text), "joint 'j1'", f"<limit> has no {attr} attribute")


def test_limit_without_range_cannot_move(write_urdf):
    text = _chain().replace('lower="-1" upper="1" ', "", 1)
    _raises(write_urdf(text), "joint 'j1'", "the joint cannot move")


def test_negative_effort_limit(write_urdf):
    text = _chain().replace('effort="1"', 'effort="-3"', 1)
    _raises(write_urdf(text), "joint 'j1'", "limit effort=-3 is negative")


def test_unexpanded_xacro_macro(write_urdf):
    text = _chain().replace(
        '<robot name="test">',
        '<robot name="test" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
        '<xacro:include filename="arm.xacro"/>',
    )
    _raises(write_urdf(text), "<xacro:include> (line 3)", "unexpanded xacro macro")


def test_unexpanded_xacro_expression(write_urdf):
    text = _chain().replace('xyz="0.1 0 0"', 'xyz="${length} 0 0"', 1)
    _raises(write_urdf(text), "origin", "unexpanded xacro expression '${length} 0 0'")


def _typo_robot(joint_extra="", link_extra="", inertial_extra="", visual_extra="", collision_extra=""):
    """base -j1-> l1, with the given extra children in j1, l1 and l1's inertial/visual/collision."""
    geometry = '<geometry><box size="0.1 0.1 0.1"/></geometry>'
    return _robot(
        _link("base"),
        '<link name="l1"><inertial><mass value="1"/>'
        f'<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>{inertial_extra}</inertial>'
        f'<visual>{geometry}{visual_extra}</visual><collision>{geometry}{collision_extra}</collision>'
        f'{link_extra}</link>',
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        f'<limit lower="-1" upper="1" effort="1" velocity="1"/>{joint_extra}</joint>',
    )


def _unknown_element_warnings(path):
    import warnings

    from ffspace.model.urdf import UnknownElementWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        validate_urdf(path, yourdfpy_check=False)
    return [str(w.message) for w in caught if issubclass(w.category, UnknownElementWarning)]


def test_misspelt_axis_is_warned_with_file_line_and_valid_names(write_urdf):
    # trial 2, finding 10: <axs> was ignored and the joint turned about x
    path = write_urdf(_typo_robot(joint_extra='<axs xyz="0 0 1"/>'))
    (message,) = _unknown_element_warnings(path)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if "<axs" in text)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert f"<axs> in joint 'j1' (line {line})" in message
    assert "valid children of <joint>: origin, parent, child, axis," in message


@pytest.mark.parametrize("where, extra, name", [
    ("link_extra", "<visul/>", "<visul> in link 'l1'"),
    ("inertial_extra", '<inertai ixx="1"/>', "<inertai> in the <inertial> of link 'l1'"),
    ("visual_extra", '<materail name="m"/>', "<materail> in the <visual> of link 'l1'"),
    ("collision_extra", '<origni xyz="0 0 0"/>', "<origni> in the <collision> of link 'l1'"),
])
def test_unknown_children_of_each_element_are_warned(write_urdf, where, extra, name):
    (message,) = _unknown_element_warnings(write_urdf(_typo_robot(**{where: extra})))
    assert name in message


def test_spec_children_and_vendor_extensions_are_not_warned(write_urdf):
    joint_extra = ('<origin xyz="0 0 0"/><axis xyz="0 0 1"/><dynamics damping="0.1"/>'
                   '<safety_controller soft_lower_limit="-1" soft_upper_limit="1" k_velocity="1"/>'
                   '<calibration rising="0"/><drake:acceleration value="1"/>')
    path = write_urdf(_typo_robot(joint_extra=joint_extra, link_extra="<contact/>",
                                  visual_extra='<material name="m"/>', collision_extra='<material name="m"/>'))
    assert _unknown_element_warnings(path) == []


def test_many_unknown_elements_make_one_warning(write_urdf):
    path = write_urdf(_typo_robot(joint_extra="<axs/><axs/><lmit/>", link_extra="<visul/>"))
    (message,) = _unknown_element_warnings(path)
    assert "<axs> in joint 'j1'" in message and "and 1 more" in message
    assert "<lmit>" in message and "<visul>" in message
