"""A scene of any registered mechanism, placed by its own description.

The moving objects are the description's bodies (:class:`~pmdyn.description.Body`): their world transforms are
the body rotation and centre-of-mass position expressions, generated as one kernel
(:class:`BodyFrames`) and evaluated at the coordinates of the mechanism's closed-form IK at a task pose. What a
body *looks like* is not part of the dynamics; a specification's ``visuals`` gives it (a function of the
parameters returning, per body, geometry placed in the body frame, plus the fixed objects such as the base;
:func:`register_visuals` sets another), and a model without one gets a sphere at every body's centre of mass.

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
from ..lazy import sympy as sp

from ..codegen import keys
from ..codegen.kernel import generate
from ..errors import ParameterError
from ..formulations.extended import TaskSpace, extended_model, specification
from .scene import Scene, SceneObject, Sphere, homogeneous

__all__ = ["BodyFrames", "mechanism_scene", "mechanism_frames", "register_visuals", "visuals_of"]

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


#: visuals registered for a model after its specification was built (:func:`register_visuals`), by name
_VISUALS: dict = {}


def register_visuals(model, visuals):
    """Set how the bodies of ``model`` look: ``visuals(params)`` returns ``({body: [(geometry, transform in the
    body frame, colour, opacity), ...]}, [fixed SceneObject, ...])`` (as a specification's ``visuals``, which
    this overrides; None removes the override)."""
    name = specification(model).name
    if visuals is None:
        _VISUALS.pop(name, None)
    else:
        _VISUALS[name] = visuals


def visuals_of(model):
    """The visuals function of a model (:func:`register_visuals`, else its specification's), or None.

    Examples
    --------
    >>> from pmdyn.formulations.registry import specification
    >>> bodies, fixed = visuals_of("3rpr")(specification("3rpr").default_parameters())
    >>> sorted(bodies)[:3], len(fixed)
    (['cylinder1', 'cylinder2', 'cylinder3'], 3)
    """
    spec = specification(model)
    return _VISUALS.get(spec.name, spec.visuals)


def mechanism_scene(model, params=None, pose=None, *, name=None):
    """The scene of a registered model (``"srspm"``, ``"six-rss"``, ...) with its bodies at ``pose`` (task
    coordinates; default: its specification's ``home``).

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
    pose = spec.home if pose is None else pose
    if pose is None:
        raise ParameterError(f"mechanism_scene of {spec.name!r} needs a pose (task coordinates): its "
                             "specification has no home pose")
    frames = frames_of(np.asarray(pose, dtype=float))
    visuals = visuals_of(spec)
    if visuals is not None:
        bodies, fixed = visuals(params)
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
