"""The exported playback HTML in a real browser (headless Chromium).

Each test loads an HTML file written by :func:`ffspace.viz.playback.export_html`
with a small probe script appended.  The probe waits until the page has run
every embedded meshcat command, pauses the animation and seeks it to chosen
times, and either writes what it finds (scene tree names, world positions,
screen positions) into the DOM for ``--dump-dom``, or leaves the frozen frame
for ``--screenshot``.
"""

from __future__ import annotations

import html as html_lib
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffspace.model import load_servicer
from ffspace.trajectory import Trajectory
from ffspace.viz.playback import export_html

pytestmark = pytest.mark.browser

_WINDOW = (800, 600)
_BROWSERS = ("chromium", "chromium-browser", "google-chrome")

# Runs after meshcat's own scripts.  Counts the embedded commands as the
# viewer handles them (they arrive through asynchronous fetches of data: URLs),
# then freezes the animation at each requested time.
_PROBE = """
<script>
(function () {
  var expected = %(n_commands)d, handled = 0;
  var inner = viewer.handle_command_bytearray.bind(viewer);
  var errors = [];
  viewer.handle_command_bytearray = function (bytes) {
    try { inner(bytes); } catch (e) { errors.push(String(e)); } finally { handled++; }
  };
  var times = %(times)s, mode = "%(mode)s", zoom = %(zoom)s;
  function ffspace() {
    var node = viewer.scene_tree.children["meshcat"];
    return node && node.children["ffspace"];
  }
  function robot() {
    var node = ffspace();
    return node && node.children["robot"];
  }
  function report(out) {
    var pre = document.createElement("pre");
    pre.id = "ffspace-probe";
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  function probe() {
    var out = {handled: handled, expected: expected, errors: errors};
    try {
      var anim = viewer.animator, tree = robot();
      anim.pause();
      out.duration = anim.duration;
      out.n_actions = anim.actions.length;
      out.links = tree ? Object.keys(tree.children) : [];
      out.objects = {};
      out.vertices = {};
      for (var link of out.links) {
        var visuals = tree.children[link].children;
        out.objects[link] = Object.keys(visuals).filter(function (v) {
          var o = visuals[v].children["<object>"];
          return o !== undefined && o.object.type === "Mesh";
        });
        out.vertices[link] = out.objects[link].map(function (v) {
          return visuals[v].children["<object>"].object.geometry.attributes.position.count;
        });
      }
      out.frames = [];
      out.aspect = null;
      // the camera orbits the viewer's origin (the centre of the motion): closer by a factor zoom
      viewer.camera.position.multiplyScalar(zoom);
      for (var t of times) {
        anim.seek(t);
        // Project as on an %(width)d x %(height)d screenshot: --dump-dom gives the page
        // a shorter viewport than --screenshot does.
        viewer.set_3d_pane_size(%(width)d, %(height)d);
        viewer.camera.updateProjectionMatrix();
        viewer.scene.updateMatrixWorld(true);
        viewer.camera.updateMatrixWorld(true);
        var frame = {time: t, world: {}, screen: {}};
        for (var link of out.links) {
          var obj = tree.children[link].object;
          var p = obj.position.clone().setFromMatrixPosition(obj.matrixWorld);
          // In the /ffspace frame, which is the inertial frame.
          var w = ffspace().object.worldToLocal(p.clone());
          frame.world[link] = [w.x, w.y, w.z];
          var s = p.clone().project(viewer.camera);
          frame.screen[link] = [(s.x + 1) / 2 * %(width)d, (1 - s.y) / 2 * %(height)d];
        }
        out.frames.push(frame);
        out.aspect = viewer.camera.aspect;
      }
    } catch (e) { out.error = String(e); }
    if (mode === "dom") { report(out); }
  }
  var tries = 0;
  function poll() {
    tries++;
    // Give up after ~4 s of page time so that a broken page fails, not hangs.
    if ((handled >= expected && robot() !== undefined && document.readyState === "complete")
        || tries > 80) {
      // Two frames later the viewer has sized its canvas and rendered.
      requestAnimationFrame(function () { requestAnimationFrame(probe); });
    } else { window.setTimeout(poll, 50); }
  }
  poll();
})();
</script>
"""


