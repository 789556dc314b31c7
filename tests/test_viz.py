"""Tests of pmdyn.viz: the SRSPM scene and frames, meshcat animations, the serverless HTML export, still images,
the notebook iframe and the live viewer's server process. The browser check of an exported scene is in
tests/test_viz_browser.py.

The exported page is read back here with a decoder of its own (base64 -> msgpack -> meshcat commands -> scene
tree composed per sample), independent of pmdyn.viz's reader, and compared with srspm_frames.
"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
import umsgpack

from pmdyn import viz
from pmdyn.mechanisms.srspm.viz import HOME_POSE, srspm_frames, srspm_scene
from pmdyn.errors import KinematicsError, ParameterError
from pmdyn.kinematics import rotations as rt
from pmdyn.mechanisms.srspm import kinematics as kin
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
from pmdyn.simulation.simulate import Trajectory

K = 101                      # samples of the test motion (1 s at 10 ms)
SIZE_BUDGET = 200_000        # bytes per exported scene of K samples, bundle excluded
F32_TOL = 3e-6               # three.js keyframes are float32: positions of ~2 m to ~2e-7, rotations to ~1e-7


@pytest.fixture(scope="module")
def params():
    return SRSPMParameters.thesis()


@pytest.fixture(scope="module")
def motion(params):
    """A smooth 1 s motion with all six pose coordinates moving, as a simulation's Trajectory."""
    t = np.linspace(0.0, 1.0, K)
    pose = _motion_poses()
    legs = kin.ik(params, pose)[0]
    return Trajectory(t=t, pose=pose, legs=legs, energy=np.zeros(K), state=np.zeros((K, 12)),
                      formulation="synthetic", method="none")


@pytest.fixture(scope="module")
def scene(params):
    return srspm_scene(params)


@pytest.fixture(scope="module")
def frames(params, motion):
    return srspm_frames(params, motion.pose, motion.legs)


@pytest.fixture(scope="module")
def exported(tmp_path_factory, scene, motion, frames):
    directory = tmp_path_factory.mktemp("scenes")
    anim = viz.animate(scene, motion.t, frames)
    path = viz.export_html(scene, anim, directory / "motion.html", title="test motion")
    return path


# ------------------------------------------------------------------------------------ an independent reader
def _decode_page(path):
    """The meshcat commands of an exported page: (list of dicts, the page's JSON data)."""
    text = Path(path).read_text(encoding="utf-8")
    blocks = re.findall(r'<script id="pmdyn-scene" type="application/json">(.*?)</script>', text, re.S)
    assert len(blocks) == 1, "the page must hold exactly one scene data block"
    data = json.loads(blocks[0])
    handlers = {0x17: lambda ext: np.frombuffer(ext.data, dtype="<f4").astype(float)}
    cmds = [umsgpack.unpackb(base64.b64decode(c), ext_handlers=handlers) for c in data["commands"]]
    return cmds, data


def _track_arrays(track):
    """(times, values (n, width)) of a three.js track in either meshcat's keys form or typed arrays."""
    if "keys" in track:
        return (np.array([k["time"] for k in track["keys"]]), np.array([k["value"] for k in track["keys"]]))
    times = np.asarray(track["times"], dtype=float)
    return times, np.asarray(track["values"], dtype=float).reshape(len(times), -1)


def _quat_matrix(q):
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _replay(cmds, n_samples):
    """Play the commands like meshcat's viewer: world transforms (n, 4, 4) of every path, and the animation."""
    objects, local = {}, {}
    animation = None
    for cmd in cmds:
        if cmd["type"] == "set_object":
            objects[cmd["path"]] = cmd["object"]
        elif cmd["type"] == "set_transform":
            local[cmd["path"]] = np.tile(np.array(cmd["matrix"], dtype=float).reshape(4, 4).T, (n_samples, 1, 1))
        elif cmd["type"] == "set_animation":
            animation = cmd
    if animation is not None:
        for entry in animation["animations"]:
            fps = entry["clip"]["fps"]
            for track in entry["clip"]["tracks"]:
                times, values = _track_arrays(track)
                assert len(times) == n_samples, f"{entry['path']}{track['name']}: {len(times)} keys"
                T = local[entry["path"]]
                if track["name"] == ".position":
                    T[:, :3, 3] = values
                elif track["name"] == ".quaternion":
                    T[:, :3, :3] = [_quat_matrix(q) for q in values]
                else:
                    raise AssertionError(f"unexpected track {track['name']}")
                entry.setdefault("seconds", times / fps)

    def world(path):
        parts = path.strip("/").split("/")
        T = np.tile(np.eye(4), (n_samples, 1, 1))
        for k in range(1, len(parts) + 1):
            T = T @ local.get("/" + "/".join(parts[:k]), np.eye(4))
        return T

    return objects, {p: world(p) for p in objects}, animation


