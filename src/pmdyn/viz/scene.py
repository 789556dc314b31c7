"""A scene of rigid bodies, independent of any renderer.

A :class:`Scene` is an ordered list of named :class:`SceneObject`. Each has a simple geometry (box, sphere,
cylinder along its local ``z``, extruded polygon, frame triad), a colour and a transform **relative to its
parent**. Names are ``/``-separated paths; the parent of ``"leg1/cylinder/rod"`` is the longest proper
prefix that is itself an object of the scene (here ``"leg1/cylinder"``), and a missing intermediate
(``"leg1"``) is an identity group. This is meshcat's scene-tree rule, and it lets a child follow its parent
(a joint marker on the platform, the rod sliding in the cylinder) without its own animation track.

Poses of a mechanism are given as *frames*: a dict ``name -> world transform`` (4x4, or (K, 4, 4) for K
samples) of the objects that move. :meth:`Scene.world_transforms` completes it for every object and
:meth:`Scene.local_transforms` turns it into parent-relative transforms, which is what a renderer needs.

World ``z`` is up. Lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pmdyn.errors import ParameterError

__all__ = ["Box", "Sphere", "Cylinder", "Prism", "Triad", "SceneObject", "Scene", "homogeneous",
           "link_transform", "link_rotation", "ry_rx", "quaternion_from_matrix", "matrix_from_quaternion", "ccw", "plate",
           "slab", "platform_objects"]


# ---------------------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Box:
    """A box of edge lengths ``size = (sx, sy, sz)`` centred on its frame origin.

    Examples
    --------
    >>> Box((1.0, 2.0, 3.0)).size
    (1.0, 2.0, 3.0)
    """

    size: tuple


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` centred on its frame origin.

    Examples
    --------
    >>> Sphere(0.05).radius
    0.05
    """

    radius: float


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder along the local ``+z`` axis, from ``z = 0`` to ``z = length`` (a link's frame).

    Examples
    --------
    >>> Cylinder(length=0.5, radius=0.02).length
    0.5
    """

    length: float
    radius: float


@dataclass(frozen=True)
class Prism:
    """A flat plate: the polygon ``vertices`` (n, 2) of the local ``xy`` plane extruded from ``z0`` to ``z1``.

    The polygon must be convex and listed counter-clockwise (a fan triangulation is used).

    Examples
    --------
    >>> plate = Prism(((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)), 0.0, 0.02)
    >>> len(plate.vertices), plate.z1
    (3, 0.02)
    """

    vertices: tuple
    z0: float
    z1: float

    def polygon(self):
        return np.asarray(self.vertices, dtype=float).reshape(-1, 2)


def ccw(points2):
    """The points (n, 2) ordered counter-clockwise about their centroid.

    Examples
    --------
    >>> ccw(np.array([[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]])).tolist()
    [[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    """
    points2 = np.asarray(points2, dtype=float)
    c = points2.mean(axis=0)
    return points2[np.argsort(np.arctan2(points2[:, 1] - c[1], points2[:, 0] - c[0]))]


def plate(points, z0, z1):
    """A :class:`Prism` through the ``x, y`` of ``points`` (n, 2 or 3; a convex polygon in any order) from
    ``z0`` to ``z1``."""
    return Prism(tuple(map(tuple, ccw(np.asarray(points, dtype=float)[:, :2]))), z0, z1)


def slab(points, thickness, centred=False):
    """:func:`plate` of ``thickness`` at the mean height of ``points`` (n, 3): its top face there, or its
    middle (``centred``)."""
    z = float(np.asarray(points, dtype=float)[:, 2].mean())
    return plate(points, *((z - thickness / 2, z + thickness / 2) if centred else (z - thickness, z)))


@dataclass(frozen=True)
class Triad:
    """A coordinate frame drawn as three lines of length ``scale``: x red, y green, z blue.

    Examples
    --------
    >>> Triad().scale
    0.3
    """

    scale: float = 0.3


GEOMETRIES = (Box, Sphere, Cylinder, Prism, Triad)


# ---------------------------------------------------------------------------------------- transforms
def homogeneous(R=None, p=None):
    """4x4 (or (..., 4, 4)) homogeneous transform of a rotation ``R`` (..., 3, 3) and a translation ``p`` (..., 3).

    Examples
    --------
    >>> import numpy as np
    >>> homogeneous(np.eye(3), [1.0, 2.0, 3.0])[:3, 3].tolist()
    [1.0, 2.0, 3.0]
    """
    R = np.eye(3) if R is None else np.asarray(R, dtype=float)
    p = np.zeros(3) if p is None else np.asarray(p, dtype=float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def _inverse(T):
    """Inverse of rigid transforms (..., 4, 4)."""
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return homogeneous(Rt, -(Rt @ T[..., :3, 3, None])[..., 0])


def link_rotation(u):
    """Rotation ``R_y(phi) R_x(psi)`` whose ``z`` axis is the unit vector ``u`` (..., 3).

    ``phi = atan2(u_x, u_z)``, ``psi = atan2(-u_y, sqrt(u_x^2 + u_z^2))``: the U-joint convention of the SRSPM
    (``u = R_y(phi) R_x(psi) e_z``), so a link's frame is the SRSPM leg frame. Defined for every ``u`` but
    ``+-e_y`` (there ``phi`` is arbitrary and 0 is taken).

    Examples
    --------
    >>> import numpy as np
    >>> R = link_rotation(np.array([1.0, 0.0, 0.0]))
    >>> bool(np.allclose(R[:, 2], [1.0, 0.0, 0.0]))
    True
    """
    u = np.asarray(u, dtype=float)
    phi = np.arctan2(u[..., 0], u[..., 2])
    psi = np.arctan2(-u[..., 1], np.hypot(u[..., 0], u[..., 2]))
    return ry_rx(phi, psi)


def ry_rx(phi, psi):
    """R_y(phi) R_x(psi) for arrays of angles: shape ``phi.shape + (3, 3)`` (a leg frame, z along the leg)."""
    cf, sf, cs, ss = np.cos(phi), np.sin(phi), np.cos(psi), np.sin(psi)
    R = np.empty(np.shape(phi) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cf, sf * ss, sf * cs
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = 0.0, cs, -ss
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sf, cf * ss, cf * cs
    return R


_ry_rx = ry_rx


def link_transform(p_start, p_end, *, rotation=None):
    """Frame of a rigid link between two points: origin at ``p_start``, ``z`` axis towards ``p_end``.

    Pair it with a :class:`Cylinder` of the link's length to draw a link (an SRSPM leg body, a 6-RSS crank
    or coupler). Accepts (3,) points or (..., 3) arrays of them.

    Parameters
    ----------
    p_start, p_end : array_like, shape (..., 3)
    rotation : array_like, shape (..., 3, 3), optional
        The link's orientation if the model defines it (its third column must be the link direction);
        by default :func:`link_rotation` of the direction.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Raises
    ------
    ParameterError
        If the two points coincide (direction undefined).

    Examples
    --------
    >>> import numpy as np
    >>> T = link_transform(np.zeros(3), np.array([0.0, 0.0, 2.0]))
    >>> T[:3, 3].tolist(), T[:3, 2].tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    """
    p0 = np.asarray(p_start, dtype=float)
    d = np.asarray(p_end, dtype=float) - p0
    n = np.linalg.norm(d, axis=-1)
    if np.any(n < 1e-12):
        raise ParameterError("link_transform: p_start and p_end coincide, the link direction is undefined")
    R = link_rotation(d / n[..., None]) if rotation is None else np.asarray(rotation, dtype=float)
    return homogeneous(R, np.broadcast_to(p0, R.shape[:-2] + (3,)))


def quaternion_from_matrix(T):
    """Unit quaternions ``(x, y, z, w)`` (three.js order) of the rotations in T (..., 3, 3) or (..., 4, 4).

    Sign: ``w >= 0`` for a single matrix; along the first axis of a stack the sign is kept continuous
    (no flips between consecutive samples), which keeps interpolation between keyframes short.
    """
    R = np.asarray(T, dtype=float)[..., :3, :3]
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    # Four candidate expressions; each is accurate where its pivot is the largest.
    t = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1)
    k = np.argmax(t, axis=-1)
    s = 0.5 / np.sqrt(np.take_along_axis(t, k[..., None], -1)[..., 0])
    a = (R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1])
    b = (R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1])
    cand = np.stack([
        np.stack([a[0] * s, a[1] * s, a[2] * s, 0.25 / s], -1),
        np.stack([0.25 / s, b[0] * s, b[1] * s, a[0] * s], -1),
        np.stack([b[0] * s, 0.25 / s, b[2] * s, a[1] * s], -1),
        np.stack([b[1] * s, b[2] * s, 0.25 / s, a[2] * s], -1),
    ], axis=-2)
    q = np.take_along_axis(cand, k[..., None, None], -2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    if q.ndim == 1:
        return q if q[3] >= 0 else -q
    if q.ndim == 2 and len(q):
        q = q * np.where(q[0, 3] < 0, -1.0, 1.0)
        flips = np.cumprod(np.where(np.einsum("ki,ki->k", q[1:], q[:-1]) < 0, -1.0, 1.0))
        q[1:] *= flips[:, None]
    return q


def matrix_from_quaternion(q, p=None):
    """Homogeneous transforms (..., 4, 4) of quaternions ``(x, y, z, w)`` (..., 4) and translations ``p``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)
    return homogeneous(R, p)


# ---------------------------------------------------------------------------------------- scene
@dataclass
class SceneObject:
    """One drawable object of a :class:`Scene`.

    Attributes
    ----------
    name : str
        ``/``-separated path, unique in the scene (letters, digits, ``_`` and ``-`` per element).
    geometry : Box | Sphere | Cylinder | Prism | Triad
    color : int
        RGB colour, ``0xRRGGBB``.
    opacity : float
        1 opaque, < 1 transparent.
    transform : ndarray (4, 4)
        Pose relative to the parent (the world for a top-level object): the initial pose of a moving object,
        the fixed one of any other.

    Examples
    --------
    >>> obj = SceneObject("ball", Sphere(0.1), color=0xFF0000)
    >>> obj.name, obj.transform.shape
    ('ball', (4, 4))
    """

    name: str
    geometry: object
    color: int = 0x999999
    opacity: float = 1.0
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        parts = self.name.split("/")
        if not self.name or any(not p or not all(c.isalnum() or c in "_-" for c in p) for p in parts):
            raise ParameterError(f"scene object name {self.name!r}: use '/'-separated words of letters, digits, _ -")
        if not isinstance(self.geometry, GEOMETRIES):
            raise ParameterError(f"scene object {self.name!r}: unsupported geometry {self.geometry!r}")
        T = np.asarray(self.transform, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ParameterError(f"scene object {self.name!r}: transform must be a finite 4x4 matrix")
        self.transform = T


class Scene:
    """An ordered, named collection of :class:`SceneObject` (see the module docstring).

    Parameters
    ----------
    name : str
        Name of the scene's root in a renderer (e.g. the meshcat path ``/meshcat/<name>``).
    objects : iterable of SceneObject
    camera : (3,) world position of the default viewpoint; target : (3,) the point looked at.

    Examples
    --------
    >>> scene = Scene("demo", [SceneObject("ball", Sphere(0.1))])
    >>> "ball" in scene, scene.name
    (True, 'demo')
    """

    def __init__(self, name, objects=(), *, camera=(4.0, -3.0, 2.5), target=(0.0, 0.0, 0.8)):
        if not name or not all(c.isalnum() or c in "_-" for c in name):
            raise ParameterError(f"scene name {name!r}: use letters, digits, _ -")
        self.name = name
        self.camera = tuple(float(v) for v in camera)
        self.target = tuple(float(v) for v in target)
        self._objects = {}
        for obj in objects:
            self.add(obj)

    # -- container
    def add(self, obj):
        if obj.name in self._objects:
            raise ParameterError(f"scene {self.name!r} already has an object {obj.name!r}")
        self._objects[obj.name] = obj
        return obj

    def __iter__(self):
        return iter(self._objects.values())

    def __len__(self):
        return len(self._objects)

    def __contains__(self, name):
        return name in self._objects

    def __getitem__(self, name):
        return self._objects[name]

    @property
    def names(self):
        return list(self._objects)

    def __repr__(self):
        return f"Scene({self.name!r}, {len(self)} objects)"

    def parent(self, name):
        """Name of the parent object of ``name``, or None for a top-level one."""
        parts = name.split("/")
        for k in range(len(parts) - 1, 0, -1):
            candidate = "/".join(parts[:k])
            if candidate in self._objects:
                return candidate
        return None

    # -- poses
    def _check_frames(self, frames):
        out, shape = {}, None
        for name, T in frames.items():
            if name not in self._objects:
                raise ParameterError(f"frames name {name!r}, which is not an object of scene {self.name!r}")
            T = np.asarray(T, dtype=float)
            if T.shape[-2:] != (4, 4) or T.ndim > 3:
                raise ParameterError(f"frame {name!r} must have shape (4, 4) or (K, 4, 4), got {T.shape}")
            if shape is not None and T.shape != shape:
                raise ParameterError(f"frame {name!r} has shape {T.shape}, the others {shape}")
            if not np.isfinite(T).all():
                raise ParameterError(f"frame {name!r} is not finite")
            shape = T.shape
            out[name] = T
        return out, shape

    def world_transforms(self, frames=None):
        """World transforms of every object: dict ``name -> (4, 4)`` or ``(K, 4, 4)``.

        ``frames`` gives the world transforms of some objects (the moving ones, for one pose or K samples);
        every other object keeps its transform relative to its parent.
        """
        frames, shape = self._check_frames(frames or {})
        lead = () if shape is None else shape[:-2]
        world = {}
        for obj in self:            # a child may be listed before its parent: resolved recursively
            self._world(obj.name, frames, world, lead)
        return world

    def _world(self, name, frames, world, lead):
        if name in world:
            return world[name]
        if name in frames:
            T = frames[name]
        else:
            parent = self.parent(name)
            local = np.broadcast_to(self._objects[name].transform, lead + (4, 4))
            T = local if parent is None else self._world(parent, frames, world, lead) @ local
        world[name] = T
        return T

    def local_transforms(self, frames=None):
        """Parent-relative transforms of every object for the given frames (see :meth:`world_transforms`)."""
        given, shape = self._check_frames(frames or {})
        lead = () if shape is None else shape[:-2]
        world = self.world_transforms(given)
        local = {}
        for name, T in world.items():
            parent = self.parent(name)
            if name not in given:
                local[name] = np.broadcast_to(self._objects[name].transform, lead + (4, 4))
            else:
                local[name] = T if parent is None else _inverse(world[parent]) @ T
        return local


def platform_objects(points, thickness, joint_size, color, joint_color, transform, *, name="platform",
                     joint="sjoint"):
    """The moving platform of a parallel manipulator: a plate of ``thickness`` through its joint points
    (n, 3, platform frame) placed by ``transform``, and a sphere of diameter ``joint_size`` at each point
    (``<name>/<joint>1``, ...).

    Examples
    --------
    >>> pts = np.array([[0.1, 0.0, 0.0], [-0.05, 0.08, 0.0], [-0.05, -0.08, 0.0]])
    >>> [o.name for o in platform_objects(pts, 0.02, 0.05, 0x3f7cc4, 0xb8342c, np.eye(4))]
    ['platform', 'platform/sjoint1', 'platform/sjoint2', 'platform/sjoint3']
    """
    objects = [SceneObject(name, slab(points, thickness, centred=True), color, opacity=0.85, transform=transform)]
    objects += [SceneObject(f"{name}/{joint}{i + 1}", Sphere(joint_size / 2), joint_color,
                            transform=homogeneous(None, a)) for i, a in enumerate(np.asarray(points, dtype=float))]
    return objects