def _chromium() -> str:
    for name in _BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    message = (
        "headless Chromium is needed for the playback browser test: "
        "apt-get install -y chromium chromium-driver"
    )
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(message)
    pytest.skip(message)


_FETCH_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)


def _probe_page(html_path: Path, out_path: Path, times: list[float], mode: str, zoom: float = 1.0) -> Path:
    page = html_path.read_text(encoding="utf-8")
    n_commands = len(_FETCH_COMMAND.findall(page))
    assert n_commands > 0
    assert n_commands == page.count('fetch("data:'), "unexpected command format in the HTML"
    if mode == "freeze":
        # For screenshots the embedded commands run synchronously at load
        # (the same bytes, decoded in place instead of fetched), so the frame
        # is frozen before Chromium's virtual-time budget can possibly run out.
        page = _FETCH_COMMAND.sub(
            lambda m: "viewer.handle_command_bytearray(Uint8Array.from(atob("
            f'"{m.group(1)}"), function (c) {{ return c.charCodeAt(0); }}));',
            page,
        )
        n_commands = 0
    script = _PROBE % {
        "n_commands": n_commands, "times": json.dumps(times), "mode": mode,
        "width": _WINDOW[0], "height": _WINDOW[1], "zoom": json.dumps(float(zoom)),
    }
    head, sep, tail = page.rpartition("</body>")
    assert sep, "exported HTML has no </body>"
    out_path.write_text(head + script + sep + tail, encoding="utf-8")
    return out_path


