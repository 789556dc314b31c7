"""A scene of any registered mechanism, placed by its own description.

The moving objects are the description's bodies (:class:`~pmdyn.description.Body`): their world transforms are
the body rotation and centre-of-mass position expressions, generated as one kernel
(:class:`BodyFrames`) and evaluated at the coordinates of the mechanism's closed-form IK at a task pose. What a
body *looks like* is not part of the dynamics; :data:`VISUALS` gives it per model (a function of the parameters
returning, per body, geometry placed in the body frame, plus the fixed objects such as the base), and a model
without an entry gets a sphere at every body's centre of mass.

* :func:`mechanism_scene` -- the :class:`~pmdyn.viz.scene.Scene` of a model
* :func:`mechanism_frames` -- its moving objects' world transforms at a pose or along a trajectory, for
  :func:`~pmdyn.viz.meshcat_scene.animate` and :func:`~pmdyn.viz.still.still_image`
* :func:`register_visuals` -- the look of another model

Examples
--------
>>> import numpy as np
>>> from pmdyn.viz.mechanism import mechanism_frames, mechanism_scene
>>> scene = mechanism_scene("six-rss")
>>> "crank1" in scene and "coupler6" in scene and "platform" in scene
True
>>> frames = mechanism_frames("six-rss", np.array([[0, 0, 0.3, 0, 0, 0], [0, 0, 0.35, 0, 0, 0]]))
>>> frames["platform"].shape
(2, 4, 4)
"""

from __future__ import annotations


import numpy as np
import sympy as sp

from ..codegen import keys
from ..codegen.kernel import generate
from ..errors import ParameterError
from ..formulations.extended import TaskSpace, extended_model, specification
from .scene import Cylinder, Prism, Scene, SceneObject, Sphere, homogeneous

__all__ = ["BodyFrames", "mechanism_scene", "mechanism_frames", "register_visuals", "VISUALS"]

_FRAMES = {}     # (model's content key, backend, parameter set) -> (parameter set, its BodyFrames)


class BodyFrames:
    """World transforms of every body of a model's description at task coordinates x (one pose or (K, n_x)).

    ``frames(x)`` returns ``{body name: (4, 4)}`` (or ``(K, 4, 4)``): rotation and centre of mass from the
    description, at the full coordinates of the model's closed-form IK. ``frames.at(q)`` takes the full
    coordinates instead (e.g. from an actuator-space run).

    Examples
    --------
    >>> frames = BodyFrames("3rpr")
    >>> sorted(frames([0.05, -0.05, 0.1]))[:2]
    ['cylinder1', 'cylinder2']
    """

    def __init__(self, model, params=None, backend=None):
        self.form = TaskSpace(model, params, backend, compiled=False)
        self.spec, self.params = self.form.spec, self.form.params
        mech = self.form.model.mechanism
        self.names = [b.name for b in mech.bodies]

        def outputs():
            R = sp.Matrix([[e for e in b.rotation] for b in mech.bodies])
            p = sp.Matrix([[e for e in b.position] for b in mech.bodies])
            return [("R", R, False), ("p", p, False)]

        key = keys.key("body-frames", [self.form.model.key], generators=(__name__,))
        self._kernel = generate(key, f"{mech.name}-body-frames", [("q", mech.coordinates), ("p", mech.parameters)],
                                outputs, self.form.model.kernel.kind)
        self._bR, self._bp = self._kernel.blocks["R"], self._kernel.blocks["p"]

    def at(self, q):
        """``{body: (4, 4)}`` at the full coordinates q (shape (n,) or (K, n))."""
        Q = np.asarray(q, dtype=float)
        single = Q.ndim == 1
        Q = np.atleast_2d(Q)
        T = np.empty((len(Q), len(self.names), 4, 4))
        for k, qk in enumerate(Q):
            flat = self._kernel(qk, self.form.p)
            T[k] = homogeneous(self._bR.dense(flat).reshape(-1, 3, 3), self._bp.dense(flat))
        out = {name: T[:, i] for i, name in enumerate(self.names)}
        return {n: v[0] for n, v in out.items()} if single else out

    def __call__(self, x):
        X = np.asarray(x, dtype=float)
        single = X.ndim == 1
        Q = np.array([self.form.configuration(xk) for xk in np.atleast_2d(X)])
        return self.at(Q[0] if single else Q)


def _frames(model, params=None):
    """The (cached) :class:`BodyFrames` of a model with ``params`` (None: its default set)."""
    spec = specification(model)
    key = (extended_model(spec).key, None if params is None else id(params))
    if key not in _FRAMES or _FRAMES[key][0] is not params:
        _FRAMES[key] = (params, BodyFrames(spec, params))
    return _FRAMES[key][1]


def _ccw(points2):
    c = points2.mean(axis=0)
    return points2[np.argsort(np.arctan2(points2[:, 1] - c[1], points2[:, 0] - c[0]))]


def _plate(points, thickness, centred=False):
    z = float(points[:, 2].mean())
    z0, z1 = (z - thickness / 2, z + thickness / 2) if centred else (z - thickness, z)
    return Prism(tuple(map(tuple, _ccw(points[:, :2]))), z0, z1)


def _offset(z):
    return homogeneous(None, [0.0, 0.0, z])


