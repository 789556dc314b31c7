"""A :class:`~pmdyn.viz.scene.Scene` in meshcat: its command objects, animations and a live viewer.

Everything here speaks meshcat's own vocabulary (``meshcat.commands.SetObject``, ``SetTransform``,
``SetProperty``, ``SetAnimation`` and ``meshcat.animation.Animation``): the same objects drive a live
:class:`LiveViewer` and the static pages of :mod:`pmdyn.viz.export`.

meshcat's scene lives under ``/meshcat``; a scene named ``srspm`` is drawn under ``/meshcat/srspm`` and its
object ``leg1/cylinder`` at ``/meshcat/srspm/leg1/cylinder`` (a group whose transform is the object's
transform relative to its parent; the geometry sits in the group's ``<object>`` child).
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import warnings
import weakref

import numpy as np

from pmdyn.errors import ParameterError

from .scene import Box, Cylinder, Prism, Sphere, Triad, homogeneous, matrix_from_quaternion, quaternion_from_matrix

__all__ = ["ROOT", "meshcat_path", "meshcat_object", "scene_commands", "camera_command", "animate",
           "animation_sample_times", "initial_local_transforms", "LiveViewer", "show"]

ROOT = "meshcat"

# three.js cylinders run along their local y axis, centred: turn y into z and lift by half the length.
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def load_meshcat():
    """The meshcat package with the submodules the scenes use (imported quietly on first use)."""
    with warnings.catch_warnings():          # zmq's DeprecationWarning at import (toolchain notes)
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.commands
        import meshcat.geometry
        import meshcat.path
        import meshcat.visualizer
    return meshcat


_meshcat = load_meshcat


def meshcat_path(scene, name=None):
    """The ``meshcat.path.Path`` of the scene root, or of one of its objects."""
    mc = _meshcat()
    parts = (ROOT, scene.name) + (tuple(name.split("/")) if name else ())
    return mc.path.Path(parts)


def _prism_mesh(prism):
    """Vertices and faces of an extruded convex polygon, each face with its own vertices (flat shading)."""
    poly = prism.polygon()
    n = len(poly)
    bottom = np.column_stack([poly, np.full(n, prism.z0)])
    top = np.column_stack([poly, np.full(n, prism.z1)])
    verts, faces = [], []

    def face(points):
        k = len(verts)
        verts.extend(points)
        faces.extend([k, k + j, k + j + 1] for j in range(1, len(points) - 1))

    face(list(top))
    face(list(bottom[::-1]))
    for j in range(n):
        j1 = (j + 1) % n
        face([bottom[j], bottom[j1], top[j1], top[j]])
    return np.array(verts), np.array(faces)


def meshcat_object(obj):
    """The meshcat ``Object`` of a scene object and its intrinsic 4x4 (the geometry's pose in the object frame).

    uuids are derived from the object name, so a scene lowers to the same bytes every time.
    """
    mc = _meshcat()
    g = mc.geometry
    geom = obj.geometry
    offset = np.eye(4)
    material = g.MeshPhongMaterial(color=int(obj.color), opacity=float(obj.opacity))
    if isinstance(geom, Box):
        mesh = g.Mesh(g.Box([float(v) for v in geom.size]), material)
    elif isinstance(geom, Sphere):
        mesh = g.Mesh(g.Sphere(float(geom.radius)), material)
    elif isinstance(geom, Cylinder):
        cyl = g.Cylinder(float(geom.length), float(geom.radius))
        cyl.radialSegments = 24
        mesh = g.Mesh(cyl, material)
        offset = homogeneous(_Y_TO_Z, [0.0, 0.0, geom.length / 2.0])
    elif isinstance(geom, Prism):
        vertices, faces = _prism_mesh(geom)
        mesh = g.Mesh(g.TriangularMeshGeometry(vertices, faces), material)
    elif isinstance(geom, Triad):
        mesh = g.triad(float(geom.scale))
    else:  # pragma: no cover - SceneObject validates the geometry
        raise ParameterError(f"unsupported geometry {geom!r}")
    mesh.uuid = f"{obj.name}#o"
    mesh.geometry.uuid = f"{obj.name}#g"
    mesh.material.uuid = f"{obj.name}#m"
    return mesh, offset


def _lower_set_object(scene, obj):
    mc = _meshcat()
    mesh, offset = meshcat_object(obj)
    cmd = mc.commands.SetObject(mesh, path=meshcat_path(scene, obj.name)).lower()
    cmd["object"]["object"]["matrix"] = [float(v) for v in offset.T.ravel()]   # three.js: column-major
    if isinstance(obj.geometry, Sphere):
        cmd["object"]["geometries"][0]["widthSegments"] = 16
        cmd["object"]["geometries"][0]["heightSegments"] = 12
    return cmd


def _to_world_view(v):
    """meshcat's camera lives in ``/Cameras/default/rotated``, which turns three.js's y-up into z-up."""
    x, y, z = (float(c) for c in v)
    return [x, z, -y]


def camera_command(scene):
    """The ``set_property`` command placing meshcat's default camera at ``scene.camera`` (lowered)."""
    mc = _meshcat()
    path = mc.path.Path(("Cameras", "default", "rotated", "<object>"))
    return mc.commands.SetProperty("position", _to_world_view(scene.camera), path).lower()


def scene_commands(scene, local=None):
    """meshcat commands (lowered dicts) that draw ``scene``: one ``set_object`` and one ``set_transform`` per object.

    ``local`` overrides the parent-relative transforms of some objects (default: the scene's own).
    """
    mc = _meshcat()
    local = local or {}
    cmds = [_lower_set_object(scene, obj) for obj in scene]
    for obj in scene:
        T = np.asarray(local.get(obj.name, obj.transform), dtype=float)
        cmds.append(mc.commands.SetTransform(T, meshcat_path(scene, obj.name)).lower())
    cmds.append(camera_command(scene))
    return cmds


def _frames_by_name(frames):
    """A dict name -> (K, 4, 4) from a dict of stacks or a sequence of per-sample dicts."""
    if isinstance(frames, dict):
        return {k: np.asarray(v, dtype=float) for k, v in frames.items()}
    frames = list(frames)
    if not frames:
        raise ParameterError("frames_per_sample is empty")
    names = list(frames[0])
    for k, f in enumerate(frames):
        if list(f) != names:
            raise ParameterError(f"sample {k} names other objects than sample 0")
    return {n: np.stack([np.asarray(f[n], dtype=float) for f in frames]) for n in names}


def animate(scene, times, frames_per_sample, *, speed=1.0, fps=None):
    """A meshcat ``Animation`` of the scene along a sampled motion.

    Parameters
    ----------
    scene : Scene
    times : array_like (K,)
        Sample times (s), increasing, e.g. ``Trajectory.t``.
    frames_per_sample : dict name -> (K, 4, 4), or sequence of K dicts name -> (4, 4)
        World transforms of the moving objects at each sample (e.g. ``srspm_frames(params, traj.pose)``).
    speed : float
        Playback speed: 1 is real time (the animation lasts ``times[-1] - times[0]`` seconds).
    fps : float, optional
        Frame rate of the clips. By default ``speed / dt`` with ``dt`` the median time step, so that the
        keyframes are the sample numbers; any value gives the same timing (a key at frame ``f`` plays at
        ``f / fps`` s).

    Returns
    -------
    meshcat.animation.Animation
        One clip per moving object with ``position`` and ``quaternion`` tracks of its transform relative to
        its parent, keyed at every sample. Play it with ``LiveViewer.play`` or export it with ``export_html``.
    """
    mc = _meshcat()
    t = np.asarray(times, dtype=float)
    frames = _frames_by_name(frames_per_sample)
    if t.ndim != 1 or len(t) < 2 or not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
        raise ParameterError("times must be a finite, strictly increasing 1-D array of at least 2 samples")
    for name, T in frames.items():
        if T.shape != (len(t), 4, 4):
            raise ParameterError(f"frames of {name!r} have shape {T.shape}, expected {(len(t), 4, 4)}")
    if not (np.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed must be positive, got {speed}")
    dt = float(np.median(np.diff(t)))
    if fps is None:
        fps = speed / dt
    elif not (np.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps must be positive, got {fps}")
    key = (t - t[0]) * fps / speed            # frame numbers; the viewer plays frame f at f / fps seconds
    key = np.where(np.abs(key - np.round(key)) < 1e-9, np.round(key), key)
    local = scene.local_transforms(frames)
    anim = mc.animation.Animation(default_framerate=fps)
    for name in frames:
        T = local[name]
        q = quaternion_from_matrix(T)
        p = T[:, :3, 3]
        clip = mc.animation.AnimationClip(fps=float(fps))
        clip.tracks["position"] = mc.animation.AnimationTrack(
            "position", "vector3", [float(k) for k in key], [[float(v) for v in row] for row in p])
        clip.tracks["quaternion"] = mc.animation.AnimationTrack(
            "quaternion", "quaternion", [float(k) for k in key], [[float(v) for v in row] for row in q])
        anim.clips[meshcat_path(scene, name)] = clip
    return anim


def animation_sample_times(animation):
    """Playback times (s) of the keyframes of a meshcat Animation (those of its first clip)."""
    clip = next(iter(animation.clips.values()))
    track = next(iter(clip.tracks.values()))
    return np.asarray(track.frames, dtype=float) / clip.fps


def initial_local_transforms(scene, animation):
    """Parent-relative transforms at the first keyframe of each animated object (dict name -> 4x4)."""
    prefix = meshcat_path(scene).entries
    out = {}
    for path, clip in animation.clips.items():
        if path.entries[:len(prefix)] != prefix:
            raise ParameterError(f"the animation drives {path.lower()}, outside scene {scene.name!r}")
        name = "/".join(path.entries[len(prefix):])
        if name not in scene:
            raise ParameterError(f"the animation drives {path.lower()}, which is not an object of the scene")
        T = np.array(scene[name].transform, dtype=float)
        tracks = clip.tracks
        if "quaternion" in tracks:
            T[:3, :3] = matrix_from_quaternion(tracks["quaternion"].values[0])[:3, :3]
        if "position" in tracks:
            T[:3, 3] = tracks["position"].values[0]
        out[name] = T
    return out


# ---------------------------------------------------------------------------------------- live viewer
# Started through this launcher, the server gets SIGKILL when the process that started it dies, even by
# SIGKILL (a Jupyter kernel stopped by nbval is killed without running atexit handlers). The launcher exits
# at once if that process is already gone, then becomes meshcat's server (execv keeps the death signal).
_LAUNCHER = (
    "import ctypes, os, signal, sys\n"
    "libc = ctypes.CDLL(None, use_errno=True)\n"
    "libc.prctl(1, signal.SIGKILL, 0, 0, 0)\n"
    "if os.getppid() != int(sys.argv[1]):\n"
    "    sys.exit(3)\n"
    "os.execv(sys.executable, [sys.executable, '-u', '-m', 'meshcat.servers.zmqserver'] + sys.argv[2:])\n"
)


def _start_server():
    """Start meshcat's zmq/tornado server like meshcat does, tied to this process's life on Linux."""
    mc = _meshcat()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.dirname(os.path.dirname(os.path.abspath(mc.__file__)))
    if sys.platform.startswith("linux"):
        args = [sys.executable, "-c", _LAUNCHER, str(os.getpid())]
    else:  # no parent-death signal: close() and atexit only
        args = [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)    # as meshcat: a notebook interrupt must not kill it
    zmq_url = web_url = None
    try:
        while zmq_url is None:
            line = proc.stdout.readline().decode("utf-8", "replace").strip()
            if line.startswith("zmq_url="):
                zmq_url = line[len("zmq_url="):]
            elif not line and proc.poll() is not None:
                err = proc.stderr.read().decode("utf-8", "replace")
                raise RuntimeError(f"the meshcat server exited with status {proc.returncode}: {err.strip()}")
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if line.startswith("web_url="):
            web_url = line[len("web_url="):]
    except BaseException:
        _stop(proc)
        raise
    return proc, zmq_url, web_url


def _stop(proc):
    if proc is not None and proc.poll() is None:
        proc.kill()
    if proc is not None:
        proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


_LIVE = weakref.WeakSet()


@atexit.register
def _close_all():
    for viewer in list(_LIVE):
        viewer.close()


class LiveViewer:
    """A live ``meshcat.Visualizer`` of a scene, with its own server process, closed by :meth:`close`.

    Use it as a context manager, or call :meth:`close` (also run at interpreter exit). On Linux the server
    also gets SIGKILL from the operating system when the thread that started it ends, however it ends: a
    Jupyter kernel stopped by nbval (``shutdown_kernel(now=True)``, a SIGKILL: no atexit handler runs) leaves
    no server behind. So start viewers from the main thread (a notebook cell runs there). In a notebook, a ``LiveViewer`` as
    the last expression of a cell shows the viewer (an iframe on the local server, which exists only while
    the kernel runs: for the book use :func:`pmdyn.viz.export.export_html` and ``embed``).

    Attributes: ``vis`` (the ``meshcat.Visualizer``), ``server_proc`` (the ``subprocess.Popen``),
    ``pid``, ``web_url``.
    """

    def __init__(self, scene, *, height=400):
        mc = _meshcat()
        self.scene = scene
        self.height = height
        self.server_proc, self.zmq_url, self.web_url = _start_server()
        self.pid = self.server_proc.pid
        _LIVE.add(self)
        try:
            # meshcat's ViewerWindow(zmq_url, start_server=False) asks the server for its web URL and opens a
            # second socket without closing the first; the URL is known already, so connect once.
            window = mc.visualizer.ViewerWindow.__new__(mc.visualizer.ViewerWindow)
            window.server_proc = self.server_proc                # where meshcat's own code looks for it
            window.zmq_url, window.web_url = self.zmq_url, self.web_url
            window.connect_zmq()
            self.vis = mc.Visualizer(window=window)
            self._send_all(scene_commands(scene))
        except BaseException:
            self.close()
            raise

    def _send_all(self, lowered):
        import umsgpack
        sock = self.vis.window.zmq_socket
        for cmd in lowered:
            sock.send_multipart([cmd["type"].encode(), cmd["path"].encode(), umsgpack.packb(cmd)])
            sock.recv()

    @property
    def closed(self):
        return self.server_proc is None or self.server_proc.poll() is not None

    def set_frames(self, frames):
        """Move the objects to one pose: ``frames`` is a dict name -> world 4x4 (e.g. ``srspm_frames(params, x)``)."""
        mc = _meshcat()
        frames = {k: np.asarray(v, dtype=float) for k, v in frames.items()}
        local = self.scene.local_transforms(frames)
        for name in frames:
            self.vis.window.send(mc.commands.SetTransform(local[name], meshcat_path(self.scene, name)))

    def play(self, animation, *, repetitions=None):
        """Play a meshcat Animation (from :func:`animate`), looping by default."""
        local = initial_local_transforms(self.scene, animation)
        mc = _meshcat()
        for name, T in local.items():
            self.vis.window.send(mc.commands.SetTransform(T, meshcat_path(self.scene, name)))
        reps = float("inf") if repetitions is None else repetitions
        self.vis.set_animation(animation, play=True, repetitions=reps)

    def _repr_html_(self):
        if self.closed:
            return "<p>(meshcat viewer closed)</p>"
        return self.vis.jupyter_cell(height=self.height).data

    def close(self):
        """Kill the server process and wait for it (idempotent)."""
        proc, self.server_proc = getattr(self, "server_proc", None), None
        if proc is not None:
            vis = getattr(self, "vis", None)
            if vis is not None:
                try:
                    vis.window.zmq_socket.close(linger=0)
                except Exception:  # noqa: BLE001 - closing a socket of a dead server must not fail close()
                    pass
            _stop(proc)
        _LIVE.discard(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    def __repr__(self):
        state = "closed" if self.closed else f"server pid {self.pid} at {self.web_url}"
        return f"<LiveViewer of {self.scene!r}, {state}>"


def show(scene, frames=None, animation=None, *, height=400):
    """Open a :class:`LiveViewer` of ``scene``, optionally at one pose (``frames``) or playing ``animation``.

    Close it with ``.close()`` or use it in a ``with`` block; it is also closed at interpreter exit.
    """
    viewer = LiveViewer(scene, height=height)
    try:
        if frames is not None:
            viewer.set_frames(frames)
        if animation is not None:
            viewer.play(animation)
    except BaseException:
        viewer.close()
        raise
    return viewer