def _run_chromium(page: Path, tmp_path: Path, *action: str, budget_ms: int = 5000) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{page.stem}"
    profile.mkdir()
    args = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        f"--user-data-dir={profile}",
        f"--window-size={_WINDOW[0]},{_WINDOW[1]}",
        # Virtual time: the page's timers and fetches run as fast as the CPU allows.
        f"--virtual-time-budget={budget_ms}",
        *action,
        page.resolve().as_uri(),
    ]
    try:
        result = subprocess.run(args, capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail(f"chromium did not finish {page.name} within 120 s")
    assert result.returncode == 0, f"chromium failed ({result.returncode}): {result.stderr[-2000:]}"
    return result


def _dump_probe(page: Path, tmp_path: Path, budget_ms: int = 5000) -> dict:
    result = _run_chromium(page, tmp_path, "--dump-dom", budget_ms=budget_ms)
    match = re.search(r'<pre id="ffspace-probe">(.*?)</pre>', result.stdout, re.DOTALL)
    assert match, "the probe did not report (page did not finish its commands)"
    out = json.loads(html_lib.unescape(match.group(1)))
    assert "error" not in out, out.get("error")
    return out


def _screenshot(page: Path, tmp_path: Path, budget_ms: int = 5000) -> np.ndarray:
    from PIL import Image

    png = tmp_path / f"{page.stem}.png"
    _run_chromium(page, tmp_path, f"--screenshot={png}", budget_ms=budget_ms)
    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"), dtype=np.int16)


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


@pytest.fixture(scope="module")
def paper_html(paper, tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper_html")
    t = np.linspace(0.0, 4.0, 401)
    s = t / 4.0
    s = 3 * s**2 - 2 * s**3
    # Large joint motion with the base counter-rotating, so the arm sweeps
    # across the picture.
    q = np.column_stack([0 * t, 0 * t, -0.3 * s, 1.4 * s - 0.7, 0.9 - 1.8 * s])
    traj = Trajectory.from_arrays(paper, t, q)
    return traj, export_html(paper, traj, folder / "paper.html")


def test_scene_holds_the_robot_and_animation_matches_kinematics(paper, paper_html, tmp_path):
    traj, html_path = paper_html
    times = [0.0, 2.0, 4.0]
    out = _dump_probe(_probe_page(html_path, tmp_path / "probe.html", times, "dom"), tmp_path)
    assert out["handled"] == out["expected"]
    assert sorted(out["links"]) == ["base", "link1", "link2"]
    for link in ("base", "link1", "link2"):
        assert out["objects"][link] == ["visual_0"], out["objects"]
    assert out["n_actions"] == 3 and out["duration"] == pytest.approx(4.0)
    # The browser's link placements are Pinocchio's at those times.
    q_pin = traj.to_pinocchio(paper)
    model, data = paper.model, paper.model.createData()
    for frame in out["frames"]:
        k = int(np.argmin(np.abs(traj.t - frame["time"])))
        pin.framesForwardKinematics(model, data, q_pin[k])
        for link in ("link1", "link2"):
            expected = data.oMf[model.getFrameId(link)].translation
            np.testing.assert_allclose(frame["world"][link], expected, atol=1e-5)


def test_animation_moves_the_arm_on_screen(paper_html, tmp_path):
    _, html_path = paper_html
    start, end = 0.0, 4.0
    geometry = _dump_probe(
        _probe_page(html_path, tmp_path / "where.html", [start, end], "dom"), tmp_path
    )
    shot_start = _screenshot(_probe_page(html_path, tmp_path / "at_start.html", [start], "freeze"), tmp_path)
    shot_end = _screenshot(_probe_page(html_path, tmp_path / "at_end.html", [end], "freeze"), tmp_path)
    assert shot_start.shape == shot_end.shape == (_WINDOW[1], _WINDOW[0], 3)
    changed = np.abs(shot_start - shot_end).max(axis=2) > 40
    # The region the arm sweeps: its link origins at both times, with a margin.
    assert geometry["aspect"] == pytest.approx(_WINDOW[0] / _WINDOW[1])
    points = np.array([f["screen"][link] for f in geometry["frames"] for link in ("link1", "link2")])
    x0, y0 = np.maximum(points.min(axis=0) - 60, 0).astype(int)
    x1, y1 = np.minimum(points.max(axis=0) + 60, [_WINDOW[0], _WINDOW[1]]).astype(int)
    assert 0 <= x0 < x1 <= _WINDOW[0] and 0 <= y0 < y1 <= _WINDOW[1], "arm projected off screen"
    inside = changed[y0:y1, x0:x1].sum()
    assert inside > 500, (
        f"only {inside} pixels changed where the arm moves (box x {x0}..{x1}, y {y0}..{y1}; "
        f"{int(changed.sum())} changed in all; screenshots in {tmp_path})"
    )
    # Far from the robot (a corner of the sky) nothing changes: the difference
    # is the motion, not rendering noise.
    assert changed[:80, :80].sum() == 0
    # The picture is not blank: the robot's colours are there.
    gold = (np.abs(shot_start - np.array([217, 178, 64])).max(axis=2) < 60).sum()
    assert gold > 500, "the gold base is not visible"


def test_spatial_ur5_meshes_load_and_follow_pinocchio(erd_arm_urdfs, tmp_path):
    ur5 = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(pin.neutral(ur5.model), (41, 1))
    q[:, 0] = 0.2 * t  # the base drifts and turns about z
    angle = 0.3 * t
    q[:, 5], q[:, 6] = np.sin(angle / 2), np.cos(angle / 2)
    q[:, 7], q[:, 8], q[:, 9] = 1.0 * t, -0.5 * t, 0.8 * t
    traj = Trajectory.from_arrays(ur5, t, q)
    html_path = export_html(ur5, traj, tmp_path / "ur5.html")
    # the lean page (1.5 MB) loads far faster than the 10 MB of mesh files it replaced; the
    # budget keeps room for a busy machine (5 s ran out once in CI while another run shared the cores)
    out = _dump_probe(_probe_page(html_path, tmp_path / "ur5_probe.html", [0.0, 2.0], "dom"), tmp_path,
                      budget_ms=30000)
    assert out["handled"] == out["expected"] and out["errors"] == []
    meshes = {link for link, visuals in out["objects"].items() if visuals == ["visual_0"]}
    assert meshes == {"base_link", "shoulder_link", "upper_arm_link", "forearm_link",
                      "wrist_1_link", "wrist_2_link", "wrist_3_link"}
    model, data = ur5.model, ur5.model.createData()
    for frame, k in zip(out["frames"], (0, len(t) - 1)):
        pin.framesForwardKinematics(model, data, traj.to_pinocchio(ur5)[k])
        for link in ("forearm_link", "wrist_3_link"):
            expected = data.oMf[model.getFrameId(link)].translation
            np.testing.assert_allclose(frame["world"][link], expected, atol=1e-5)


def _robot_pixels(shot: np.ndarray) -> np.ndarray:
    """Where a screenshot is not the sky: meshcat's background is a vertical gradient, one colour a row."""
    background = np.median(shot, axis=1, keepdims=True)
    return np.abs(shot - background).max(axis=2) > 30


def test_lean_page_looks_like_the_full_mesh_page(erd_arm_urdfs, tmp_path):
    """The UR5 with meshes simplified to the default budget, against the mesh files as they are.

    Both pages are frozen at t = 1 s with the same camera, 2.5 times closer than the page's own
    (the arm then covers ~49 000 pixels, 10 % of the picture).  A pixel counts as changed when a
    channel differs by more than 40 of 255, a difference one sees side by side (antialiasing
    along an edge moves by less).  Measured, as a share of the arm's pixels: 0.08 % change at
    the default 5000 triangles per link (no difference to the eye); 0.95 % at 2000, 5.8 % at
    1000 and 19 % at 200 triangles (facets on the shoulder and elbow one sees); 11 % when the
    full-mesh arm's shoulder pans 0.02 rad (about 1 cm at the wrist).  The bound, 0.5 %, passes
    the first with a margin of six and fails all the others.
    """
    ur5 = load_servicer(erd_arm_urdfs["ur5"], base="spatial")
    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(pin.neutral(ur5.model), (41, 1))
    q[:, 7], q[:, 8], q[:, 9] = 1.0 * t, -0.5 * t, 0.8 * t
    traj = Trajectory.from_arrays(ur5, t, q)
    lean = export_html(ur5, traj, tmp_path / "lean.html")
    full = export_html(ur5, traj, tmp_path / "full.html", mesh_budget=None)
    assert lean.stat().st_size <= 2_000_000 < 5_000_000 < full.stat().st_size
    probes = {page.stem: _probe_page(page, tmp_path / f"{page.stem}_at_1s.html", [1.0], "freeze", zoom=0.4)
              for page in (lean, full)}
    shots = {name: _screenshot(probe, tmp_path) for name, probe in probes.items()}
    counts = {name: int(_robot_pixels(shot).sum()) for name, shot in shots.items()}
    for attempt in range(3):
        if min(counts.values()) >= 0.8 * max(counts.values()):
            break
        # now and then (1 run in 8 here, more under load) Chromium shows the 10 MB full-mesh
        # page at the page's own camera, before or without the probe's zoom (the arm then
        # covers ~26 000 pixels, grid included, against ~49 000): take that page again
        name = min(counts, key=counts.__getitem__)
        for leftover in tmp_path.glob(f"profile-{probes[name].stem}*"):
            shutil.rmtree(leftover)
        shots[name] = _screenshot(probes[name], tmp_path, budget_ms=5000 * (attempt + 2))
        counts[name] = int(_robot_pixels(shots[name]).sum())
    robot = _robot_pixels(shots["full"]) | _robot_pixels(shots["lean"])
    assert robot.sum() > 20_000, f"the arm covers only {robot.sum()} pixels (screenshots in {tmp_path})"
    changed = (np.abs(shots["lean"] - shots["full"]).max(axis=2) > 40).sum()
    assert changed <= 0.005 * robot.sum(), (
        f"{changed} pixels differ between the lean and the full-mesh page, of {robot.sum()} on the arm; "
        f"arm pixels per page at the first screenshot {counts} (screenshots in {tmp_path})")


def test_a_shared_mesh_is_drawn_on_both_links(tmp_path):
    from conftest import paper_sharing_a_mesh

    urdf = paper_sharing_a_mesh(tmp_path, subdivisions=3)
    servicer = load_servicer(urdf)
    t = np.linspace(0.0, 1.0, 11)
    html_path = export_html(servicer, Trajectory.from_arrays(servicer, t, np.zeros((11, 5))), tmp_path / "shared.html")
    out = _dump_probe(_probe_page(html_path, tmp_path / "shared_probe.html", [0.5], "dom"), tmp_path)
    assert out["handled"] == out["expected"] and out["errors"] == []
    assert out["vertices"]["link1"] == out["vertices"]["link2"] and out["vertices"]["link1"][0] > 100


def test_missing_chromium_fails_in_ci(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="apt-get install -y chromium"):
        _chromium()
    monkeypatch.setenv("CI", "")
    with pytest.raises(pytest.skip.Exception):
        _chromium()
