"""pmdyn.viz: 3D scenes of the mechanisms, live in Jupyter (meshcat) and as static pages and pictures for the book.

* :mod:`pmdyn.viz.scene`          -- a renderer-independent scene: named objects, geometry, parent-relative poses,
  :func:`link_transform` for a link between two points
* :mod:`pmdyn.viz.mechanism`      -- the scene of any registered mechanism, its bodies placed by its description
  (:func:`mechanism_scene`, :func:`mechanism_frames`)
* :mod:`pmdyn.viz.meshcat_scene`  -- meshcat commands, :func:`animate` (meshcat ``Animation``), :func:`show` (live viewer)
* :mod:`pmdyn.viz.export`         -- :func:`export_html` (serverless page, one shared bundle), :func:`write_bundle`,
  :func:`embed` / :func:`html_src` (iframes in the book)
* :mod:`pmdyn.viz.still`          -- :func:`still_image` (matplotlib, no WebGL)

A mechanism's own scene builder lives in its package (e.g. :mod:`pmdyn.mechanisms.srspm.viz`). Typical use in
a chapter notebook (it runs in ``book/``; ``book/_extra`` is the book's ``html_extra_path``)::

    from pmdyn import viz
    from pmdyn.mechanisms.srspm.viz import srspm_frames, srspm_scene
    scene = srspm_scene(params)
    anim = viz.animate(scene, traj.t, srspm_frames(params, traj.pose, traj.legs))
    viz.write_bundle("_extra/scenes")
    page = viz.export_html(scene, anim, "_extra/scenes/fig6-1.html", title="Fig. 6.1")
    viz.still_image(scene, srspm_frames(params, traj.pose[0]), "../figures/fig6-1.png")
    viz.embed(viz.html_src(page), height=480)        # iframe src "../scenes/fig6-1.html"
"""

from ..lazy import exports as _exports

# loaded on first use: a mechanism package's scene module imports pmdyn.viz.scene, which should not load the
# exporters (and a model loaded to simulate needs none of it)
_TABLE = {**dict.fromkeys(["BUNDLE_NAME", "embed", "export_html", "html_src", "read_commands", "write_bundle"],
                          ".export"),
          **dict.fromkeys(["LiveViewer", "animate", "show"], ".meshcat_scene"),
          **dict.fromkeys(["Box", "Cylinder", "Prism", "Scene", "SceneObject", "Sphere", "Triad", "homogeneous",
                           "link_rotation", "link_transform"], ".scene"),
          "still_image": ".still",
          # pmdyn.viz.mechanism loads the formulations
          **dict.fromkeys(["mechanism_scene", "mechanism_frames", "BodyFrames", "register_visuals", "visuals_of"],
                          ".mechanism")}

__all__ = ["Scene", "SceneObject", "Box", "Sphere", "Cylinder", "Prism", "Triad", "homogeneous", "link_transform",
           "link_rotation", "animate", "show", "LiveViewer",
           "export_html", "write_bundle", "read_commands", "embed", "html_src", "BUNDLE_NAME", "still_image",
           "mechanism_scene", "mechanism_frames", "BodyFrames", "register_visuals", "visuals_of"]

__getattr__ = _exports(__name__, _TABLE, globals())


def __dir__():
    return sorted(set(globals()) | set(_TABLE))
