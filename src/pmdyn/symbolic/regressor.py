"""The dynamics written linearly in the inertial parameters: M qdd + h + G = Phi(q, qd, qdd) pi.

The Lagrangian of a rigid body is linear in its *standard inertial parameters* about a frame fixed in the body,

    pi = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz),

the mass, the first moments (c the centre of mass in the body frame) and the inertia tensor about the frame's
origin, in the body frame (I_o = I_c + m (c.c 1 - c c^T), the parallel-axis theorem). With the frame origin o(q),
the rotation R(q) (body to world) and the body-frame angular velocity w, the kinetic energy is

    T = m |v_o|^2 / 2 + v_o . R (w x m c) + w^T I_o w / 2,        V = -g . (m o + R m c),

linear in pi. Its Euler-Lagrange equations are the Newton-Euler equations of the body projected by its Jacobians,

    Q_body = Jo^T R f + Jw^T n,    f = m a + alpha x mc + w x (w x mc),    n = I_o alpha + w x I_o w + mc x a,

with a = R^T (dv_o/dt - gravity) the origin's acceleration in the body frame and alpha the body-frame angular
acceleration (:func:`body_columns`): the same body-Jacobian form as :func:`pmdyn.symbolic.lagrange.derive`, whose
M qdd + h + G it equals (the tests check both, and :func:`lagrangian_columns` forms the columns from
dL/dpi by Euler-Lagrange for a small mechanism).

Which frame: a description places each body's *centre of mass*, ``position``, often at a distance along a link
given by a parameter that enters nowhere else (the SRSPM's ``d_rod``). Those *offset* symbols, the ones of a
body's position that neither the constraints nor its rotation contain, belong to the inertial parameters:
setting them to zero gives the frame origin (:func:`body_frames`), and c = R^T (position - origin) is then
constant in the body. Bodies with the same mass, inertia and offset symbols (the six rods of a hexapod) share
one parameter set: their columns add up (:func:`groups`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import sympy as sp

from ..description.mechanism import Mechanism
from ..description.rotations import skew
from ..errors import ParameterError
from .lagrange import angular_jacobian, simplify_entry, time_derivative_times

__all__ = ["PARAMETERS", "Frame", "Group", "Regressor", "body_frames", "groups", "body_columns", "regressor",
           "lagrangian_columns", "inertia_basis"]

#: the standard inertial parameters of one body, in order
PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def inertia_basis():
    """The six symmetric 3x3 matrices E_k with I = sum I_k E_k, in the order of :data:`PARAMETERS` (xx, xy, xz,
    yy, yz, zz).

    Examples
    --------
    >>> inertia_basis()[1]
    Matrix([
    [0, 1, 0],
    [1, 0, 0],
    [0, 0, 0]])
    """
    out = []
    for r, c in _ENTRIES:
        E = sp.zeros(3)
        E[r, c] = E[c, r] = 1
        out.append(E)
    return out


@dataclass(frozen=True)
class Frame:
    """A body's frame: origin o(q) (world), rotation R(q), the centre of mass c in the frame (constant in the
    body: an expression in the offset symbols), and the offset symbols."""

    body: str
    origin: sp.Matrix
    rotation: sp.Matrix
    com: sp.Matrix
    offsets: tuple


def body_frames(mech: Mechanism):
    """The frame of every body (:class:`Frame`): the offset symbols of its position (neither in the constraints
    nor in its rotation, and moving it along a direction fixed in the body) set to zero give the origin. Raises
    ParameterError if the centre of mass then moves in
    the body frame (the description's position is not origin + R c).

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, Mechanism, rot_y
    >>> th, m, d, g = sp.symbols("theta m d g")
    >>> arm = Body("arm", m, sp.zeros(3), rot_y(th) * sp.Matrix([0, 0, -d]), rot_y(th))
    >>> frame = body_frames(Mechanism("pendulum", (th,), (arm,), sp.Matrix([0, 0, -g])))[0]
    >>> frame.origin.T, frame.com.T, frame.offsets
    (Matrix([[0, 0, 0]]), Matrix([[0, 0, -d]]), (d,))
    """
    fixed = set().union(*(e.free_symbols for e in mech.constraints)) if mech.k else set()
    coords = set(mech.coordinates)
    out = []
    for body in mech.bodies:
        R = sp.Matrix(body.rotation)
        pos = sp.Matrix(body.position)
        candidates = sorted(pos.free_symbols - coords - fixed - R.free_symbols, key=lambda s: s.name)
        # an offset moves the centre of mass along a direction fixed in the body (a link length does not)
        offsets = tuple(s for s in candidates
                        if not ((R.T * pos.diff(s)).applyfunc(simplify_entry).free_symbols & coords))
        origin = pos.subs({s: 0 for s in offsets})
        com = (R.T * (pos - origin)).applyfunc(simplify_entry)
        if com.free_symbols & coords:
            raise ParameterError(f"body {body.name!r}: its centre of mass is not fixed in its frame (R^T (position "
                                 f"- origin) = {list(com)} depends on the coordinates)")
        out.append(Frame(body.name, origin, R, com, offsets))
    return out


@dataclass(frozen=True)
class Group:
    """Bodies that share one set of inertial parameters: their name (the bodies' name without its index), the
    ten symbols of :data:`PARAMETERS` (``<name>_<parameter>``), the bodies, and the standard parameters as
    expressions in the description's parameters (``values``); ``mass``, ``inertia`` (about the centre of mass)
    and ``com`` are the description's."""

    name: str
    symbols: tuple
    bodies: tuple
    values: tuple
    mass: sp.Expr
    inertia: sp.Matrix
    com: sp.Matrix
    offsets: tuple


def _standard(mass, inertia, com):
    """(m, m c, I about the origin) of a body, as a tuple of ten expressions in :data:`PARAMETERS` order."""
    c = sp.Matrix(com)
    Io = sp.Matrix(inertia) + mass * ((c.T * c)[0] * sp.eye(3) - c * c.T)
    return tuple(sp.expand(e) for e in (mass, *(mass * c), *(Io[r, k] for r, k in _ENTRIES)))


def groups(mech: Mechanism, shared=True):
    """The inertial parameter groups of a mechanism (:class:`Group`), in the order of its bodies' first
    appearance: bodies with the same mass, inertia and centre of mass in their frames share one group if
    ``shared``, else every body is its own.

    Examples
    --------
    Two equal point masses on one turning bar share their parameters:

    >>> import sympy as sp
    >>> from pmdyn.description import Body, Mechanism, rot_y
    >>> th, m, g = sp.symbols("theta m g")
    >>> bobs = [Body(f"bob{k}", m, sp.zeros(3), rot_y(th) * sp.Matrix([0, 0, -k]), rot_y(th)) for k in (1, 2)]
    >>> [(grp.name, grp.bodies) for grp in groups(Mechanism("bar", (th,), tuple(bobs), sp.Matrix([0, 0, -g])))]
    [('bob', ('bob1', 'bob2'))]
    """
    frames = {f.body: f for f in body_frames(mech)}
    found = {}
    for body in mech.bodies:
        f = frames[body.name]
        key = (body.mass, sp.ImmutableMatrix(body.inertia), sp.ImmutableMatrix(f.com)) if shared else body.name
        found.setdefault(key, []).append(body)
    out, names = [], set()
    for bodies in found.values():
        b = bodies[0]
        stem = re.sub(r"_?\d+$", "", b.name) if len(bodies) > 1 else b.name
        name = stem if stem not in names else b.name
        names.add(name)
        syms = tuple(sp.Symbol(f"{name}_{p}", real=True) for p in PARAMETERS)
        f = frames[b.name]
        out.append(Group(name, syms, tuple(x.name for x in bodies), _standard(b.mass, b.inertia, f.com), b.mass,
                         sp.ImmutableMatrix(b.inertia), sp.ImmutableMatrix(f.com), f.offsets))
    return out


def accelerations(mech: Mechanism):
    """The acceleration symbols qdd, one per coordinate, named ``<q>_dd``."""
    return tuple(sp.Symbol(f"{c.name}_dd", real=True) for c in mech.coordinates)


def body_columns(frame: Frame, q, qd, qdd, gravity):
    """The ten columns (n x 10, :data:`PARAMETERS` order) of one body's generalised force Jo^T R f + Jw^T n
    (module docstring): its contribution to M qdd + h + G is this matrix times its standard parameters."""
    q, qd, qdd = list(q), sp.Matrix(qd), sp.Matrix(qdd)
    Jo = sp.Matrix(frame.origin).jacobian(q)
    Jw = angular_jacobian(_AsBody(frame.rotation), q)
    R = sp.Matrix(frame.rotation)
    v, w = Jo * qd, Jw * qd
    a_world = Jo * qdd + time_derivative_times(v, q, qd) - sp.Matrix(gravity)
    a = (R.T * a_world).applyfunc(simplify_entry)
    alpha = Jw * qdd + time_derivative_times(w, q, qd).applyfunc(simplify_entry)
    cols = [Jo.T * a_world]
    for k in range(3):
        e = sp.zeros(3, 1)
        e[k] = 1
        f = alpha.cross(e) + w.cross(w.cross(e))
        cols.append(Jo.T * (R * f) + Jw.T * e.cross(a))
    for E in inertia_basis():
        cols.append(Jw.T * (E * alpha + w.cross(E * w)))
    return sp.Matrix.hstack(*cols)


class _AsBody:
    """The rotation of a frame, as the Lagrangian engine's Jacobians read a body."""

    points = None

    def __init__(self, rotation):
        self.rotation = rotation


@dataclass
class Regressor:
    """M qdd + h + G = Phi pi: ``Phi`` (n x 10 per group), in the coordinates q, speeds qd, accelerations qdd and
    the ``parameters`` (the description's parameters that are not inertial: geometry and gravity); ``groups``
    and their standard parameters ``pi`` (symbols, and ``values`` as expressions in the description's
    parameters)."""

    mechanism: Mechanism
    groups: list
    Phi: sp.Matrix
    q: tuple
    qd: tuple
    qdd: tuple
    parameters: tuple

    @property
    def pi(self):
        """The standard parameter symbols, group by group."""
        return tuple(s for g in self.groups for s in g.symbols)

    @property
    def values(self):
        """The standard parameters as expressions in the description's parameters, group by group."""
        return tuple(v for g in self.groups for v in g.values)

    @property
    def inertial(self):
        """The description's inertial parameter symbols (masses, inertia entries, centre-of-mass offsets)."""
        found = set()
        for g in self.groups:
            found |= sp.sympify(g.mass).free_symbols | sp.Matrix(g.inertia).free_symbols | set(g.offsets)
        return tuple(sorted(found, key=lambda s: s.name))


def regressor(mech: Mechanism, shared=True) -> Regressor:
    """Phi with M qdd + h + G = Phi(q, qd, qdd) pi (:class:`Regressor`): every body's :func:`body_columns`, added
    up within its :func:`groups` group.

    Examples
    --------
    >>> import sympy as sp
    >>> from pmdyn.description import Body, Mechanism, rot_y
    >>> th, m, l, g = sp.symbols("theta m l g", real=True)
    >>> bob = Body("bob", m, sp.zeros(3), rot_y(th) * sp.Matrix([0, 0, -l]), rot_y(th))
    >>> reg = regressor(Mechanism("pendulum", (th,), (bob,), sp.Matrix([0, 0, -g])))
    >>> reg.Phi                  # tau = -g sin(theta) m c_z + theta_dd I_yy, with m c_z = -m l
    Matrix([[0, -g*cos(theta), 0, -g*sin(theta), 0, 0, 0, theta_dd, 0, 0]])
    """
    q, qd, qdd = mech.coordinates, mech.speeds(), accelerations(mech)
    grps = groups(mech, shared)
    frames = {f.body: f for f in body_frames(mech)}
    blocks = []
    for grp in grps:
        block = sp.zeros(mech.n, len(PARAMETERS))
        for name in grp.bodies:
            block += body_columns(frames[name], q, qd, qdd, mech.gravity)
        blocks.append(block.applyfunc(simplify_entry))
    Phi = sp.Matrix.hstack(*blocks)
    inertial = set()
    for g in grps:
        inertial |= sp.sympify(g.mass).free_symbols | sp.Matrix(g.inertia).free_symbols | set(g.offsets)
    rest = tuple(p for p in mech.parameters if p not in inertial)
    extra = Phi.free_symbols - set(q) - set(qd) - set(qdd) - set(rest)
    if extra:
        raise ParameterError(f"{mech.name}: the regressor has symbols {sorted(map(str, extra))} that are "
                             "inertial parameters of some body and geometry of another")
    return Regressor(mech, grps, Phi, q, qd, qdd, rest)


def lagrangian_columns(mech: Mechanism, shared=True):
    """Phi by Euler-Lagrange from the Lagrangian, column by column: L = T - V is linear in pi, so column j is
    d/dt(dL_j/dqd) - dL_j/dq with L_j = dL/dpi_j (for small mechanisms: it differentiates the full Lagrangian).
    Returns (L, Phi) with L the Lagrangian in the standard parameter symbols."""
    q, qd, qdd = list(mech.coordinates), list(mech.speeds()), list(accelerations(mech))
    frames = {f.body: f for f in body_frames(mech)}
    L = sp.Integer(0)
    grps = groups(mech, shared)
    g = sp.Matrix(mech.gravity)
    for grp in grps:
        m, mx, my, mz, *I = grp.symbols
        mc = sp.Matrix([mx, my, mz])
        Io = sum((s * E for s, E in zip(I, inertia_basis())), sp.zeros(3))
        for name in grp.bodies:
            f = frames[name]
            R = sp.Matrix(f.rotation)
            v = sp.Matrix(f.origin).jacobian(q) * sp.Matrix(qd)
            w = angular_jacobian(_AsBody(R), q) * sp.Matrix(qd)
            T = m * (v.T * v)[0] / 2 + (v.T * R * skew(w) * mc)[0] + (w.T * Io * w)[0] / 2
            V = -(g.T * (m * sp.Matrix(f.origin) + R * mc))[0]
            L += T - V
    pis = [s for grp in grps for s in grp.symbols]
    cols = []
    for s in pis:
        Lj = sp.diff(L, s)
        col = []
        for qi, qdi in zip(q, qd):
            p = sp.diff(Lj, qdi)
            dpdt = sum((sp.diff(p, a) * b for a, b in zip(q + qd, qd + qdd)), sp.Integer(0))
            col.append(simplify_entry(dpdt - sp.diff(Lj, qi)))
        cols.append(sp.Matrix(col))
    return L, sp.Matrix.hstack(*cols)
