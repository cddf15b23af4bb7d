"""Tests of ffspace.viz.playback (``ffspace play`` itself: tests/test_commands_play.py)."""

from __future__ import annotations

import io
import re

import numpy as np
import pinocchio as pin
import pytest

from ffspace.errors import TrajectoryError
from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from ffspace.viz.playback import (
    animate,
    ee_positions,
    export_html,
    play_live,
    sample_configurations,
    start_visualizer,
)
from ffspace.viz.scene import build_robot_scene
from conftest import html_commands, paper_motion, paper_sharing_a_mesh


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


def _paper_link2_origin(q_min):
    """Link 2 origin from the paper's geometry (base CM at the joint origin)."""
    x, y, theta, q1, _ = q_min
    b0, l1 = 0.5, 1.0
    return np.array([
        x + b0 * np.cos(theta) + l1 * np.cos(theta + q1),
        y + b0 * np.sin(theta) + l1 * np.sin(theta + q1),
        0.0,
    ])


def _paper_ee(q_min):
    x, y, theta, q1, q2 = q_min
    return _paper_link2_origin(q_min) + 1.0 * np.array(
        [np.cos(theta + q1 + q2), np.sin(theta + q1 + q2), 0.0]
    )


@pytest.mark.parametrize("tf, fps, n_frames, last", [(4.0, 30.0, 121, 4.0), (1.01, 10.0, 12, 1.01), (0.5, 24.0, 13, 0.5)])
def test_frame_count_is_duration_times_fps(paper, tf, fps, n_frames, last):
    times_s, q_pin = sample_configurations(paper, paper_motion(paper, tf=tf), fps)
    assert len(times_s) == n_frames and q_pin.shape == (n_frames, paper.model.nq)
    assert times_s[-1] == pytest.approx(last)
    np.testing.assert_allclose(np.diff(times_s)[:-1], 1.0 / fps)


def test_animation_tracks_follow_the_paper_kinematics(paper):
    traj = paper_motion(paper)
    fps = 30.0
    animation = animate(paper, traj, fps=fps)
    clips = {path.lower(): clip for path, clip in animation.clips.items()}
    assert set(clips) == {f"/meshcat/ffspace/robot/{link}" for link in ("base", "link1", "link2")}
    clip = clips["/meshcat/ffspace/robot/link2"]
    assert clip.fps == fps
    position = clip.tracks["position"]
    quaternion = clip.tracks["quaternion"]
    assert len(position.frames) == len(quaternion.frames) == 121
    # Real time: the last key is at duration * fps frames.
    assert position.frames[-1] / fps == pytest.approx(traj.duration)
    t_rel = traj.t - traj.t[0]
    for k in (0, 37, 120):
        q_min = np.array([np.interp(k / fps, t_rel, traj.q[:, i]) for i in range(5)])
        np.testing.assert_allclose(position.values[k], _paper_link2_origin(q_min), atol=1e-9)
        # meshcat quaternions are [x, y, z, w]; link 2's yaw is theta + q1 + q2.
        qx, qy, qz, qw = quaternion.values[k]
        assert 2 * np.arctan2(qz, qw) == pytest.approx(q_min[2:].sum(), abs=1e-9)
        assert abs(qx) < 1e-12 and abs(qy) < 1e-12


def test_animation_rejects_a_mismatching_trajectory(paper, tmp_path):
    path = tmp_path / "trajectory.csv"
    path.write_text("t,q:base_x,q:base_y,q:base_theta,q:shoulder\n0,0,0,0,0\n1,0,0,0,1\n")
    with pytest.raises(TrajectoryError, match="q:elbow"):
        animate(paper, Trajectory.read_csv(path))
    with pytest.raises(TrajectoryError, match="fps"):
        sample_configurations(paper, paper_motion(paper), fps=0.0)


def test_ee_positions_match_the_paper_geometry(paper):
    traj = paper_motion(paper, n=9)
    positions = ee_positions(paper, traj.to_pinocchio(paper))
    expected = np.array([_paper_ee(q) for q in traj.q])
    np.testing.assert_allclose(positions, expected, atol=1e-12)


def test_export_html_is_self_contained_and_holds_the_scene(paper, tmp_path):
    traj = paper_motion(paper)
    path = export_html(paper, traj, tmp_path / "play.html", fps=20.0)
    assert [p.name for p in tmp_path.iterdir()] == ["play.html"]
    html = path.read_text(encoding="utf-8")
    # The viewer's JavaScript is inlined: no external scripts, styles or fetches.
    assert not re.search(r"<script[^>]+src=", html, re.IGNORECASE)
    assert not re.search(r"<link[^>]+href=", html, re.IGNORECASE)
    assert not re.search(r"""(fetch|import)\(\s*["']https?://""", html)
    assert not re.search(r"url\(\s*['\"]?https?://", html)
    assert "MeshCat.Viewer" in html and len(html) > 500_000
    # the paper's page: meshcat's viewer (0.85 MB) and a light scene
    assert path.stat().st_size <= 1_000_000
    commands = html_commands(html)
    objects = {c["path"]: c for c in commands if c["type"] == "set_object"}
    for link in ("base", "link1", "link2"):
        assert f"/meshcat/ffspace/robot/{link}/visual_0" in objects
    assert "/meshcat/ffspace/robot/base/base_triad" in objects
    assert "/meshcat/ffspace/inertial_triad" in objects
    trace = objects["/meshcat/ffspace/ee_trace"]["object"]
    points = np.frombuffer(
        # meshcat packs float32 arrays as a msgpack extension type.
        trace["geometries"][0]["data"]["attributes"]["position"]["array"].data, dtype=np.float32
    ).reshape(-1, 3)
    assert len(points) == traj.n_samples
    np.testing.assert_allclose(points[-1], _paper_ee(traj.q[-1]), atol=1e-5)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert animation["options"] == {"play": True, "repetitions": 1}
    paths = {a["path"] for a in animation["animations"]}
    assert paths == {f"/meshcat/ffspace/robot/{link}" for link in ("base", "link1", "link2")}
    reference = animate(paper, traj, fps=20.0)
    clips = {path.lower(): clip for path, clip in reference.clips.items()}
    for entry in animation["animations"]:
        assert entry["clip"]["fps"] == 20.0
        for track in entry["clip"]["tracks"]:
            # each track as two float32 arrays; every frame moves here, so 4 s at 20 fps, both ends
            times = np.frombuffer(track["times"].data, dtype=np.float32)
            values = np.frombuffer(track["values"].data, dtype=np.float32).reshape(len(times), -1)
            np.testing.assert_array_equal(times, np.arange(81))
            keys = clips[entry["path"]].tracks[track["name"].lstrip(".")]
            np.testing.assert_allclose(values, keys.values, atol=1e-6)