# ------------------------------------------------------------------------------------------ scene and frames
def test_scene_holds_every_body_and_joint(params, scene):
    expected = (["base"] + [f"base/ujoint{i}" for i in range(1, 7)]
                + [n for i in range(1, 7) for n in (f"leg{i}/cylinder", f"leg{i}/cylinder/rod")]
                + ["platform"] + [f"platform/sjoint{i}" for i in range(1, 7)])
    assert sorted(scene.names) == sorted(expected)
    assert "world" in srspm_scene(params, triad=True) and "world" not in scene
    for i in range(1, 7):
        assert scene[f"leg{i}/cylinder"].geometry.length == params.cylinder_length == 0.5
        assert scene[f"leg{i}/cylinder/rod"].geometry.length == params.rod_length == 1.5
        assert scene.parent(f"leg{i}/cylinder/rod") == f"leg{i}/cylinder"
        assert scene.parent(f"leg{i}/cylinder") is None
        assert scene.parent(f"platform/sjoint{i}") == "platform"
    # plates: hexagons through b_i (world) and a_{l,i} (platform frame)
    for plate, points in (("base", params.base_points), ("platform", params.platform_points)):
        poly = scene[plate].geometry.polygon()
        assert poly.shape == (6, 2)
        d = np.linalg.norm(poly[:, None, :] - points[None, :, :2], axis=-1)
        assert np.allclose(d.min(axis=0), 0.0, atol=1e-12), f"{plate} polygon misses a joint"
        area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        assert area2 > 0, f"{plate} polygon must be counter-clockwise"
    assert scene["base"].geometry.z1 == pytest.approx(0.0) and scene["base"].geometry.z0 < 0
    # the joint markers sit on the joints
    world = scene.world_transforms(srspm_frames(params, HOME_POSE))
    verts = kin.platform_vertices(params, HOME_POSE)
    for i in range(6):
        np.testing.assert_allclose(world[f"base/ujoint{i + 1}"][:3, 3], params.base_points[i], atol=1e-15)
        np.testing.assert_allclose(world[f"platform/sjoint{i + 1}"][:3, 3], verts[i], atol=1e-15)


def test_frames_follow_the_model(params, motion, frames):
    theta, phi, psi = kin.ik(params, motion.pose)
    R_leg = rt.rot_y(phi) @ rt.rot_x(psi)                       # (K, 6, 3, 3), the model's leg frame
    a = kin.platform_vertices(params, motion.pose)              # (K, 6, 3)
    u = kin.leg_axes(params, motion.pose)
    R = rt.cayley(motion.pose[:, 3:])
    np.testing.assert_allclose(frames["platform"][:, :3, :3], R, atol=1e-15)
    np.testing.assert_allclose(frames["platform"][:, :3, 3], motion.pose[:, :3], atol=1e-15)
    for i in range(6):
        cyl, rod = frames[f"leg{i + 1}/cylinder"], frames[f"leg{i + 1}/cylinder/rod"]
        assert cyl.shape == rod.shape == (K, 4, 4)
        np.testing.assert_allclose(cyl[:, :3, :3], R_leg[:, i], atol=1e-14)
        np.testing.assert_allclose(rod[:, :3, :3], R_leg[:, i], atol=1e-14)
        np.testing.assert_allclose(cyl[:, :3, 2], u[:, i], atol=1e-14)      # z along the leg
        np.testing.assert_allclose(cyl[:, :3, 3], np.broadcast_to(params.base_points[i], (K, 3)), atol=1e-15)
        # the rod ends at a_i: origin + rod_length * z
        np.testing.assert_allclose(rod[:, :3, 3] + params.rod_length * rod[:, :3, 2], a[:, i], atol=1e-13)
        np.testing.assert_allclose(frames[f"platform/sjoint{i + 1}"][:, :3, 3], a[:, i], atol=1e-14)
        np.testing.assert_allclose(cyl[:, 3], np.broadcast_to([0, 0, 0, 1], (K, 4)))
    # one pose gives 4x4s equal to the trajectory's rows
    one = srspm_frames(params, motion.pose[7])
    assert set(one) == set(frames)
    for name in one:
        np.testing.assert_allclose(one[name], frames[name][7], atol=1e-15)


