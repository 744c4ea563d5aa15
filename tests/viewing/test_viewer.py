"""Tests of the viewer: scene geometry, HTML export, live server, headless browser.

The HTML files are parsed here independently of the library (a regex, base64 and
msgpack) to check that the animation puts the contact frame and the links where
Pinocchio says they are. The browser tests open the pages in headless Chromium over the
DevTools protocol; they skip only where /usr/bin/chromium is not installed.
"""

from __future__ import annotations

import base64
import io
import json
import re
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from support.headless import CHROMIUM, HeadlessChromium
from support.viewer_motions import panda_circle, ums2_sliding

from vsc_force.exceptions import InvalidInput, UnknownFrame, VscForceError
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Cylinder, Plane, Sphere
from vsc_force.viewing.html_export import page_html
from vsc_force.viewing.meshcat_server import LocalMeshcatServer
from vsc_force.viewing.motion import ContactMotion
from vsc_force.viewing.player import play, render_html
from vsc_force.viewing.robot_geometry import MissingMeshWarning, display_geometry
from vsc_force.viewing.shapes import arrow_poses, plane_slab

HAS_CHROMIUM = Path(CHROMIUM).is_file()
needs_chromium = pytest.mark.skipif(not HAS_CHROMIUM,
                                    reason=f"headless browser test: {CHROMIUM} not installed "
                                           "(apt-get install chromium)")
ROOT = "/meshcat/vsc_force"
ROBOT_NODES = f"{ROOT}/robot/"
MESH_COUNT_JS = (
    "(() => { let n = 0, v = 0; viewer.scene_tree.find(['meshcat', 'vsc_force', 'robot', "
    "'visuals']).object.traverse(o => { if (o.isMesh) { n++; "
    "v += o.geometry.attributes.position.count; } }); return [n, v]; })()")
CLOCK_JS = "document.getElementById('vsc-clock').textContent"


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def ums2_run():
    return ums2_sliding(duration=4.0, rate=1000.0)


@pytest.fixture(scope="module")
def panda_run():
    return panda_circle(duration=2.0, rate=100.0)


@pytest.fixture(scope="module")
def ums2_html(ums2_run, tmp_path_factory):
    run = ums2_run
    path = tmp_path_factory.mktemp("html") / "ums2.html"
    return render_html(run.robot, run.frame, run.t, run.q, path, **run.arrays())


@pytest.fixture(scope="module")
def panda_html(panda_run, tmp_path_factory):
    run = panda_run
    path = tmp_path_factory.mktemp("html") / "panda.html"
    return render_html(run.robot, run.frame, run.t, run.q, path, **run.arrays())


@pytest.fixture(scope="module")
def browser():
    if not HAS_CHROMIUM:
        pytest.skip(f"headless browser test: {CHROMIUM} not installed")
    with HeadlessChromium(width=960, height=640) as chromium:
        yield chromium


# ---------------------------------------------------------------------------- helpers
_COMMANDS = re.compile(r'(<script type="application/json" id="vsc-commands">)(.*?)(</script>)',
                       re.S)


def page_commands(path: Path) -> list[dict]:
    """The meshcat commands embedded in one of our HTML pages, decoded."""
    block = _COMMANDS.search(path.read_text(encoding="utf-8")).group(2)
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(block)]


def without_robot(path: Path, out: Path) -> Path:
    """The same page with the robot's objects removed (the "empty viewer" reference)."""
    text = path.read_text(encoding="utf-8")
    block = _COMMANDS.search(text).group(2)
    kept = [c for c in json.loads(block)
            if not umsgpack.unpackb(base64.b64decode(c)).get("path", "").startswith(
                ROBOT_NODES)]
    out.write_text(_COMMANDS.sub(lambda m: m.group(1) + json.dumps(kept) + m.group(3), text),
                   encoding="utf-8")
    return out


def animation_clips(commands: list[dict]) -> tuple[dict, dict]:
    """(path -> clip, options) of the page's set_animation command."""
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in anim["animations"]}, anim["options"]