def test_export_html_spatial_ur5_with_meshes(erd_arm_urdfs, tmp_path):
    ur5 = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    t = np.linspace(0.0, 2.0, 51)
    q = np.tile(pin.neutral(ur5.model), (51, 1))
    q[:, 0] = 0.1 * t  # the base drifts
    q[:, 7] = 1.0 * t
    q[:, 8] = -0.5 * t
    path = export_html(ur5, Trajectory.from_arrays(ur5, t, q), tmp_path / "ur5.html")
    # 9.9 MB with the mesh files as they are; the bound is 2 MB
    assert path.stat().st_size <= 2_000_000
    commands = html_commands(path.read_text(encoding="utf-8"))
    meshes = [
        c for c in commands
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/ffspace/robot/")
        and c["path"].endswith("/visual_0") and c["object"]["geometries"][0].get("type") == "BufferGeometry"
    ]
    assert len(meshes) == len(build_robot_scene(ur5).visuals) == 7
    for command in meshes:
        position = command["object"]["geometries"][0]["data"]["attributes"]["position"]
        assert position["type"] == "Int16Array" and position["normalized"] is True


def test_a_mesh_used_by_two_links_is_stored_once(tmp_path):
    from ffspace.viz.page import SHARED_GEOMETRY_TYPE

    urdf = paper_sharing_a_mesh(tmp_path, subdivisions=3)
    servicer = load_servicer(urdf)
    html = export_html(servicer, paper_motion(servicer, n=21), tmp_path / "play.html").read_text()
    objects = {c["path"]: c["object"] for c in html_commands(html) if c["type"] == "set_object"}
    first, second = (objects[f"/meshcat/ffspace/robot/{link}/visual_0"]["geometries"] for link in ("link1", "link2"))
    assert first[0]["type"] == "BufferGeometry"
    assert second == [{"uuid": first[0]["uuid"], "type": SHARED_GEOMETRY_TYPE}]
    # both objects name the one geometry, and the page's script gives it to the second
    assert objects["/meshcat/ffspace/robot/link2/visual_0"]["object"]["geometry"] == first[0]["uuid"]
    assert f'"{SHARED_GEOMETRY_TYPE}"' in html


def test_export_html_to_missing_folder_fails_cleanly(paper, tmp_path):
    with pytest.raises(Exception, match="cannot write"):
        export_html(paper, paper_motion(paper, n=5), tmp_path / "nope" / "x.html")


def test_play_live_serves_and_stops(paper):
    out = io.StringIO()
    seen = {}

    def wait():
        # The server is up while we wait: a second one gets another port.
        other = start_visualizer()
        try:
            seen["other"] = other.url()
        finally:
            other.window.server_proc.kill()
            other.window.server_proc.wait()

    url = play_live(paper, paper_motion(paper, n=11), open_browser=False, out=out, wait=wait)
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/static/", url)
    assert url in out.getvalue()
    assert seen["other"] != url


@pytest.mark.parametrize("tf, fps", [(1e7, 30.0), (4.0, 1e7)])
def test_frame_count_is_capped_and_said(paper, tf, fps):
    from ffspace.viz.playback import MAX_FRAMES, sample_configurations

    motion = paper_motion(paper, n=2)
    motion = Trajectory(t=np.array([0.0, tf]), q=motion.q, q_names=motion.q_names)
    with pytest.warns(UserWarning, match=rf"drawing at most {MAX_FRAMES} frames"):
        times_s, q_pin = sample_configurations(paper, motion, fps)
    assert len(times_s) <= MAX_FRAMES + 1 and len(q_pin) == len(times_s)
    assert times_s[-1] == pytest.approx(tf)


def test_export_html_is_one_pass(paper, tmp_path, monkeypatch):
    """The scene built once, the trajectory checked once, each frame's placements computed once."""
    import ffspace.viz.playback as playback

    calls = {"check": 0, "scene": 0, "frames_fk": 0}
    check, build, fk = Trajectory.check_matches, playback.build_robot_scene, pin.framesForwardKinematics

    def counted(key, function):
        def wrapper(*args, **kwargs):
            calls[key] += 1
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(Trajectory, "check_matches", counted("check", check))
    monkeypatch.setattr(playback, "build_robot_scene", counted("scene", build))
    monkeypatch.setattr(pin, "framesForwardKinematics", counted("frames_fk", fk))
    export_html(paper, paper_motion(paper, tf=4.0), tmp_path / "play.html", fps=20.0)
    assert calls == {"check": 1, "scene": 1, "frames_fk": 81}