def test_legs_argument_places_the_rod(params, motion):
    legs = motion.legs + 0.05
    f = srspm_frames(params, motion.pose, legs)
    for i in range(6):
        rod = f[f"leg{i + 1}/cylinder/rod"]
        top = rod[:, :3, 3] + params.rod_length * rod[:, :3, 2]
        np.testing.assert_allclose(np.linalg.norm(top - params.base_points[i], axis=1), legs[:, i], atol=1e-13)
    with pytest.raises(ParameterError):
        srspm_frames(params, motion.pose, motion.legs[:, :5])
    with pytest.raises(KinematicsError):
        srspm_frames(params, [0, 0, 1.1, 0, 0, np.nan])


def test_link_transform_is_the_leg_frame(params, motion, frames):
    a = kin.platform_vertices(params, motion.pose)
    for i in range(6):
        T = viz.link_transform(params.base_points[i], a[:, i])
        np.testing.assert_allclose(T, frames[f"leg{i + 1}/cylinder"], atol=1e-13)
    # any direction: z axis along the link, a proper rotation, origin at the start
    rng = np.random.default_rng(3)
    p0, p1 = rng.normal(size=(2, 50, 3))
    T = viz.link_transform(p0, p1)
    d = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1, keepdims=True)
    np.testing.assert_allclose(T[:, :3, 2], d, atol=1e-14)
    np.testing.assert_allclose(T[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2), np.broadcast_to(np.eye(3), (50, 3, 3)),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(T[:, :3, :3]), 1.0, atol=1e-14)
    np.testing.assert_allclose(T[:, :3, 3], p0)
    with pytest.raises(ParameterError):
        viz.link_transform([1, 2, 3], [1, 2, 3])