def _six_rss(params):
    """The 6-RSS: base and platform plates, cranks and couplers as rods, joint spheres."""
    rod = 0.012
    bodies = {"platform": [(_plate(params.platform_points, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.025), homogeneous(None, a), 0xb8342c, 1.0) for a in params.platform_points]
    for i in range(1, 7):
        bodies[f"crank{i}"] = [(Cylinder(params.crank_length, rod), _offset(-params.crank_com), 0xd9892b, 1.0)]
        bodies[f"coupler{i}"] = [(Cylinder(params.coupler_length, rod * 0.8), _offset(-params.coupler_com),
                                  0xc9ced6, 1.0),
                                 (Sphere(0.022), _offset(-params.coupler_com), 0x2b2f36, 1.0)]
    fixed = [SceneObject("base", _plate(params.base_points, 0.02), 0x5b6370)]
    fixed += [SceneObject(f"base/rjoint{i + 1}", Sphere(0.03), 0x2b2f36, transform=homogeneous(None, b))
              for i, b in enumerate(params.base_points)]
    return bodies, fixed


def _srspm(params):
    """The SRSPM: plates, the cylinders from the base joints and the rods to the platform joints."""
    bodies = {"platform": [(_plate(params.platform_points, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.025), homogeneous(None, a), 0xb8342c, 1.0) for a in params.platform_points]
    for i in range(1, 7):
        bodies[f"cylinder{i}"] = [(Cylinder(params.cylinder_length, 0.03), _offset(-params.cylinder_com),
                                   0xd9892b, 1.0)]
        bodies[f"rod{i}"] = [(Cylinder(params.rod_length, 0.02), _offset(params.rod_com - params.rod_length),
                              0xc9ced6, 1.0)]
    fixed = [SceneObject("base", _plate(params.base_points, 0.02), 0x5b6370)]
    return bodies, fixed


def _three_rpr(params):
    """The planar 3-RPR: the platform triangle, each leg's cylinder and rod as rods along the leg (the body
    frame's x axis), the base and platform pivots as spheres; the plane of motion is the scene's x-y plane."""
    along_x = homogeneous(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), None)   # z -> x

    def rod(length, start, radius, color):
        return (Cylinder(length, radius), homogeneous(None, [start, 0.0, 0.0]) @ along_x, color, 1.0)

    flat = np.column_stack([params.platform_points, np.zeros(3)])
    bodies = {"platform": [(_plate(flat, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.02), homogeneous(None, b), 0xb8342c, 1.0) for b in flat]
    for i in range(1, 4):
        bodies[f"cylinder{i}"] = [rod(2 * params.cylinder_com, -params.cylinder_com, 0.02, 0xd9892b)]
        bodies[f"rod{i}"] = [rod(2 * params.rod_com, -params.rod_com, 0.012, 0xc9ced6)]
    fixed = [SceneObject(f"base/rjoint{i + 1}", Sphere(0.025), 0x2b2f36, transform=homogeneous(None, [*a, 0.0]))
             for i, a in enumerate(params.base_points)]
    return bodies, fixed


#: model name -> visuals(params) -> ({body name: [(geometry, transform in the body frame, colour, opacity)]},
#: [fixed SceneObject]); see :func:`register_visuals`
VISUALS = {"six-rss": _six_rss, "srspm": _srspm, "3rpr": _three_rpr}


def register_visuals(model, visuals):
    """Set how the bodies of ``model`` look: ``visuals(params)`` returns ``({body: [(geometry, transform in the
    body frame, colour, opacity), ...]}, [fixed SceneObject, ...])``."""
    VISUALS[specification(model).name] = visuals


def mechanism_scene(model, params=None, pose=None, *, name=None):
    """The scene of a registered model (``"srspm"``, ``"six-rss"``, ...) with its bodies at ``pose`` (task
    coordinates; default: the centre of the first of :data:`HOME` or zeros).

    Body ``b`` is the object ``b`` (placed by :func:`mechanism_frames`); its visuals are ``b/0``, ``b/1``, ...

    Examples
    --------
    >>> scene = mechanism_scene("3rpr")
    >>> "platform" in scene
    True
    """
    spec = specification(model)
    frames_of = _frames(spec, params)
    params = frames_of.params
    pose = HOME.get(spec.name) if pose is None else pose
    if pose is None:
        raise ParameterError(f"mechanism_scene of {spec.name!r} needs a pose (task coordinates)")
    frames = frames_of(np.asarray(pose, dtype=float))
    if spec.name in VISUALS:
        bodies, fixed = VISUALS[spec.name](params)
    else:
        bodies, fixed = {b: [(Sphere(0.03), np.eye(4), 0x3f7cc4, 1.0)] for b in frames_of.names}, []
    objects = list(fixed)
    for body in frames_of.names:
        looks = bodies.get(body, [])
        objects.append(SceneObject(body, Sphere(1e-4), 0x000000, opacity=0.0, transform=frames[body]))
        for k, (geom, T, color, opacity) in enumerate(looks):
            objects.append(SceneObject(f"{body}/{k}", geom, color, opacity=opacity, transform=T))
    centre = np.concatenate([np.asarray(o.transform)[:3, 3][None] for o in objects if o.transform is not None])
    reach = float(np.max(np.linalg.norm(centre[:, :2], axis=1))) or 1.0
    top = float(centre[:, 2].max())
    return Scene(name or spec.name, objects, camera=(2.1 * reach, -1.7 * reach, 1.2 * top + reach),
                 target=(0.0, 0.0, 0.45 * top))


def mechanism_frames(model, pose, params=None):
    """World transforms ``{body: (4, 4) or (K, 4, 4)}`` of the moving objects of :func:`mechanism_scene` at the
    task coordinates ``pose`` (shape (n_x,) or (K, n_x), e.g. ``Trajectory.pose``).

    Examples
    --------
    >>> frames = mechanism_frames("3rpr", [0.05, -0.05, 0.1])
    >>> frames["platform"].shape
    (4, 4)
    """
    spec = specification(model)
    return _frames(spec, params)(pose)


#: a pose at which each shipped model's scene is drawn by default
HOME = {"srspm": np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]), "six-rss": np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0]),
        "3rpr": np.array([0.05, -0.05, 0.1])}
