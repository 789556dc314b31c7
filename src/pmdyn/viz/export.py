"""Static 3D scenes for the book: standalone HTML pages that replay meshcat commands without a server.

meshcat's ``Visualizer.static_html()`` asks the server for its scene tree and writes a page that inlines the
viewer bundle (``main.min.js``, about 850 KB) and replays each stored command: ``set_object``,
``set_transform``, ``set_property``, ``set_animation``, each a msgpack blob handed to
``viewer.handle_command_bytearray``. :func:`export_html` writes the same commands without a server into a
page that loads ONE shared copy of the bundle (:func:`write_bundle` puts it next to the pages), so a scene
costs a few tens of KB (about 65 KB for the SRSPM over 101 samples). These changes keep it small and
reproducible, all in forms the viewer reads natively:

* uuids derived from the object names (meshcat draws random ones), so the same input gives the same bytes;
* animation tracks are given as three.js ``times`` / ``values`` Float32Arrays (msgpack ext type 0x17, which
  meshcat's msgpack-lite decodes) instead of meshcat's list of ``{time, value}`` maps, and a track that does
  not change over the motion is dropped (its value is the initial ``set_transform``);
* floats are packed in single precision. three.js keeps keyframes in Float32Arrays and WebGL draws in float32,
  so the browser loses nothing; numerically a transform is exact to ~1e-7 (relative).

The animation plays on load and loops while the scene is on screen (the shared replay script
``pmdyn-scene.js`` pauses it out of view and under "prefers-reduced-motion"); meshcat's "Open Controls" panel has play / pause / reset and the time
slider (Animations > default).
"""

from __future__ import annotations

import base64
import html
import json
import os
import posixpath
import re
from pathlib import Path

import numpy as np

from pmdyn.errors import ParameterError

from .meshcat_scene import initial_local_transforms, load_meshcat, scene_commands

__all__ = ["write_bundle", "export_html", "read_commands", "embed", "html_src", "BUNDLE_NAME", "PLAYER_NAME", "bundle_source"]

BUNDLE_NAME = "meshcat.min.js"
#: the replay script every scene page shares (packaged beside this module, copied by :func:`write_bundle`)
PLAYER_NAME = "pmdyn-scene.js"
_PLAYER_SOURCE = Path(__file__).with_name("scene_player.js")
_FLOAT32_EXT = 0x17          # msgpack-lite's ext type of a Float32Array
_CONSTANT_TOL = 1e-7         # a track whose values stay this close to the first is dropped (below float32 resolution)
_SCENE_DATA_ID = "pmdyn-scene"


