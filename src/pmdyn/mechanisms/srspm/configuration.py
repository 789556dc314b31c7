"""The SRSPM in its configuration space (thesis Sec. 2.3 and 4.2; companion conventions §4.1).

18 coordinates q = (phi_1..6, psi_1..6, l_1..6) -- the U-joint angles and the leg lengths, passive first,
the actuated theta = l = q[12:18] last (the companion order) -- and 12 rigid-body constraints on the leg
tips a_i(q) = b_i + l_i R_y(phi_i) R_x(psi_i) e_z (thesis Eq. 4.1), in the companion notebook's order:

* eta_1..eta_5 = |a_k - a_{k+1}|^2 - |a_{l,k} - a_{l,k+1}|^2 (k = 1..5), eta_6 the same for the pair (6, 1)
  (the six edges);
* eta_7, eta_8, eta_9 = |a_1 - a_j|^2 - |a_{l,1} - a_{l,j}|^2 for j = 3, 4, 5 (the diagonals from vertex 1:
  with the edges they triangulate the hexagon as the fan 1-2-3, 1-3-4, 1-4-5, 1-5-6);
* eta_10 = (a_1 - a_3).[(a_1 - a_2) x (a_1 - a_4)], eta_11 = (a_1 - a_4).[(a_1 - a_3) x (a_1 - a_5)],
  eta_12 = (a_1 - a_5).[(a_1 - a_4) x (a_1 - a_6)] (coplanarity).

The parameter symbols are those of the extended-configuration-space (ECS) model
(:func:`pmdyn.mechanisms.srspm.description.extended_mechanism`), so
:func:`pmdyn.mechanisms.srspm.description.parameter_values`
serves both: joint points b_i, a_{l,i}, masses, full symmetric inertias, centre-of-mass offsets and g.
The leg bodies are exactly those of the ECS model (rod and cylinder per leg, turning with the U-joint).

The platform has no coordinates of its own: its pose is computed from the leg tips (conventions §4.1):

* position p = (a_1 + ... + a_6) / 6;
* orientation from e_y = (a_1 - a_6) / d_16, e_56 = (a_5 - a_6) / d_56, e_z = (e_y x e_56) / s and
  e_x = e_y x e_z, where d_16 = |a_{l,1} - a_{l,6}|, d_56 = |a_{l,5} - a_{l,6}| are the nominal edge lengths and
  s = |(a_{l,1} - a_{l,6}) x (a_{l,5} - a_{l,6})| / (d_16 d_56) the sine of the nominal angle between those
  edges, all written as expressions in the parameter symbols.

Here R = [e_x e_y e_z] has the body axes as its **columns** (body frame -> world frame, the convention of
every :class:`~pmdyn.description.Body`), so that the engine's body-frame angular velocity (R^T Rdot)^vee is
the one the body-frame platform inertia multiplies. The companion notebook stacks (e_x, e_y, e_z) as
**rows**, i.e. it differentiates R^T: its platform "J_omega" = (R dR^T/dq)^vee is minus the world-frame
angular velocity, which it pairs with the body-frame I_p (conventions §8 item 10). That is exact only at
R = I or for rotations about z (I_xx = I_yy); we do not reproduce it.

The body frame built this way is the ECS platform frame -- origin at the hexagon centre, local x axis
bisecting side 6-1, local plane z = 0 -- provided the nominal platform points satisfy what the construction
assumes, as the thesis's semi-regular hexagon does: their centroid is the frame origin, a_{l,1} - a_{l,6} is
along +y and all a_{l,i} lie in z = 0 (:func:`check_platform_frame` verifies a parameter set). On the
constraint manifold R is then a rotation and (p, R) equals the ECS pose (p, cayley(c)); off it (the
configuration-space simulation has no constraint stabilisation) R is merely the matrix of the formula.

This module only describes the mechanism. Its dynamics are derived in
:mod:`pmdyn.mechanisms.srspm.classical` (:func:`~pmdyn.mechanisms.srspm.classical.derive_composed`): the
plain engine route (:func:`pmdyn.symbolic.derive` on this mechanism) is correct but too expensive, because the
platform rotation is a cubic polynomial in the tips whose angular-velocity Jacobian the engine expands term
by term (the thesis's Table 4.1: 13 MB for M and 748 MB for C in Mathematica).
"""

from __future__ import annotations

import numpy as np
from ...lazy import sympy as sp

from ...description import Body, Mechanism
from ...description import inertia_symbols
from .description import LEGS, coordinates, leg_rotation, parameter_values  # noqa: F401 (re-exported)

