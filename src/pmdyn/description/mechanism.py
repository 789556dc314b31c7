"""How a mechanism is described: generalised coordinates, rigid bodies, gravity, holonomic constraints.

A :class:`Mechanism` is pure description. Every mechanical quantity is a sympy expression in the
coordinates and in *parameter symbols*; numeric parameter values are supplied separately (a mapping
from symbol or symbol name to float), so one generated kernel serves every parameter set.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

from ..lazy import sympy as sp

from ..errors import ParameterError


@dataclass(frozen=True)
class Body:
    """A rigid body.

    Parameters
    ----------
    name : str
    mass : sympy expression (kg)
    inertia : 3x3 sympy Matrix, about the centre of mass, in the body frame (kg m^2)
    position : 3x1 sympy Matrix, centre of mass in world coordinates, a function of the coordinates (m)
    rotation : 3x3 sympy Matrix, body frame to world frame, a function of the coordinates
    points : optional 3x3 Matrix whose columns are three non-collinear body-frame points, used only by the
        three-point angular-velocity method (thesis Sec. 3.2, after Angeles); default: the unit axes.

    Examples
    --------
    >>> import sympy as sp
    >>> m, th = sp.symbols("m theta")
    >>> from pmdyn.description.rotations import rot_z
    >>> bob = Body("bob", m, sp.zeros(3), sp.Matrix([sp.cos(th), sp.sin(th), 0]), rot_z(th))
    >>> bob.name, bob.mass
    ('bob', m)
    """

    name: str
    mass: sp.Expr
    inertia: sp.Matrix
    position: sp.Matrix
    rotation: sp.Matrix
    points: sp.Matrix | None = None

    def __post_init__(self):
        object.__setattr__(self, "mass", sp.sympify(self.mass))
        object.__setattr__(self, "inertia", sp.ImmutableMatrix(self.inertia))
        object.__setattr__(self, "position", sp.ImmutableMatrix(self.position))
        object.__setattr__(self, "rotation", sp.ImmutableMatrix(self.rotation))
        if self.points is not None:
            object.__setattr__(self, "points", sp.ImmutableMatrix(self.points))
        shapes = {"inertia": (3, 3), "position": (3, 1), "rotation": (3, 3)}
        for attr, shape in shapes.items():
            if getattr(self, attr).shape != shape:
                raise ParameterError(f"body {self.name!r}: {attr} must be {shape}, got {getattr(self, attr).shape}")
        if self.points is not None and self.points.shape != (3, 3):
            raise ParameterError(f"body {self.name!r}: points must be a 3x3 matrix of three column vectors")


@dataclass(frozen=True)
class Mechanism:
    """A mechanism: coordinates, bodies, gravity, holonomic constraints eta(q) = 0 and applied forces.

    Parameters
    ----------
    name : str
    coordinates : sequence of sympy Symbols, the generalised coordinates q
    bodies : sequence of :class:`Body`
    gravity : 3-vector, the gravitational acceleration in world coordinates (m/s^2), e.g. (0, 0, -g)
    constraints : sequence of expressions eta(q) that vanish on the mechanism's configuration manifold
    inputs : sequence of Symbols u (e.g. actuator forces), run-time inputs of the force expressions
    forces : n-vector of applied generalised forces Q(q, qdot, u) (default zero). Velocities are
        written with the symbols of :meth:`speeds`.
    parameters : ordered sequence of parameter Symbols (default: every other free symbol, sorted by name)

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description.rotations import rot_y
    >>> th, m, g = sp.symbols("theta m g")
    >>> bob = Body("bob", m, sp.zeros(3), sp.Matrix([sp.sin(th), 0, -sp.cos(th)]), rot_y(th))
    >>> pendulum = Mechanism("pendulum", (th,), (bob,), sp.Matrix([0, 0, -g]))
    >>> pendulum.n, pendulum.k, pendulum.speeds()
    (1, 0, (theta_d,))
    """

    name: str
    coordinates: tuple
    bodies: tuple
    gravity: sp.Matrix
    constraints: sp.Matrix = field(default_factory=lambda: sp.ImmutableMatrix(0, 1, []))
    inputs: tuple = ()
    forces: sp.Matrix | None = None
    parameters: tuple | None = None

    def __post_init__(self):
        q = tuple(self.coordinates)
        object.__setattr__(self, "coordinates", q)
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "gravity", sp.ImmutableMatrix(self.gravity))
        eta = sp.ImmutableMatrix(list(self.constraints)) if len(self.constraints) else sp.ImmutableMatrix(0, 1, [])
        object.__setattr__(self, "constraints", eta)
        n = len(q)
        if len(set(q)) != n:
            raise ParameterError(f"mechanism {self.name!r}: duplicate coordinates")
        if self.forces is None:
            object.__setattr__(self, "forces", sp.ImmutableMatrix.zeros(n, 1))
        else:
            object.__setattr__(self, "forces", sp.ImmutableMatrix(list(self.forces)))
        if self.forces.shape != (n, 1):
            raise ParameterError(f"mechanism {self.name!r}: forces must have {n} entries")
        if self.gravity.shape != (3, 1):
            raise ParameterError(f"mechanism {self.name!r}: gravity must be a 3-vector")
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ParameterError(f"mechanism {self.name!r}: duplicate body names")
        if self.parameters is None:
            object.__setattr__(self, "parameters", tuple(sorted(self._free_parameters(), key=lambda s: s.name)))
        else:
            object.__setattr__(self, "parameters", tuple(self.parameters))
            missing = self._free_parameters() - set(self.parameters)
            if missing:
                raise ParameterError(f"mechanism {self.name!r}: symbols {sorted(map(str, missing))} are neither "
                                     "coordinates, inputs nor listed parameters")

    # -- structure -----------------------------------------------------------------------------------
    @property
    def n(self):
        """Number of generalised coordinates."""
        return len(self.coordinates)

    @property
    def k(self):
        """Number of constraints."""
        return self.constraints.shape[0]

    def speeds(self):
        """The velocity symbols qdot, one per coordinate, named ``<q>_d``."""
        return tuple(sp.Symbol(f"{c.name}_d", real=True) for c in self.coordinates)

    def _expressions(self):
        for b in self.bodies:
            yield b.mass
            yield from b.inertia
            yield from b.position
            yield from b.rotation
            if b.points is not None:
                yield from b.points
        yield from self.gravity
        yield from self.constraints
        yield from self.forces

    def _free_parameters(self):
        used = set()
        for e in self._expressions():
            used |= e.free_symbols
        return used - set(self.coordinates) - set(self.inputs) - set(self.speeds())

    def fingerprint(self):
        """A content hash of the whole description (changes whenever any expression or ordering changes)."""
        h = hashlib.sha256()
        for part in (self.name, self.coordinates, self.inputs, self.parameters):
            h.update(sp.srepr(part).encode())
        for e in self._expressions():
            h.update(sp.srepr(e).encode())
            h.update(b"|")
        return h.hexdigest()

    # -- numeric parameters --------------------------------------------------------------------------
    def parameter_vector(self, values):
        """Order a mapping {symbol or name: value} into the run-time parameter vector.

        Raises ParameterError naming any missing, unknown or non-finite parameter.
        """
        return parameter_vector(self.name, [p.name for p in self.parameters], values)


def parameter_vector(mechanism, names, values):
    """The run-time parameter vector of a mechanism (its name, for messages) whose parameters are called
    ``names`` (in order) from a mapping {symbol or name: value}: the one check of :meth:`Mechanism.parameter_vector`,
    also used where only the names are known (a model loaded from the cache without its description).

    Raises ParameterError naming any missing, unknown or non-finite parameter.

    Examples
    --------
    >>> parameter_vector("demo", ["m", "g"], {"g": 9.81, "m": 2}).tolist()
    [2.0, 9.81]
    """
    import numpy as np

    by_name = {}
    for key, val in dict(values).items():
        by_name[key if isinstance(key, str) else getattr(key, "name", None) or str(key)] = val
    missing = [nm for nm in names if nm not in by_name]
    if missing:
        raise ParameterError(f"mechanism {mechanism!r}: no value for parameter(s) {missing}")
    unknown = sorted(set(by_name) - set(names))
    if unknown:
        raise ParameterError(f"mechanism {mechanism!r}: unknown parameter(s) {unknown}")
    out = np.empty(len(names))
    for i, nm in enumerate(names):
        v = float(by_name[nm])
        if not math.isfinite(v):
            raise ParameterError(f"mechanism {mechanism!r}: parameter {nm} = {v} is not finite")
        out[i] = v
    return out


_INERTIA_ENTRIES = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def point_symbols(name):
    """A point of three real symbols ``<name>_x``, ``<name>_y``, ``<name>_z`` (a column Matrix).

    Examples
    --------
    >>> point_symbols("b1").T
    Matrix([[b1_x, b1_y, b1_z]])
    """
    return sp.Matrix(sp.symbols(f"{name}_x {name}_y {name}_z", real=True))


def indexed_symbols(name, indices):
    """Real symbols ``<name>_<i>`` for every ``i`` of ``indices`` (a tuple), e.g. one coordinate per leg.

    Examples
    --------
    >>> indexed_symbols("l", range(1, 4))
    (l_1, l_2, l_3)
    """
    return tuple(sp.symbols(" ".join(f"{name}_{i}" for i in indices), real=True, seq=True))


def platform_frame(pose):
    """(p, R) of a platform pose ``(x, y, z, c1, c2, c3)``: its centre, a column Matrix, and the rotation of its
    Cayley parameters (:func:`~pmdyn.description.rotations.cayley`).

    Examples
    --------
    >>> p, R = platform_frame(sp.symbols("x y z c1 c2 c3"))
    >>> p.T, R.subs({s: 0 for s in R.free_symbols}) == sp.eye(3)
    (Matrix([[x, y, z]]), True)
    """
    from .rotations import cayley
    x, y, z, c1, c2, c3 = pose
    return sp.Matrix([x, y, z]), cayley([c1, c2, c3])


def inertia_symbols(prefix):
    """A symmetric body-frame inertia tensor of six symbols ``<prefix>_xx`` ... ``<prefix>_yz``.

    Examples
    --------
    >>> I = inertia_symbols("I_p")
    >>> I.shape, I[0, 1]
    ((3, 3), I_p_xy)
    """
    s = {k: sp.Symbol(f"{prefix}_{k}", real=True) for k in _INERTIA_ENTRIES}
    return sp.Matrix([[s["xx"], s["xy"], s["xz"]], [s["xy"], s["yy"], s["yz"]], [s["xz"], s["yz"], s["zz"]]])


def inertia_values(prefix, inertia):
    """The values of the symbols of :func:`inertia_symbols` for a numeric 3x3 inertia, by symbol name.

    Examples
    --------
    >>> import numpy as np
    >>> values = inertia_values("I_p", np.diag([1.0, 2.0, 3.0]))
    >>> values["I_p_yy"], values["I_p_xy"]
    (2.0, 0.0)
    """
    return {f"{prefix}_{k}": float(inertia[r][c]) for k, (r, c) in _INERTIA_ENTRIES.items()}