def test_quaternions_round_trip_without_sign_flips():
    from pmdyn.viz.scene import matrix_from_quaternion, quaternion_from_matrix
    rng = np.random.default_rng(5)
    c = rng.normal(size=(400, 3)) * 2.0                       # includes rotations close to pi
    R = rt.cayley(c)
    q = quaternion_from_matrix(R)
    np.testing.assert_allclose(matrix_from_quaternion(q)[:, :3, :3], R, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    # a smooth rotation through pi: consecutive quaternions stay on the same side
    ang = np.linspace(0, 2.5 * np.pi, 200)
    q = quaternion_from_matrix(rt.rot_z(ang))
    assert np.all(np.einsum("ki,ki->k", q[1:], q[:-1]) > 0.9)


# ------------------------------------------------------------------------------------------ animation
def test_animation_plays_in_real_time(scene, motion, frames):
    anim = viz.animate(scene, motion.t, frames)
    seconds = viz.meshcat_scene.animation_sample_times(anim)
    np.testing.assert_allclose(seconds, motion.t - motion.t[0], atol=1e-12)
    clips = {p.lower(): c for p, c in anim.clips.items()}
    assert set(clips) == {f"/meshcat/srspm/{n}" for n in frames}
    for clip in clips.values():
        assert set(clip.tracks) == {"position", "quaternion"}
        assert all(len(tr.frames) == K for tr in clip.tracks.values())
    slow = viz.animate(scene, motion.t, frames, speed=0.5)
    np.testing.assert_allclose(viz.meshcat_scene.animation_sample_times(slow), 2 * (motion.t - motion.t[0]),
                               atol=1e-12)
    # non-uniform samples play at their own times too
    t = np.cumsum(np.r_[0.0, np.linspace(0.005, 0.015, K - 1)])
    np.testing.assert_allclose(viz.meshcat_scene.animation_sample_times(viz.animate(scene, t, frames)), t, atol=1e-12)
    # a list of per-sample dicts is the same animation
    per_sample = [{n: T[k] for n, T in frames.items()} for k in range(K)]
    again = viz.animate(scene, motion.t, per_sample)
    assert [c.lower() for c in again.clips.values()] == [c.lower() for c in anim.clips.values()]
    for bad in (motion.t[::-1], motion.t[:10], np.r_[motion.t[:-1], np.nan]):
        with pytest.raises(ParameterError):
            viz.animate(scene, bad, frames)
    with pytest.raises(ParameterError):
        viz.animate(scene, motion.t, {"no/such/object": frames["platform"]})


# ------------------------------------------------------------------------------------------ static export
def test_export_holds_the_objects_and_every_sample(exported, scene, motion, frames):
    cmds, data = _decode_page(exported)
    objects, world, animation = _replay(cmds, K)
    root = "/meshcat/srspm/"
    assert set(objects) == {root + n for n in scene.names}, "one set_object per scene object, no other"
    # every moving object, every sample, against srspm_frames
    for name, T in frames.items():
        np.testing.assert_allclose(world[root + name], T, atol=F32_TOL, err_msg=name)
    # objects that do not move keep the scene's transform
    static = scene.world_transforms()
    for name in ("base", "base/ujoint3"):
        np.testing.assert_allclose(world[root + name], np.broadcast_to(static[name], (K, 4, 4)), atol=F32_TOL)
    # plays on load, loops, in real time
    assert animation["options"]["play"] is True and animation["options"]["repetitions"] == float("inf")
    for entry in animation["animations"]:
        np.testing.assert_allclose(entry["seconds"], motion.t - motion.t[0], atol=1e-6)
    assert data["target"] == list(scene.target)


def test_export_geometry_is_what_the_scene_says(exported, scene, params):
    cmds, _ = _decode_page(exported)
    objects, _, _ = _replay(cmds, K)
    rod = objects["/meshcat/srspm/leg1/cylinder/rod"]
    geom = rod["geometries"][0]
    assert geom["type"] == "CylinderGeometry" and geom["height"] == pytest.approx(params.rod_length)
    # three.js cylinders run along y, centred: the object matrix must put them on z from 0 to the length
    M = np.array(rod["object"]["matrix"], dtype=float).reshape(4, 4).T
    ends = M @ np.array([[0, -geom["height"] / 2, 0, 1], [0, geom["height"] / 2, 0, 1]]).T
    np.testing.assert_allclose(ends[:3].T, [[0, 0, 0], [0, 0, params.rod_length]], atol=1e-6)
    plate = objects["/meshcat/srspm/platform"]
    assert plate["geometries"][0]["type"] == "BufferGeometry"
    colors = {objects[f"/meshcat/srspm/{n}"]["materials"][0]["color"] for n in ("base", "platform", "leg1/cylinder")}
    assert len(colors) == 3


def _motion_poses():
    """The poses of the motion fixture, recomputed from scratch."""
    t = np.linspace(0.0, 1.0, K)
    w = 2 * np.pi * t
    return np.column_stack([0.15 * np.sin(w), 0.1 * np.sin(2 * w), 1.1 + 0.2 * np.sin(w + 0.3),
                            0.1 * np.sin(w), 0.08 * np.cos(w), 0.12 * np.sin(3 * w)])


def test_export_is_reproducible(exported, scene, params):
    """The same motion gives the same bytes (uuids from the names, no dates)."""
    anim = viz.animate(scene, np.linspace(0, 1, K), srspm_frames(params, _motion_poses()))
    again = viz.export_html(scene, anim, exported.with_name("again.html"), title="test motion")
    assert again.read_bytes() == exported.read_bytes()


def test_export_size_budget(exported):
    size = exported.stat().st_size
    bundle = viz.export.bundle_source().stat().st_size
    print(f"exported scene of {K} samples: {size} bytes (bundle {bundle} bytes, not included)")
    assert size < SIZE_BUDGET, f"{size} bytes for {K} samples, budget {SIZE_BUDGET}"
    assert size < bundle / 4, "the page must not inline meshcat's bundle"


def test_export_has_no_network_reference(exported):
    text = exported.read_text(encoding="utf-8")
    assert re.findall(r"[A-Za-z][A-Za-z0-9+.-]*://", text) == [], "no URL with a scheme (http, https, ws, ...)"
    assert "//" not in re.sub(r"<script id=\"pmdyn-scene\".*?</script>", "", text, flags=re.S).replace(
        "://", ""), "no protocol-relative URL"
    srcs = re.findall(r'\b(?:src|href)="([^"]*)"', text)
    assert srcs == ["data:,", "meshcat.min.js", "pmdyn-scene.js"], srcs  # the empty favicon, the shared bundle and player
    assert re.findall(r"<script\b[^>]*\bsrc=", text) == ["<script src="] * 2
    with pytest.raises(ParameterError):
        viz.export_html(srspm_scene(SRSPMParameters.thesis()), None, exported.with_name("x.html"),
                        js_url="https://example.org/meshcat.js")


def test_export_of_one_pose(tmp_path, params, scene):
    x = np.array([0.1, -0.05, 1.2, 0.05, -0.1, 0.2])
    f = srspm_frames(params, x)
    path = viz.export_html(scene, f, tmp_path / "pose.html")
    cmds, _ = _decode_page(path)
    assert "set_animation" not in {c["type"] for c in cmds}
    _, world, _ = _replay(cmds, 1)
    for name, T in f.items():
        np.testing.assert_allclose(world["/meshcat/srspm/" + name][0], T, atol=F32_TOL, err_msg=name)
    # the package's own reader sees the same commands
    assert [c["type"] for c in viz.read_commands(path)] == [c["type"] for c in cmds]
    with pytest.raises(ParameterError):
        viz.export_html(scene, f["platform"], tmp_path / "bad.html")


def test_write_bundle_copies_once(tmp_path):
    out = viz.write_bundle(tmp_path / "scenes")
    assert out == tmp_path / "scenes" / "meshcat.min.js"
    assert out.read_bytes() == viz.export.bundle_source().read_bytes()
    assert "MIT" in (tmp_path / "scenes" / "meshcat.min.js.LICENSE.txt").read_text()
    player = (tmp_path / "scenes" / viz.export.PLAYER_NAME).read_text()
    assert "MeshCat.Viewer" in player and "IntersectionObserver" in player
    assert "//" not in player, "the shared player holds no URL (nor a // comment that could hide one)"
    stamp = out.stat().st_mtime_ns
    time.sleep(0.01)
    viz.write_bundle(tmp_path / "scenes")
    assert out.stat().st_mtime_ns == stamp, "an unchanged bundle is not rewritten"


# ------------------------------------------------------------------------------------------ book and figures
def test_embed_and_book_paths(tmp_path):
    html = viz.embed("../scenes/fig6-1.html", height=420, title="Fig. 6.1").data
    m = re.fullmatch(r'<div class="pmdyn-scene-frame"><iframe class="pmdyn-scene" src="([^"]+)" title="Fig. 6.1" '
                     r'width="100%" height="420" style="[^"]*height: 420px[^"]*"></iframe></div>', html)
    assert m and m.group(1) == "../scenes/fig6-1.html"
    for bad in ("https://x.org/s.html", "/scenes/s.html", "file:///srv/scenes/s.html"):
        with pytest.raises(ParameterError):
            viz.embed(bad)
    # Sphinx copies book/_extra/* to the HTML root; a chapter book/NN.ipynb becomes book/NN.html
    assert viz.html_src("_extra/scenes/fig6-1.html") == "../scenes/fig6-1.html"
    assert viz.html_src("book/_extra/scenes/a.html", extra_dir="book/_extra", page_dir=".") == "scenes/a.html"
    with pytest.raises(ParameterError):
        viz.html_src("figures/a.png")


def test_still_image_draws_the_bodies_where_they_are(params):
    """The triangles matplotlib draws: each leg body on its segment, the plates through their joints."""
    from pmdyn.viz.still import world_triangles
    x = np.array([0.2, -0.1, 1.3, 0.1, 0.05, -0.2])
    scene = srspm_scene(params, triad=True)
    tris = {obj.name: t for obj, t in world_triangles(scene, srspm_frames(params, x))}
    assert set(tris) == set(scene.names)
    a = kin.platform_vertices(params, x)
    u = kin.leg_axes(params, x)
    for i in range(6):
        b = params.base_points[i]
        for name, start, length in ((f"leg{i + 1}/cylinder", b, params.cylinder_length),
                                    (f"leg{i + 1}/cylinder/rod", a[i] - params.rod_length * u[i], params.rod_length)):
            pts = tris[name].reshape(-1, 3) - start
            along = pts @ u[i]
            radial = np.linalg.norm(pts - along[:, None] * u[i], axis=1)
            assert along.min() == pytest.approx(0.0, abs=1e-12) and along.max() == pytest.approx(length, abs=1e-12)
            assert radial.max() == pytest.approx(scene[name].geometry.radius, rel=1e-9)
    top = tris["platform"].reshape(-1, 3)
    for corner in a:
        assert np.min(np.linalg.norm(top - corner, axis=1)) < scene["platform"].geometry.z1 + 1e-12
    np.testing.assert_allclose(tris["world"][:, 0], 0.0)
    np.testing.assert_allclose(tris["world"][:, 1], 0.5 * np.eye(3))


def test_still_image(tmp_path, params, scene):
    from matplotlib.image import imread
    a = viz.still_image(scene, srspm_frames(params, HOME_POSE), tmp_path / "home.png", dpi=60)
    b = viz.still_image(scene, srspm_frames(params, [0.3, 0.2, 1.5, 0.2, 0.0, 0.3]), tmp_path / "moved.png", dpi=60)
    ia, ib = imread(a), imread(b)
    assert ia.shape == ib.shape and ia.shape[0] > 100
    orange = np.array([0xD9, 0x89, 0x2B]) / 255                # the cylinders, shaded
    hue = ia[..., :3] / np.maximum(ia[..., :3].max(axis=-1, keepdims=True), 1e-9)
    assert np.sum(np.linalg.norm(hue - orange / orange.max(), axis=-1) < 0.1) > 50, "no cylinder drawn"
    assert np.mean(np.abs(ia - ib)) > 1e-3, "two poses gave the same picture"
    s1 = viz.still_image(scene, None, tmp_path / "s1.svg")
    s2 = viz.still_image(scene, None, tmp_path / "s2.svg")
    assert s1.read_bytes() == s2.read_bytes(), "svg output must be reproducible"
    urls = set(re.findall(rb"https?://[^\s\"'<>]+", s1.read_bytes()))        # only the SVG/XLink namespaces and DTD
    assert urls == {b"http://www.w3.org/2000/svg", b"http://www.w3.org/1999/xlink",
                    b"http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd"}, urls


# ------------------------------------------------------------------------------------------ live viewer
def _process_gone(pid, timeout=5.0):
    """True once pid does not exist or is a zombie (killed, waiting for its new parent to reap it)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            os.kill(pid, 0)
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[0] == "Z":
                    return True
        except (ProcessLookupError, FileNotFoundError):
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


def _port_open(url):
    parts = urlsplit(url)
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((parts.hostname, parts.port)) == 0


def test_live_viewer_close_stops_the_server(scene, params):
    with viz.show(scene, frames=srspm_frames(params, HOME_POSE)) as viewer:
        pid, url = viewer.pid, viewer.web_url
        os.kill(pid, 0)                                          # running
        assert viewer.vis.window.server_proc.pid == pid
        assert _port_open(url)
        assert url in viewer._repr_html_()
        viewer.play(viz.animate(scene, np.linspace(0, 1, 5), srspm_frames(params, np.tile(HOME_POSE, (5, 1)))))
    assert viewer.closed
    with pytest.raises(ProcessLookupError):                      # killed and reaped by close()
        os.kill(pid, 0)
    assert not _port_open(url)
    viewer.close()                                               # idempotent
    other = viz.show(scene)
    other.close()
    assert _process_gone(other.pid, timeout=0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux only")
def test_live_viewer_server_dies_with_a_killed_kernel():
    """nbval stops a kernel with SIGKILL (shutdown_kernel(now=True)): no atexit runs, the server must still go."""
    code = ("from pmdyn import viz\nfrom pmdyn.mechanisms.srspm.parameters import SRSPMParameters\n"
            "from pmdyn.mechanisms.srspm.viz import srspm_scene\n"
            "v = viz.show(srspm_scene(SRSPMParameters.thesis()))\nprint(v.pid, flush=True)\n"
            "import time\ntime.sleep(60)\n")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        line = child.stdout.readline().decode().strip()
        assert line.isdigit(), f"child printed {line!r}; stderr: {child.stderr.read().decode()[-2000:]}"
        pid = int(line)
        os.kill(pid, 0)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
        child.stdout.close()
        child.stderr.close()
    gone = _process_gone(pid)
    if not gone:
        os.kill(pid, signal.SIGKILL)                             # leave no orphan behind a failing test
    assert gone, f"meshcat server {pid} survived its killed parent"