#: Pairs of the edge constraints eta_1..eta_6 and the diagonals eta_7..eta_9 (1-based vertex numbers).
EDGES = ((1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 1))
DIAGONALS = ((1, 3), (1, 4), (1, 5))
#: Coplanarity eta_10..12: (i, j, k, m) -> (a_i - a_j).[(a_i - a_k) x (a_i - a_m)].
COPLANAR = ((1, 3, 2, 4), (1, 4, 3, 5), (1, 5, 4, 6))

PHI = slice(0, 6)
PSI = slice(6, 12)
LENGTHS = slice(12, 18)


# -- the platform frame from three tips: one formula for sympy and numpy ----------------------------
def _sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def nominal_constants(local, sqrt):
    """(d_16, d_56, s) from the six platform-frame points ``local[i]`` (0-based) with the given sqrt:
    the nominal edge lengths |a_l1 - a_l6|, |a_l5 - a_l6| and the sine of the angle between those edges."""
    u, w = _sub(local[0], local[5]), _sub(local[4], local[5])
    d16, d56 = sqrt(_dot(u, u)), sqrt(_dot(w, w))
    n = _cross(u, w)
    return d16, d56, sqrt(_dot(n, n)) / (d16 * d56)


def platform_axes(a1, a5, a6, d16, d56, s):
    """The platform axes (e_x, e_y, e_z) in world coordinates from the tips a_1, a_5, a_6 (conventions §4.1).

    e_y = (a_1 - a_6)/d_16, e_56 = (a_5 - a_6)/d_56, e_z = (e_y x e_56)/s, e_x = e_y x e_z. Works on sympy
    expressions and on floats alike (component lists in, component lists out).
    """
    ey = [c / d16 for c in _sub(a1, a6)]
    e56 = [c / d56 for c in _sub(a5, a6)]
    ez = [c / s for c in _cross(ey, e56)]
    ex = _cross(ey, ez)
    return ex, ey, ez


def tips_numeric(params, q):
    """Leg tips a_i = b_i + l_i R_y(phi_i) R_x(psi_i) e_z (m), shape (6, 3), at q = (phi, psi, l)."""
    q = np.asarray(q, dtype=float)
    phi, psi, l = q[PHI], q[PSI], q[LENGTHS]
    u = np.stack([np.sin(phi) * np.cos(psi), -np.sin(psi), np.cos(phi) * np.cos(psi)], axis=-1)
    return params.base_points + l[:, None] * u


def platform_pose_numeric(params, q):
    """(p, R): the platform centre (m) and the rotation with columns (e_x, e_y, e_z) built from the tips of
    q exactly as in :func:`configuration_mechanism` (floats)."""
    a = tips_numeric(params, q)
    d16, d56, s = nominal_constants(params.platform_points, np.sqrt)
    ex, ey, ez = platform_axes(a[0], a[4], a[5], d16, d56, s)
    return a.mean(axis=0), np.column_stack([ex, ey, ez])


def check_platform_frame(params, tol=1e-9):
    """Raise ParameterError unless the tip construction of the platform frame reproduces the ECS platform
    frame for these nominal points: centroid at the origin, a_l1 - a_l6 along +y, all points in z = 0 and
    a right-handed (e_x, e_y, e_z) at R = I. ``tol`` is in m."""
    from ...errors import ParameterError

    al = params.platform_points
    scale = max(1.0, float(np.max(np.abs(al))))
    problems = []
    if np.max(np.abs(al.mean(axis=0))) > tol * scale:
        problems.append(f"their centroid {al.mean(axis=0)} is not the frame origin")
    if np.max(np.abs(al[:, 2])) > tol * scale:
        problems.append("they do not all lie in the local plane z = 0")
    u = al[0] - al[5]
    if abs(u[0]) > tol * scale or u[1] <= 0:
        problems.append("a_l1 - a_l6 is not along +y")
    d16, d56, s = nominal_constants(al, np.sqrt)
    ex, ey, ez = platform_axes(al[0], al[4], al[5], d16, d56, s)
    if not problems and np.max(np.abs(np.column_stack([ex, ey, ez]) - np.eye(3))) > 1e-9:
        problems.append("the tips at R = I do not give the identity frame (e_z would point down)")
    if problems:
        raise ParameterError("the configuration-space platform frame (conventions §4.1) needs nominal platform "
                             "points in which " + "; ".join(problems))


