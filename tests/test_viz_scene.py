"""Tests of ffspace.viz.scene: URDF visuals to meshcat objects."""

from __future__ import annotations

import warnings

import meshcat.geometry as mg
import numpy as np
import pytest

from ffspace.model import load_servicer
from ffspace.model.meshes import MeshPolicy
from ffspace.viz.lean_mesh import DEFAULT_MESH_BUDGET, LeanMesh, lean_mesh
from ffspace.viz.scene import (
    STAND_IN_RADIUS,
    build_robot_scene,
    resolve_mesh_path,
)
from conftest import paper_sharing_a_mesh

_TRIANGLE_STL = """solid tri
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
endsolid tri
"""


def _with_link2_visual(paper_urdf, geometry_xml: str) -> str:
    """The paper URDF with link2's cylinder replaced by ``geometry_xml``."""
    text = paper_urdf.read_text()
    link2 = text.index('<link name="link2">')
    start = text.index("<geometry>", link2)
    end = text.index("</geometry>", start) + len("</geometry>")
    return text[:start] + f"<geometry>{geometry_xml}</geometry>" + text[end:]


def test_paper_scene_has_box_base_and_cylinder_links(paper_urdf):
    scene = build_robot_scene(load_servicer(paper_urdf))
    by_link = {v.link: v for v in scene.visuals}
    assert set(by_link) == {"base", "link1", "link2"}
    assert set(scene.link_frames) == {"base", "link1", "link2"}
    base = by_link["base"]
    assert isinstance(base.geometry, mg.Box) and base.geometry.lower({})["width"] == 1.0
    assert base.rgba == pytest.approx((0.85, 0.70, 0.25, 1.0))
    for link in ("link1", "link2"):
        item = by_link[link]
        assert isinstance(item.geometry, mg.Cylinder)
        lowered = item.geometry.lower({})
        assert lowered["height"] == 1.0 and lowered["radiusTop"] == 0.06
        # meshcat's cylinder axis (y) must lie along the link's x, centred at 0.5 m.
        np.testing.assert_allclose(np.abs(item.link_T_visual[:3, 1]), [1.0, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(item.link_T_visual[:3, 3], [0.5, 0.0, 0.0], atol=1e-12)
        assert not item.stand_in


def test_missing_meshes_warn_and_get_a_stand_in(write_urdf, paper_urdf):
    text = _with_link2_visual(paper_urdf, '<mesh filename="meshes/absent.stl"/>')
    text = text.replace(
        '<box size="1.0 1.0 1.0"/>', '<mesh filename="package://no_such_pkg/meshes/base.dae"/>'
    )
    servicer = load_servicer(write_urdf(text))
    with pytest.warns(UserWarning) as record:
        scene = build_robot_scene(servicer)
    messages = [str(w.message) for w in record]
    assert any("link 'link2'" in m and "meshes/absent.stl" in m and "not found" in m for m in messages)
    assert any("link 'base'" in m and "package://no_such_pkg/meshes/base.dae" in m for m in messages)
    stand_ins = {v.link: v for v in scene.visuals if v.stand_in}
    assert set(stand_ins) == {"base", "link2"}
    for item in stand_ins.values():
        assert isinstance(item.geometry, mg.Sphere)
        assert item.geometry.lower({})["radius"] == STAND_IN_RADIUS
    # link1's cylinder is untouched.
    assert any(v.link == "link1" and isinstance(v.geometry, mg.Cylinder) for v in scene.visuals)


def test_unreadable_mesh_format_warns(write_urdf, paper_urdf, tmp_path):
    (tmp_path / "part.ply").write_text("ply\n")
    servicer = load_servicer(write_urdf(_with_link2_visual(paper_urdf, '<mesh filename="part.ply"/>')))
    with pytest.warns(UserWarning, match=r"part\.ply.*format meshcat cannot draw.*link 'link2'"):
        scene = build_robot_scene(servicer)
    assert [v.link for v in scene.visuals if v.stand_in] == ["link2"]


def test_relative_mesh_with_scale(write_urdf, paper_urdf, tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "tri.stl").write_text(_TRIANGLE_STL)
    geometry = '<mesh filename="meshes/tri.stl" scale="2 3 4"/>'
    servicer = load_servicer(write_urdf(_with_link2_visual(paper_urdf, geometry)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        full = build_robot_scene(servicer, mesh_budget=None)
        lean = build_robot_scene(servicer)
    item = full_item = next(v for v in full.visuals if v.link == "link2")
    assert item.geometry.mesh_format == "stl" and not item.stand_in
    # Scale sits in the visual transform: columns have lengths 2, 3, 4.
    np.testing.assert_allclose(np.linalg.norm(item.link_T_visual[:3, :3], axis=0), [2, 3, 4])
    # the lean mesh's stored coordinates span -1..1 over the triangle's largest side (1), so the
    # transform also holds its half-extent 0.5, and the corners land in the link where the file's do
    item = next(v for v in lean.visuals if v.link == "link2")
    assert isinstance(item.geometry, LeanMesh) and item.geometry.n_triangles == 1
    np.testing.assert_allclose(np.linalg.norm(item.link_T_visual[:3, :3], axis=0), [1.0, 1.5, 2.0])
    corners = item.geometry.positions / 32767.0 @ item.link_T_visual[:3, :3].T + item.link_T_visual[:3, 3]
    expected = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]) @ full_item.link_T_visual[:3, :3].T \
        + full_item.link_T_visual[:3, 3]
    np.testing.assert_allclose(sorted(map(tuple, corners)), sorted(map(tuple, expected)), atol=1e-4)


def test_ur5_package_meshes_resolve(erd_arm_urdfs):
    servicer = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = build_robot_scene(servicer, mesh_budget=None)
    assert len(scene.visuals) == 7
    assert all(getattr(v.geometry, "mesh_format", None) == "dae" for v in scene.visuals)
    assert {"shoulder_link", "forearm_link", "wrist_3_link"} <= set(scene.link_frames)


def _surface_points(vertices, faces, n, rng):
    """``n`` points spread over a triangle mesh's surface by area."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tri = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return a[tri] + u[:, None] * (b[tri] - a[tri]) + v[:, None] * (c[tri] - a[tri])


def test_ur5_meshes_are_simplified_within_a_tolerance_of_the_files(erd_arm_urdfs):
    """Each UR5 link's lean mesh keeps the budget and lies within 1.5 % of its size from the file's surface.

    The distance is the symmetric (Hausdorff) distance between the two surfaces, relative to
    the mesh's bounding-box diagonal, estimated from 2000 points on each surface against
    100 000 on the other (which adds up to ~0.6 % of sampling spacing).  Measured exactly
    (trimesh's closest points, too slow for a test) it is at most 0.56 % at the default 5000
    triangles (the shoulder: 0.9 mm), and 5 to 32 % at 200 triangles, which this test refuses.
    """
    servicer = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    full = {v.link: v for v in build_robot_scene(servicer, mesh_budget=None).visuals}
    lean = {v.link: v for v in build_robot_scene(servicer).visuals}
    assert set(lean) == set(full) and len(lean) == 7
    policy = MeshPolicy(servicer.urdf_path, servicer.package_dirs)
    rng = np.random.default_rng(0)
    worst = {}
    for link, item in lean.items():
        mesh = item.geometry
        assert isinstance(mesh, LeanMesh) and mesh.n_triangles <= DEFAULT_MESH_BUDGET
        path = policy.resolve(f"package://example-robot-data/robots/ur_description/meshes/ur5/visual/"
                              f"{_UR5_MESHES[link]}.dae")
        vertices, faces = policy.triangles(path)
        assert mesh.source_triangles == len(faces)
        size = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
        mine = mesh.vertices()
        # the same placement in the link as the file's mesh, after the stored coordinates' own transform
        np.testing.assert_allclose(item.link_T_visual @ np.linalg.inv(mesh.mesh_T_stored), full[link].link_T_visual,
                                   atol=1e-12)
        np.testing.assert_allclose(mine.min(axis=0), vertices.min(axis=0), atol=0.01 * size)
        np.testing.assert_allclose(mine.max(axis=0), vertices.max(axis=0), atol=0.01 * size)
        worst[link] = _hausdorff(mine, mesh.faces.astype(np.int64), vertices, faces, rng) / size
    assert max(worst.values()) < 0.015, worst
    # the test can fail: a much smaller budget leaves the surface farther away
    coarse = lean_mesh(vertices, faces, 200)
    assert _hausdorff(coarse.vertices(), coarse.faces.astype(np.int64), vertices, faces, rng) > 0.015 * size


def _hausdorff(vertices_a, faces_a, vertices_b, faces_b, rng) -> float:
    """The symmetric distance between two triangle surfaces, estimated by sampling (see above)."""
    from scipy.spatial import cKDTree

    a, b = (_surface_points(v, f, 2000, rng) for v, f in ((vertices_a, faces_a), (vertices_b, faces_b)))
    dense_a, dense_b = (cKDTree(_surface_points(v, f, 100_000, rng))
                        for v, f in ((vertices_a, faces_a), (vertices_b, faces_b)))
    return float(max(dense_b.query(a)[0].max(), dense_a.query(b)[0].max()))


_UR5_MESHES = {"base_link": "base", "shoulder_link": "shoulder", "upper_arm_link": "upperarm",
               "forearm_link": "forearm", "wrist_1_link": "wrist1", "wrist_2_link": "wrist2",
               "wrist_3_link": "wrist3"}


def test_a_mesh_file_used_twice_is_simplified_once(tmp_path):
    urdf = paper_sharing_a_mesh(tmp_path, subdivisions=4)
    scene = build_robot_scene(load_servicer(urdf), mesh_budget=500)
    by_link = {v.link: v.geometry for v in scene.visuals}
    assert by_link["link1"] is by_link["link2"]
    assert by_link["link1"].source_triangles == 5120 and 450 <= by_link["link1"].n_triangles <= 500


@pytest.mark.parametrize("budget", [0, -5, 2.5, True])
def test_mesh_budget_must_be_a_positive_whole_number(paper_urdf, budget):
    with pytest.raises(ValueError, match="mesh_budget"):
        build_robot_scene(load_servicer(paper_urdf), mesh_budget=budget)


def test_resolve_mesh_path_variants(tmp_path):
    pkg = tmp_path / "share" / "my_pkg" / "meshes"
    pkg.mkdir(parents=True)
    mesh = pkg / "a.stl"
    mesh.write_text(_TRIANGLE_STL)
    urdf = tmp_path / "elsewhere" / "robot.urdf"
    urdf.parent.mkdir()
    assert resolve_mesh_path("package://my_pkg/meshes/a.stl", urdf, [tmp_path / "share"]) == mesh
    assert resolve_mesh_path("package://my_pkg/meshes/a.stl", urdf) is None
    # outside the URDF's folder: only with the folder given (--mesh-dir), or in a ROS package
    assert resolve_mesh_path(f"file://{mesh}", urdf) is None
    assert resolve_mesh_path(f"file://{mesh}", urdf, mesh_dirs=[pkg]) == mesh
    assert resolve_mesh_path("../share/my_pkg/meshes/a.stl", urdf) is None
    # a package.xml alone does not make a folder elsewhere on disk a root; naming it does
    (tmp_path / "share" / "my_pkg" / "package.xml").write_text("<package/>")
    assert resolve_mesh_path("../share/my_pkg/meshes/a.stl", urdf) is None
    assert resolve_mesh_path("../share/my_pkg/meshes/a.stl", urdf,
                             [f"my_pkg={tmp_path / 'share' / 'my_pkg'}"]) == mesh.resolve()
    # A URDF inside the package finds it as its own package.
    inner = tmp_path / "share" / "my_pkg" / "urdf" / "r.urdf"
    inner.parent.mkdir()
    assert resolve_mesh_path("package://my_pkg/meshes/a.stl", inner) == mesh