def bundle_source():
    """Path of meshcat's viewer bundle inside the installed meshcat package."""
    mc = load_meshcat()
    return Path(mc.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"


def write_bundle(directory, name=BUNDLE_NAME):
    """Copy meshcat's ``main.min.js`` into ``directory`` as ``name`` (once: unchanged files are not rewritten).

    Its licence notices go beside it as ``<name>.LICENSE.txt``, and the scene pages' shared replay script as
    :data:`PLAYER_NAME`. Returns the bundle's path.

    Examples
    --------
    >>> import os, tempfile
    >>> os.path.basename(write_bundle(tempfile.mkdtemp()))
    'meshcat.min.js'
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    src = bundle_source()
    notices = [src.parent.parent / "LICENSE", src.with_name("main.min.js.LICENSE.txt")]
    license_text = "".join(f"==> {p.name} (meshcat {_meshcat_version()}, {p.relative_to(src.parents[2])})\n"
                           f"{p.read_text(encoding='utf-8')}\n" for p in notices if p.is_file())
    out = directory / name
    files = ((out, src.read_bytes()), (directory / f"{name}.LICENSE.txt", license_text.encode()),
             (directory / PLAYER_NAME, _PLAYER_SOURCE.read_bytes()))
    for path, data in files:
        if not path.is_file() or path.read_bytes() != data:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_bytes(data)
            os.replace(tmp, path)
    return out


def _meshcat_version():
    try:
        from importlib.metadata import version
        return version("meshcat")
    except Exception:  # noqa: BLE001
        return "?"


def _float32_ext(values):
    import umsgpack
    return umsgpack.Ext(_FLOAT32_EXT, np.ascontiguousarray(values, dtype="<f4").tobytes())


def _compact_animation(lowered):
    """meshcat's lowered ``set_animation`` with typed-array tracks and without constant ones."""
    animations = []
    for entry in lowered["animations"]:
        clip = entry["clip"]
        tracks = []
        for track in clip["tracks"]:
            times = np.array([k["time"] for k in track["keys"]], dtype=float)
            values = np.array([k["value"] for k in track["keys"]], dtype=float)
            if np.max(np.abs(values - values[0])) <= _CONSTANT_TOL:
                continue
            tracks.append({"name": track["name"], "type": track["type"],
                           "times": _float32_ext(times), "values": _float32_ext(values.ravel())})
        if tracks:
            animations.append({"path": entry["path"], "clip": {"fps": clip["fps"], "name": clip["name"],
                                                                "tracks": tracks}})
    out = dict(lowered)
    out["animations"] = animations
    return out


def _commands(scene, animation_or_pose, repetitions):
    mc = load_meshcat()
    animation = None
    if animation_or_pose is None:
        local = {}
    elif isinstance(animation_or_pose, mc.animation.Animation):
        animation = animation_or_pose
        local = initial_local_transforms(scene, animation)
    elif isinstance(animation_or_pose, dict):
        frames = {k: np.asarray(v, dtype=float) for k, v in animation_or_pose.items()}
        if any(T.shape != (4, 4) for T in frames.values()):
            raise ParameterError("a pose is a dict name -> world 4x4 transform (one sample), e.g. srspm_frames(params, x)")
        local = {k: v for k, v in scene.local_transforms(frames).items() if k in frames}
    else:
        raise ParameterError("animation_or_pose must be a meshcat Animation (see animate), a dict name -> 4x4 "
                             f"world transform, or None; got {type(animation_or_pose).__name__}")
    cmds = scene_commands(scene, local)
    if animation is not None:
        lowered = mc.commands.SetAnimation(animation, play=True, repetitions=repetitions).lower()
        cmds.append(_compact_animation(lowered))
    return cmds


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>{title}</title>
<style>html, body, #meshcat-pane {{ margin: 0; width: 100%; height: 100%; overflow: hidden; }}
.pmdyn-missing {{ font: 14px sans-serif; padding: 1em; box-sizing: border-box; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script id="{data_id}" type="application/json">{data}</script>
<script src="{js_url}"></script>
<script src="{player_url}"></script>
</body>
</html>
"""


def page_html(title_html, data_json, js_url=BUNDLE_NAME):
    """A scene page from its (escaped) title and its scene data as JSON text; the template of :func:`export_html`."""
    player_url = posixpath.join(posixpath.dirname(js_url), PLAYER_NAME)
    return _PAGE.format(title=title_html, data_id=_SCENE_DATA_ID, data=data_json,
                        js_url=html.escape(js_url, quote=True), player_url=html.escape(player_url, quote=True))


def export_html(scene, animation_or_pose, path, *, js_url=BUNDLE_NAME, title=None, repetitions=float("inf")):
    """Write a standalone page that shows ``scene`` with meshcat's viewer and no server.

    Parameters
    ----------
    scene : Scene
    animation_or_pose : meshcat.animation.Animation, dict or None
        An animation from :func:`pmdyn.viz.animate` (plays on load, looping), or one pose as a dict
        name -> world 4x4 (e.g. ``srspm_frames(params, x)``), or None for the scene's own pose.
    path : path-like
        The ``.html`` file to write (its folder is created).
    js_url : str
        URL of meshcat's bundle relative to the page (default: ``meshcat.min.js`` beside it, see
        :func:`write_bundle`); the replay script :data:`PLAYER_NAME` is expected in the same folder. Must be
        relative: the page makes no request off its own server.
    title : str, optional
        The page title (default: the scene name).
    repetitions : float
        Loops of the animation (``inf``: forever).

    Returns
    -------
    pathlib.Path
        The page written.

    Examples
    --------
    >>> import os, tempfile
    >>> from pmdyn.viz.scene import Scene, SceneObject, Sphere
    >>> path = os.path.join(tempfile.mkdtemp(), "ball.html")
    >>> written = export_html(Scene("ball", [SceneObject("ball", Sphere(0.1))]), None, path)
    >>> os.path.exists(path)
    True
    """
    import umsgpack
    if re.match(r"^([a-zA-Z][a-zA-Z0-9+.-]*:|/)", js_url):
        raise ParameterError(f"js_url must be a relative URL (no scheme, no leading /), got {js_url!r}")
    cmds = _commands(scene, animation_or_pose, repetitions)
    data = {"format": "pmdyn-meshcat-scene/1", "scene": scene.name, "target": list(scene.target),
            "commands": [base64.b64encode(umsgpack.packb(c, force_float_precision="single")).decode("ascii")
                         for c in cmds]}
    page = page_html(html.escape(title or scene.name), json.dumps(data, separators=(",", ":")), js_url)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_commands(path):
    """The meshcat commands stored in a page written by :func:`export_html`, decoded (typed arrays as numpy).

    Examples
    --------
    >>> import os, tempfile
    >>> from pmdyn.viz.scene import Scene, SceneObject, Sphere
    >>> path = export_html(Scene("ball", [SceneObject("ball", Sphere(0.1))]), None,
    ...                    os.path.join(tempfile.mkdtemp(), "ball.html"))
    >>> commands = read_commands(path)
    >>> len(commands) > 0, sorted(commands[0])[:1]
    (True, ['object'])
    """
    import umsgpack
    text = Path(path).read_text(encoding="utf-8")
    m = re.search(rf'<script id="{_SCENE_DATA_ID}" type="application/json">(.*?)</script>', text, re.S)
    if m is None:
        raise ParameterError(f"{path}: not a page written by pmdyn.viz.export_html")
    handlers = {_FLOAT32_EXT: lambda ext: np.frombuffer(ext.data, dtype="<f4")}
    return [umsgpack.unpackb(base64.b64decode(c), ext_handlers=handlers) for c in json.loads(m.group(1))["commands"]]


def html_src(path, *, extra_dir="_extra", page_dir="book"):
    """The iframe ``src`` of a file written under a Sphinx ``html_extra_path`` folder, relative to a page.

    Sphinx copies the *contents* of each ``html_extra_path`` folder to the root of the HTML output, while a
    page keeps its source folder: with ``html_extra_path = ["book/_extra"]`` and the book built from the
    repository top, ``book/_extra/scenes/x.html`` is served as ``scenes/x.html`` and the chapter
    ``book/NN-topic.ipynb`` as ``book/NN-topic.html``, so the chapter's iframe needs ``../scenes/x.html``.

    Parameters
    ----------
    path : path-like
        The file, as written (relative to the current folder or absolute).
    extra_dir : path-like
        The ``html_extra_path`` folder, same base as ``path`` (a notebook runs in ``book/``: ``_extra``).
    page_dir : str
        Folder of the page in the HTML output (``book`` for the chapters, ``.`` for a page at the root).

    Examples
    --------
    >>> html_src("_extra/scenes/fall.html")                 # a chapter's scene, from book/
    '../scenes/fall.html'
    """
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(extra_dir)).replace(os.sep, "/")
    if rel.startswith("../") or rel == "..":
        raise ParameterError(f"{path} is not inside the html_extra_path folder {extra_dir}")
    return posixpath.relpath(rel, posixpath.normpath(page_dir))


def embed(src, height=480, *, title="3D scene"):
    """An ``IPython.display.HTML`` iframe of a scene page, for a notebook that becomes a book page.

    ``src`` is used as is: a URL relative to the built page (see :func:`html_src`), never absolute. The
    iframe has class ``pmdyn-scene`` (the book's browser check looks for it) inside a ``div.pmdyn-scene-frame``.

    Examples
    --------
    >>> embed("../scenes/fall.html", height=300).data[:7]
    '<div cl'
    """
    from IPython.display import HTML
    src = str(src).replace(os.sep, "/")
    if re.match(r"^([a-zA-Z][a-zA-Z0-9+.-]*:|/)", src):
        raise ParameterError(f"embed needs a relative URL (the book is served offline), got {src!r}")
    height = int(height)
    # In a div: IPython warns about a bare iframe, and the warning would land in the notebook's output.
    return HTML(f'<div class="pmdyn-scene-frame"><iframe class="pmdyn-scene" src="{html.escape(src, quote=True)}" '
                f'title="{html.escape(title, quote=True)}" width="100%" height="{height}" '
                f'style="width: 100%; height: {height}px; border: 0;"></iframe></div>')