def track(clip: dict, name: str) -> tuple[np.ndarray, np.ndarray]:
    (tr,) = [t for t in clip["tracks"] if t["name"] == name]
    times = np.array([k["time"] for k in tr["keys"]]) / clip["fps"]
    return times, np.array([k["value"] for k in tr["keys"]])


def changed_fraction(png_a: bytes, png_b: bytes, threshold: int = 24) -> float:
    """Fraction of pixels whose colour differs by more than ``threshold`` in a channel."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png_a)).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(io.BytesIO(png_b)).convert("RGB"), dtype=int)
    assert a.shape == b.shape
    return float(np.mean(np.abs(a - b).max(axis=2) > threshold))


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    return np.array(pin.Quaternion(R).coeffs())


def same_rotation(q1: np.ndarray, q2: np.ndarray, tol: float = 1e-6) -> bool:
    return abs(abs(float(np.dot(q1, q2))) - 1.0) < tol


# ---------------------------------------------------------------------------- arrays
def test_frame_indices_decimate_to_the_frame_rate(ums2_run):
    motion = ContactMotion.from_arrays(ums2_run.robot, "tool", ums2_run.t, ums2_run.q)
    idx = motion.frame_indices(30.0)
    assert len(idx) == 121 and idx[0] == 0 and idx[-1] == len(motion.t) - 1
    np.testing.assert_allclose(np.diff(motion.t[idx]), 1 / 30, atol=1e-3)
    sparse = ContactMotion.from_arrays(ums2_run.robot, "tool", ums2_run.t[::200],
                                       ums2_run.q[::200])
    np.testing.assert_array_equal(sparse.frame_indices(30.0), np.arange(len(sparse.t)))
    np.testing.assert_allclose(motion.contact_points[:, :2], ums2_run.q[:, ::-1])


def test_bad_arrays_raise_library_errors(ums2_run, tmp_path):
    run = ums2_run
    with pytest.raises(InvalidInput, match=r"q must have shape"):
        render_html(run.robot, "tool", run.t, run.q[:, :1], tmp_path / "x.html")
    with pytest.raises(InvalidInput, match=r"force must have shape"):
        render_html(run.robot, "tool", run.t, run.q, tmp_path / "x.html", force=run.force[:5])
    with pytest.raises(InvalidInput, match="non-decreasing"):
        render_html(run.robot, "tool", run.t[::-1], run.q, tmp_path / "x.html")
    with pytest.raises(UnknownFrame, match="'tool'"):
        render_html(run.robot, "tip", run.t, run.q, tmp_path / "x.html")
    with pytest.raises(VscForceError, match="speed"):
        play(run.robot, "tool", run.t, run.q, speed=0.0, wait_for_browser=False)
    with pytest.raises(VscForceError, match="frame rate"):
        render_html(run.robot, "tool", run.t, run.q, tmp_path / "x.html", fps=0.0)
    assert not (tmp_path / "x.html").exists()


# ---------------------------------------------------------------------------- shapes
def test_plane_slab_face_lies_on_the_plane_and_covers_the_region():
    plane = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])
    y = np.linspace(-0.3, 0.3, 7)
    region = np.column_stack([0.3 * y, y, 0 * y])
    box, T = plane_slab(plane, region, np.array([0.0, 1.0, 0.0]), thickness=0.02)
    w, h, d = box.lengths
    n = plane.normal / np.linalg.norm(plane.normal)
    np.testing.assert_allclose(T[:3, 2], n, atol=1e-12)  # box z axis = normal
    for sx in (-1, 1):
        for sy in (-1, 1):  # corners of the robot-side face are on the plane
            corner = T @ np.array([sx * w / 2, sy * h / 2, -d / 2, 1.0])
            assert abs(plane.value(corner[:3])) < 1e-12
    local = (region - T[:3, 3]) @ T[:3, :3]
    assert np.all(np.abs(local[:, 0]) < w / 2) and np.all(np.abs(local[:, 1]) < h / 2)


def test_arrow_ends_at_the_contact_point_with_one_cm_per_newton():
    tip = np.array([0.1, -0.2, 0.3])
    force = np.array([12.0, -5.0, 3.0])
    shaft, head = arrow_poses(tip, 0.01 * force, radius=0.005, head_length=0.03)
    u = force / np.linalg.norm(force)
    R = pin.Quaternion(head.quaternion[3], *head.quaternion[:3]).matrix()
    np.testing.assert_allclose(R[:, 1], u, atol=1e-12)  # three.js cylinders run along y
    np.testing.assert_allclose(head.position + 0.5 * head.scale[1] * u, tip, atol=1e-12)
    tail = shaft.position - 0.5 * shaft.scale[1] * u
    np.testing.assert_allclose(tip - tail, 0.01 * force, atol=1e-12)
    assert arrow_poses(tip, np.full(3, np.nan), radius=0.005, head_length=0.03) is None


# ---------------------------------------------------------------------------- HTML
def test_ums2_html_is_small_and_self_contained(ums2_html):
    size = ums2_html.stat().st_size
    assert size <= 5_000_000, f"4 s UMS-2 HTML is {size / 1e6:.2f} MB (limit 5 MB)"
    text = ums2_html.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\ssrc=|<link[^>]*\shref=|<img[^>]*\ssrc=", text)
    assert "MeshCat.Viewer" in text and "UMS-2 sliding" in text


@pytest.mark.parametrize("name", ["ums2", "panda"])
def test_animation_puts_the_tool_and_links_where_pinocchio_says(name, request):
    run = request.getfixturevalue(f"{name}_run")
    commands = page_commands(request.getfixturevalue(f"{name}_html"))
    clips, options = animation_clips(commands)
    assert options["play"] is True and options["repetitions"] == float("inf")
    times, positions = track(clips[f"{ROOT}/contact_frame"], ".position")
    _, quaternions = track(clips[f"{ROOT}/contact_frame"], ".quaternion")
    duration = run.t[-1] - run.t[0]
    assert len(times) == round(duration * 30) + 1
    np.testing.assert_allclose(times[[0, -1]], [0.0, duration], atol=1e-12)
    # every animated node shares the same key times (one duration for all clips)
    for clip in clips.values():
        for tr in clip["tracks"]:
            key_times = np.array([k["time"] for k in tr["keys"]]) / clip["fps"]
            assert key_times[0] == 0.0 and abs(key_times[-1] - duration) < 1e-12

    link, geometry = {"ums2": ("carriage", "carriage_0"),
                      "panda": ("panda_link5", "panda_link5_0")}[name]
    gobj = run.robot.visual_model.geometryObjects[
        run.robot.visual_model.getGeometryId(geometry)]
    link_times, link_positions = track(clips[f"{ROOT}/robot/visuals/{geometry}"], ".position")
    _, link_quaternions = track(clips[f"{ROOT}/robot/visuals/{geometry}"], ".quaternion")
    np.testing.assert_array_equal(link_times, times)
    for k in np.linspace(0, len(times) - 1, 6).astype(int):
        i = int(np.argmin(np.abs(run.t - run.t[0] - times[k])))
        assert abs(run.t[i] - run.t[0] - times[k]) < 1e-9
        tool = run.robot.frame_placement(run.q[i], run.frame)
        np.testing.assert_allclose(positions[k], tool.translation, atol=1e-9)
        assert same_rotation(quaternions[k], quaternion_xyzw(tool.rotation))
        body = run.robot.frame_placement(run.q[i], link) * gobj.placement
        np.testing.assert_allclose(link_positions[k], body.translation, atol=1e-9)
        assert same_rotation(link_quaternions[k], quaternion_xyzw(body.rotation))


def test_force_arrow_animation_follows_the_force(ums2_run, ums2_html):
    clips, _ = animation_clips(page_commands(ums2_html))
    times, head = track(clips[f"{ROOT}/force/measured/head"], ".position")
    _, head_scale = track(clips[f"{ROOT}/force/measured/head"], ".scale")
    _, shaft = track(clips[f"{ROOT}/force/measured/shaft"], ".position")
    _, shaft_scale = track(clips[f"{ROOT}/force/measured/shaft"], ".scale")
    for k in (0, len(times) // 2, len(times) - 1):
        i = int(np.argmin(np.abs(ums2_run.t - times[k])))
        f = ums2_run.force[i]
        u = f / np.linalg.norm(f)
        np.testing.assert_allclose(head[k] + 0.5 * head_scale[k][1] * u,
                                   ums2_run.contact_points[i], atol=1e-9)
        length = shaft_scale[k][1] + head_scale[k][1]
        np.testing.assert_allclose(length, 0.01 * np.linalg.norm(f), rtol=1e-9)
        np.testing.assert_allclose(shaft[k] - 0.5 * shaft_scale[k][1] * u,
                                   ums2_run.contact_points[i] - 0.01 * f, atol=1e-9)


def test_surfaces_are_drawn_solid_and_translucent(ums2_html):
    objects = {c["path"]: c["object"] for c in page_commands(ums2_html)
               if c["type"] == "set_object"}
    (true_path,) = [p for p in objects if p.startswith(f"{ROOT}/surfaces/true/")]
    (est_path,) = [p for p in objects if p.startswith(f"{ROOT}/surfaces/estimated/")]
    assert objects[true_path]["materials"][0]["opacity"] == 1.0
    assert 0.0 < objects[est_path]["materials"][0]["opacity"] < 1.0
    assert objects[true_path]["geometries"][0]["type"] == "BoxGeometry"


def test_spheres_and_cylinders_render(ums2_run, tmp_path):
    run = ums2_run
    path = render_html(run.robot, run.frame, run.t[::100], run.q[::100], tmp_path / "s.html",
                       true_surfaces=[Sphere([0.5, 0.0, 0.0], 0.4)],
                       estimated_surfaces=[Cylinder([0.6, 0.0, 0.0], [0, 0, 1], 0.5,
                                                    side="inside")])
    objects = {c["path"]: c["object"] for c in page_commands(path) if c["type"] == "set_object"}
    kinds = {p.rsplit("/", 1)[-1]: o["geometries"][0]["type"] for p, o in objects.items()
             if "/surfaces/" in p}
    assert kinds == {"0_sphere": "SphereGeometry", "0_cylinder": "CylinderGeometry"}


# ---------------------------------------------------------------------------- fallbacks
def test_missing_mesh_files_fall_back_with_a_warning_naming_them(ums2_run, tmp_path):
    base = Robot.load("ums2")
    visual = base.visual_model.copy()
    arm = visual.geometryObjects[visual.getGeometryId("arm_0")]
    arm.meshPath = str(tmp_path / "meshes" / "arm_link.stl")  # a mesh that is not there
    robot = Robot(model=base.model, name="ums2-missing", visual_model=visual,
                  collision_model=base.collision_model)
    with pytest.warns(MissingMeshWarning, match=r"arm_link\.stl") as record:
        geometry = display_geometry(robot, "tool")
    assert "simple shapes" in str(record[0].message)
    names = [g.name for g in geometry.geometryObjects]
    assert "arm_0" not in names and "carriage_0" in names and "reach_joint" in names
    run = ums2_run
    with pytest.warns(MissingMeshWarning):
        path = render_html(robot, "tool", run.t[::100], run.q[::100], tmp_path / "m.html")
    assert path.stat().st_size > 0


def test_missing_panda_mesh_is_replaced_by_its_collision_mesh(panda_run, tmp_path):
    base = panda_run.robot
    visual = base.visual_model.copy()
    link3 = visual.geometryObjects[visual.getGeometryId("panda_link3_0")]
    link3.meshPath = str(tmp_path / "gone" / "link3.dae")
    robot = Robot(model=base.model, name="panda", visual_model=visual,
                  collision_model=base.collision_model)
    with pytest.warns(MissingMeshWarning, match=r"gone/link3\.dae.*collision geometry for "
                                                r"joints \['panda_joint3'\]"):
        geometry = display_geometry(robot, "panda_hand_tcp")
    names = [g.name for g in geometry.geometryObjects]
    assert "panda_link3_0" not in names and "panda_link3_0_collision" in names
    assert len(names) == len(visual.geometryObjects)


def test_unloadable_urdf_meshes_are_named_and_replaced_by_simple_shapes(tmp_path):
    urdf = (Path(__file__).resolve().parents[2] / "robots" / "ums2.urdf").read_text()
    urdf = urdf.replace('<cylinder radius="0.025" length="0.5"/>',
                        '<mesh filename="package://nowhere/arm.stl"/>')
    (tmp_path / "broken.urdf").write_text(urdf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the loader's own warning
        robot = Robot.load(tmp_path / "broken.urdf")
    assert robot.visual_model is None
    with pytest.warns(MissingMeshWarning, match=r"package://nowhere/arm\.stl"):
        geometry = display_geometry(robot, "tool")
    names = [g.name for g in geometry.geometryObjects]
    assert names == ["lift_joint", "reach_joint"]  # a sphere per joint (rods have no length)


# ---------------------------------------------------------------------------- live
def _listening_ports() -> dict[int, set[str]]:
    out: dict[int, set[str]] = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A":  # LISTEN
                address, port = fields[1].split(":")
                out.setdefault(int(port, 16), set()).add(address)
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").is_file(), reason="needs Linux /proc/net/tcp")
def test_meshcat_server_listens_on_localhost_only():
    with LocalMeshcatServer() as server:
        ports = [int(server.zmq_url.rsplit(":", 1)[1]),
                 int(server.web_url.split(":")[2].split("/")[0])]
        listening = _listening_ports()
        for port in ports:
            assert listening.get(port) == {"0100007F"}, (port, listening.get(port))


def test_play_streams_the_run_at_real_time_times_speed(ums2_run, monkeypatch):
    """Pacing judged from the frames' own timestamps, not from the call's wall time.

    Each drawn frame is stamped (the player's clock); a frame is never drawn before it is
    due, (t_i - t_0)/speed after the start, frames come in order, the first and the last
    are drawn, and a skipped frame was skipped because its successor was already due. A
    slow or loaded machine can only make frames late (and skipped), never early.
    """
    import types

    import meshcat

    from vsc_force.viewing import player

    run = ums2_run
    clock: list[float] = []
    stamps: list[tuple[float, int]] = []
    real_draw = player._draw_sample

    def perf_counter():
        clock.append(time.perf_counter())
        return clock[-1]

    def draw(scene, motion, i, trace=True):
        if clock:   # during play_frames (the first frame is drawn before it starts)
            stamps.append((time.perf_counter() - clock[0], i))
        return real_draw(scene, motion, i, trace=trace)

    monkeypatch.setattr(player, "time", types.SimpleNamespace(perf_counter=perf_counter,
                                                              sleep=time.sleep))
    monkeypatch.setattr(player, "_draw_sample", draw)
    speed = 8.0
    with LocalMeshcatServer() as server:
        vis = meshcat.Visualizer(zmq_url=server.zmq_url)
        play(run.robot, run.frame, run.t, run.q, viewer=vis, speed=speed,
             wait_for_browser=False, **run.arrays())
        scene = vis.static_html()
    indices = ContactMotion.from_arrays(run.robot, run.frame, run.t, run.q).frame_indices(
        30.0 / speed)
    due = (run.t[indices] - run.t[indices[0]]) / speed
    drawn = [i for _, i in stamps]
    assert drawn[0] == indices[0] and drawn[-1] == indices[-1]
    assert drawn == sorted(drawn) and set(drawn) <= set(indices.tolist())
    position = {int(i): k for k, i in enumerate(indices)}
    for stamp, i in stamps:
        assert stamp >= due[position[i]] - 1e-6, (stamp, due[position[i]])  # never early
    assert len(drawn) >= 2
    for k, i in enumerate(indices[:-1]):   # a frame skipped: its successor was due
        if int(i) not in drawn:
            later = [stamp for stamp, j in stamps if j > i]
            assert later and later[0] >= due[k + 1] - 1e-6
    blobs = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', scene)
    transforms = {}
    for blob in blobs:
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command["type"] == "set_transform":
            transforms[command["path"]] = np.array(command["matrix"]).reshape(4, 4).T
    final = run.robot.frame_placement(run.q[-1], run.frame)
    np.testing.assert_allclose(transforms[f"{ROOT}/contact_frame"], final.homogeneous,
                               atol=1e-9)


# ---------------------------------------------------------------------------- browser
@needs_chromium
def test_headless_report_catches_javascript_errors(browser, tmp_path):
    page = tmp_path / "broken.html"
    page.write_text("<html><body><script>console.error('bad thing'); window.vscReady = true;"
                    "setTimeout(() => { throw new Error('boom'); }, 0);</script></body></html>")
    report = browser.open(page, frames=5)
    assert any("bad thing" in e for e in report.errors)
    assert any("boom" in e for e in report.errors)


@needs_chromium
@pytest.mark.parametrize("name", ["ums2", "panda"])
def test_html_opens_without_errors_offline_and_draws_the_robot(name, request, browser,
                                                               tmp_path):
    html = request.getfixturevalue(f"{name}_html")
    run = request.getfixturevalue(f"{name}_run")
    seek = 0.5 * float(run.t[-1] - run.t[0])
    page = browser.open(html, seek=seek, evaluate={"meshes": MESH_COUNT_JS,
                                                   "clock": CLOCK_JS})
    assert page.errors == []
    assert page.external_requests() == []
    n_geoms = len(run.robot.visual_model.geometryObjects)
    assert page.values["meshes"][0] == n_geoms and page.values["meshes"][1] > 0
    assert page.values["clock"] == f"t = {run.t[0] + seek:.3f} s"
    empty = browser.open(without_robot(html, tmp_path / "empty.html"), seek=seek,
                         evaluate={"meshes": MESH_COUNT_JS})
    assert empty.errors == [] and empty.values["meshes"] == [0, 0]
    assert changed_fraction(page.screenshot, empty.screenshot) > 0.01
    blank = tmp_path / "blank.html"  # meshcat's empty viewer, nothing sent to it
    blank.write_text(page_html([]), encoding="utf-8")
    viewer_only = browser.open(blank)
    assert viewer_only.errors == []
    assert changed_fraction(page.screenshot, viewer_only.screenshot) > 0.01


@needs_chromium
def test_live_playback_in_a_browser(ums2_run, browser):
    import meshcat

    run = ums2_run
    with LocalMeshcatServer() as server:
        vis = meshcat.Visualizer(zmq_url=server.zmq_url)
        player = threading.Thread(target=play, args=(run.robot, run.frame, run.t, run.q),
                                  kwargs={"viewer": vis, "speed": 4.0, **run.arrays()},
                                  daemon=True)
        player.start()  # waits for the browser, then plays for 1 s
        try:
            page = browser.open(server.web_url, ready="viewer.connection.readyState === 1",
                                frames=2)
        finally:
            player.join(timeout=30)
        assert not player.is_alive()
        meshes = browser.evaluate(MESH_COUNT_JS)
        clock = browser.evaluate(
            "viewer.scene_tree.find(['Cameras', 'default', 'rotated', '<object>', "
            "'vsc_clock', '<object>']).object.material.map !== null")
    # Chromium asks the server for /favicon.ico on its own; the server has none (404)
    assert [e for e in page.errors if "favicon.ico" not in e] == []
    local = ("http://127.0.0.1:", "ws://127.0.0.1:", "data:")
    assert page.requests and all(u.startswith(local) for u in page.requests), page.requests
    assert meshes[0] == len(run.robot.visual_model.geometryObjects) and meshes[1] > 0
    assert clock is True