# -- the mechanism ------------------------------------------------------------------------------------
def tip_symbols():
    """Symbols for the 18 tip coordinates (tip{i}_x, tip{i}_y, tip{i}_z), leg-major."""
    return tuple(sp.symbols(" ".join(f"tip{i}_{ax}" for i in LEGS for ax in "xyz"), real=True))


def _local_points():
    return [list(sp.symbols(f"a{i}_x a{i}_y a{i}_z", real=True)) for i in LEGS]


def platform_in_tips():
    """The platform pose as a function of the leg tips: (tips, tips_q, p(tips), R(tips)).

    ``tips`` are the 18 symbols of :func:`tip_symbols`, ``tips_q`` their expressions
    b_i + l_i R_y(phi_i) R_x(psi_i) e_z in the coordinates, ``p`` and ``R`` (columns = body axes) polynomial
    in the tips with parameter-expression coefficients. :func:`configuration_mechanism`'s platform body is
    exactly ``p.xreplace(dict(zip(tips, tips_q)))`` and the same for ``R``; the composed derivation of
    :mod:`pmdyn.mechanisms.srspm.classical` differentiates through this intermediate level.
    """
    _, phi, psi, l = coordinates()
    ez = sp.Matrix([0, 0, 1])
    tips = tip_symbols()
    tips_q = []
    for i in LEGS:
        b = sp.Matrix(sp.symbols(f"b{i}_x b{i}_y b{i}_z", real=True))
        tips_q.extend(b + l[i - 1] * leg_rotation(phi[i - 1], psi[i - 1]) * ez)
    a = [tips[3 * k:3 * k + 3] for k in range(6)]
    d16, d56, s = nominal_constants(_local_points(), sp.sqrt)
    ex, ey, ez_ = platform_axes(a[0], a[4], a[5], d16, d56, s)
    R = sp.Matrix([ex, ey, ez_]).T                      # columns = body axes in world coordinates
    p = sp.Matrix([sum(ai[k] for ai in a) / 6 for k in range(3)])
    return tips, tuple(tips_q), p, R


def configuration_mechanism(name="srspm-configuration"):
    """The SRSPM in its configuration space: 18 coordinates (phi, psi, l), 12 constraints, 13 bodies.

    Bodies: the platform (pose from the tips, see the module docstring) and, per leg, the rod (COM ``d_rod``
    below the platform joint) and the cylinder (COM ``d_cyl`` above the base joint), as in the ECS model.
    Inputs: the six actuator forces f_1..f_6 along the legs (N), the generalised forces of l_1..l_6.
    """
    _, phi, psi, l = coordinates()
    m_p, m_rod, m_cyl, d_rod, d_cyl, g = sp.symbols("m_p m_rod m_cyl d_rod d_cyl g", real=True)
    I_p, I_rod, I_cyl = inertia_symbols("I_p"), inertia_symbols("I_rod"), inertia_symbols("I_cyl")
    ez = sp.Matrix([0, 0, 1])
    f = sp.symbols(" ".join(f"f_{i}" for i in LEGS), real=True)
    legs = []
    for i in LEGS:
        b = sp.Matrix(sp.symbols(f"b{i}_x b{i}_y b{i}_z", real=True))
        Ri = leg_rotation(phi[i - 1], psi[i - 1])
        u = Ri * ez
        legs.append(Body(f"rod{i}", m_rod, I_rod, b + (l[i - 1] - d_rod) * u, Ri))
        legs.append(Body(f"cylinder{i}", m_cyl, I_cyl, b + d_cyl * u, Ri))
    tips_sym, tips_q, p_a, R_a = platform_in_tips()
    rep = dict(zip(tips_sym, tips_q))
    platform = Body("platform", m_p, I_p, p_a.xreplace(rep), R_a.xreplace(rep))
    tips = [list(tips_q[3 * k:3 * k + 3]) for k in range(6)]
    local = _local_points()
    eta = []
    for i, j in EDGES + DIAGONALS:
        d, dl = _sub(tips[i - 1], tips[j - 1]), _sub(local[i - 1], local[j - 1])
        eta.append(_dot(d, d) - _dot(dl, dl))
    for i, j, k, m in COPLANAR:
        a = tips[i - 1]
        eta.append(_dot(_sub(a, tips[j - 1]), _cross(_sub(a, tips[k - 1]), _sub(a, tips[m - 1]))))
    coords = tuple(phi) + tuple(psi) + tuple(l)
    forces = [0] * 12 + list(f)
    return Mechanism(name, coords, [platform] + legs, gravity=(0, 0, -g), constraints=eta, inputs=f,
                     forces=forces)
