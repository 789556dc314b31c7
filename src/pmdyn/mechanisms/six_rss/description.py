"""The 6-RSS manipulator of thesis §6.3 (Table 6.3) written in the description language.

Six rotary-spherical-spherical legs carry the platform: a crank of length ``L`` turns about a rotary (R)
joint at each base vertex ``b_i``, whose axis is tangent to the base circle, and a coupler of length ``r``
joins the crank tip ``s_i`` to the platform vertex ``p + R(c) a_i`` through two spherical joints
(conventions §6).

Extended configuration space (thesis Ch. 5, mapped to task space as for the SRSPM): 24 coordinates
q_e = (x, y, z, c1, c2, c3, phi_1..6, psi_1..6, theta_1..6) -- the platform pose, the coupler direction
angles and the crank angles (the actuated joints) -- and 18 constraints, three per leg,
``s_i + r v_i - (p + R(c) a_i) = 0`` with

* crank frame ``R_c,i = R_z(rho_i) R_x(theta_i)``, ``rho_i = alpha_i + pi/2`` (``alpha_i`` the polar angle of
  ``b_i``): the local x axis is the joint axis and the local z axis runs along the crank;
  ``s_i = b_i + L R_c,i e_z = b_i + L (sin rho sin theta, -cos rho sin theta, cos theta)``;
* coupler direction ``v_i = R_y(phi_i) R_x(psi_i) e_z`` in **world** axes.

Each coupler is spherical at both ends (R-S-S), so besides its direction ``v_i`` (two angles) it may spin
about its own axis: a passive freedom that no joint loads. Three coupler models are offered
(``coupler=`` of :func:`extended_mechanism`):

* ``"free"`` (the default, the mechanism as built): the spin is free. For a coupler whose inertia is
  axisymmetric about its axis (``I_xx = I_yy``, no products of inertia; its COM is on the axis by
  construction), the spin angle ``sigma`` of the orientation ``R_y(phi) R_x(psi) R_z(sigma)`` is cyclic:
  neither the kinetic nor the potential energy depends on it, and no joint applies a torque about the axis,
  so its momentum ``p = I_zz (Omega_z + sigmadot)`` is conserved. Every motion here starts with the coupler's
  spin at rest, ``p = 0``, and Routh's reduction at ``p = 0`` gives exactly the two-angle model with the axial
  term of the coupler's rotational kinetic energy removed: the coupler frame ``R_y(phi) R_x(psi)`` carrying the
  inertia ``diag(I_xx, I_xx, 0)``. :func:`spin_reduction` derives this (and refuses a coupler inertia for which
  the spin is not cyclic); :class:`SixRSSParameters` refuses a non-axisymmetric coupler inertia.
* ``"slaved"`` (formerly ``"consistent"``, still accepted under that name): the coupler is the rigid body
  whose orientation is ``R_y(phi_i) R_x(psi_i)``, its spin tied to the two world-axes angles, so the axial
  inertia ``I_zz`` enters through the spin rate ``Omega_z = -phidot sin(psi)`` that this parametrisation
  imposes (it differs between legs that the mechanism's symmetry makes alike). The coupler is a thin rod
  (``I_zz`` is 3e-4 of ``I_xx``), so the difference from ``"free"`` is small, but it is a modelling error: an
  engine with spherical couplers (:mod:`pmdyn.mechanisms.six_rss.pinocchio`) agrees with ``"free"`` to
  round-off and differs from ``"slaved"`` by some 2e-5 in the relative accelerations.
* ``"companion"``: the companion notebook places the coupler with these world-axes angles but builds its
  angular-velocity Jacobian from ``R_z(rho) R_x(theta) R_y(phi) R_x(psi)``, as if the angles were relative to
  the crank (conventions §8 item 13). It is kept to measure what that slip changes.

Every mechanical parameter is a symbol. :func:`parameter_values` maps a :class:`SixRSSParameters` onto them.
"""

from __future__ import annotations

import sys

from dataclasses import dataclass, field

import numpy as np
from ...lazy import sympy as sp

from ...description import (Body, Mechanism, indexed_symbols, inertia_symbols, inertia_values, platform_frame,
                             point_symbols, rot_x, rot_y, rot_z)
from ...errors import ParameterError
from ...description.geometry import semi_regular_vertices, solid_cylinder
# the thesis's 6-RSS carries the SRSPM's platform (the companion's CAD values)
from ...data import CAD_PLATFORM_INERTIA, CAD_PLATFORM_MASS

LEGS = range(1, 7)
POSE = ("x", "y", "z", "c1", "c2", "c3")

# companion-code data of the 6-RSS (conventions §6), SI
_STEEL_RHO = 7858.0          # kg/m^3
_ROD_RADIUS = 0.005          # m, solid rods (r_o = 0.005, r_i = 0)
_PAYLOAD = 200.0             # kg added to the CAD platform mass; the platform inertia is left unchanged
_THESIS_GEOMETRY = dict(r_b=1.0, r_t=0.6, gamma_t=0.4040437218)


@dataclass(frozen=True, eq=False)
class SixRSSParameters:
    """Mechanical parameters of the 6-RSS manipulator (SI units), immutable.

    ``base_points`` (6, 3) world coordinates of the R-joint centres ``b_i`` (m); ``platform_points`` (6, 3)
    platform-frame coordinates of the platform spherical joints (m); ``crank_length`` ``L`` and
    ``coupler_length`` ``r`` (m); masses (kg) and inertias about the COM in the body frame, ``z`` along the
    link (kg m^2), the coupler's axisymmetric about it (see :func:`spin_reduction`); ``crank_com`` / ``coupler_com`` the
    COM distance from the lower end of the link (m);
    the platform mass and inertia about its centre; ``gravity`` (m/s^2, along ``-z``).
    Geometry inputs ``r_b, r_t, gamma_b, gamma_t`` are kept for the tables.

    Examples
    --------
    >>> P = SixRSSParameters.thesis()
    >>> P.base_points.shape, P.platform_points.shape, P.gravity
    ((6, 3), (6, 3), 9.8)
    """

    base_points: np.ndarray
    platform_points: np.ndarray
    crank_length: float
    coupler_length: float
    crank_mass: float
    crank_inertia: np.ndarray
    crank_com: float
    coupler_mass: float
    coupler_inertia: np.ndarray
    coupler_com: float
    platform_mass: float
    platform_inertia: np.ndarray
    gravity: float
    geometry: dict = field(default_factory=dict)

    def __post_init__(self):
        set_ = object.__setattr__
        for name, shape in (("base_points", (6, 3)), ("platform_points", (6, 3)), ("crank_inertia", (3, 3)),
                            ("coupler_inertia", (3, 3)), ("platform_inertia", (3, 3))):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != shape or not np.isfinite(a).all():
                raise ParameterError(f"{name} must be a finite {shape} array, got {a!r}")
            a.setflags(write=False)
            set_(self, name, a)
        I = self.coupler_inertia
        if not axisymmetric(I):
            raise ParameterError(
                "coupler_inertia must be axisymmetric about the coupler's axis z (I_xx = I_yy, no products of "
                "inertia): only then is the spin of an S-S coupler a cyclic coordinate that can be reduced "
                f"away (see spin_reduction), got {I.tolist()!r}")
        for name in ("crank_length", "coupler_length", "crank_mass", "coupler_mass", "platform_mass", "gravity"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0:
                raise ParameterError(f"{name} must be a positive finite number, got {v!r}")
            set_(self, name, v)
        for name in ("crank_com", "coupler_com"):
            set_(self, name, float(getattr(self, name)))

    @property
    def crank_axis_angles(self):
        """``rho_i = alpha_i + pi/2`` (rad): the R-joint axis is tangent to the base circle at ``b_i``."""
        b = self.base_points
        return np.arctan2(b[:, 1], b[:, 0]) + np.pi / 2

    @classmethod
    def thesis(cls, payload=_PAYLOAD, gravity=9.8):
        """The companion notebook's 6-RSS (thesis Table 6.3): r_b = 1, r_t = 0.6, gamma_t = 0.4040437218,
        gamma_b = 2 gamma_t; solid steel rods of radius 5 mm, L = 0.82, r = 0.7; a 200 kg payload on the
        CAD platform (whose inertia is left unchanged, conventions §6)."""
        g = dict(_THESIS_GEOMETRY)
        g["gamma_b"] = 2 * g["gamma_t"]
        L, r = 0.82, 0.7
        m_l, I_l = solid_cylinder(_STEEL_RHO, _ROD_RADIUS, L)
        m_r, I_r = solid_cylinder(_STEEL_RHO, _ROD_RADIUS, r)
        return cls(base_points=semi_regular_vertices(g["r_b"], g["gamma_b"]),
                   platform_points=semi_regular_vertices(g["r_t"], g["gamma_t"]),
                   crank_length=L, coupler_length=r, crank_mass=m_l, crank_inertia=I_l, crank_com=L / 2,
                   coupler_mass=m_r, coupler_inertia=I_r, coupler_com=r / 2,
                   platform_mass=CAD_PLATFORM_MASS + payload, platform_inertia=np.diag(CAD_PLATFORM_INERTIA),
                   gravity=gravity, geometry=g)


#: relative tolerance (of the largest inertia entry) of :func:`axisymmetric`
AXISYMMETRY_TOL = 1e-12


def axisymmetric(inertia, tol=AXISYMMETRY_TOL) -> bool:
    """True if the body-frame inertia (3, 3) is axisymmetric about z: I_xx = I_yy and no products of inertia,
    within ``tol`` times its largest entry."""
    I = np.asarray(inertia, dtype=float)
    scale = tol * max(float(np.max(np.abs(I))), np.finfo(float).tiny)
    return (abs(I[0, 0] - I[1, 1]) <= scale and abs(I[0, 1]) <= scale and abs(I[0, 2]) <= scale
            and abs(I[1, 2]) <= scale)


def spin_reduction(inertia):
    """Routh's reduction of a coupler's spin about its own axis, at zero spin momentum (symbolic).

    The coupler's orientation with its spin is ``R_c R_z(sigma)``, ``R_c`` the frame of its two direction
    angles, whose body-frame angular velocity is ``Omega``. The body-frame angular velocity of the coupler is
    then ``R_z(sigma)^T Omega + sigmadot e_z`` and its rotational kinetic energy
    ``T = 1/2 omega^T I omega``. If ``dT/dsigma = 0`` (``sigma`` is cyclic: the potential energy does not
    depend on it either, the COM being on the axis, and the spherical joints on the axis apply no torque about
    it), the momentum ``p = dT/dsigmadot`` is conserved. Routh's function at ``p = 0``,
    ``R = T - p sigmadot`` with ``sigmadot`` solved from ``p = 0``, is a quadratic form in ``Omega`` alone; its
    Hessian is the inertia the coupler frame ``R_c`` carries in the reduced model.

    Parameters
    ----------
    inertia : 3x3 sympy Matrix, the coupler's inertia about its COM, z along the coupler

    Returns
    -------
    (reduced, details) : the reduced 3x3 inertia and a dict with ``T``, ``p``, ``sigmadot`` (the solution of
    ``p = 0``) and ``routhian``.

    Raises
    ------
    ParameterError
        if ``sigma`` is not cyclic for this inertia (a coupler not axisymmetric about its axis).

    Examples
    --------
    >>> import sympy as sp
    >>> I_t, I_a = sp.symbols("I_t I_a", positive=True)
    >>> spin_reduction(sp.diag(I_t, I_t, I_a))[0]
    Matrix([
    [I_t,   0, 0],
    [  0, I_t, 0],
    [  0,   0, 0]])
    """
    Omega = sp.Matrix(sp.symbols("Omega_x Omega_y Omega_z", real=True))
    sigma, sigmadot = sp.symbols("sigma sigmadot", real=True)
    omega = rot_z(sigma).T * Omega + sigmadot * sp.Matrix([0, 0, 1])
    T = sp.expand((omega.T * inertia * omega)[0, 0] / 2)
    if sp.simplify(sp.diff(T, sigma)) != 0:
        raise ParameterError("the coupler's spin is not cyclic for this inertia (it is not axisymmetric about the "
                             "coupler's axis): its spin is a true degree of freedom that Routh's reduction cannot "
                             f"remove, inertia {inertia.tolist()!r}")
    p = sp.diff(T, sigmadot)
    (rate,) = sp.solve(sp.Eq(p, 0), sigmadot)
    routhian = sp.simplify((T - p * sigmadot).subs(sigmadot, rate))
    reduced = sp.simplify(sp.hessian(routhian, list(Omega)))
    if reduced.has(sigma):
        raise ParameterError(f"the reduced coupler inertia depends on its spin angle: {reduced!r}")
    return reduced, dict(T=T, p=p, sigmadot=rate, routhian=routhian)


def coupler_body_inertia(model="free"):
    """The inertia (symbols ``I_r_..``) the coupler frame ``R_y(phi) R_x(psi)`` carries in the coupler
    ``model``: the full tensor for ``"slaved"`` and ``"companion"``; for ``"free"`` the spin-reduced inertia of
    :func:`spin_reduction` of the axisymmetric tensor ``diag(I_r_xx, I_r_xx, I_r_zz)`` (the condition under
    which the reduction is exact, checked on the numbers by :class:`SixRSSParameters`)."""
    I = inertia_symbols("I_r")
    if _coupler_model(model) != "free":
        return I
    return spin_reduction(sp.diag(I[0, 0], I[0, 0], I[2, 2]))[0]


#: the coupler models of :func:`extended_mechanism`, and the names they are also known by
COUPLERS = ("free", "slaved", "companion")
_ALIASES = {"consistent": "slaved"}


def _coupler_model(coupler):
    model = _ALIASES.get(coupler, coupler)
    if model not in COUPLERS:
        raise ParameterError(f"coupler must be one of {COUPLERS} (or 'consistent', the former name of 'slaved'), "
                             f"got {coupler!r}")
    return model


def coordinates():
    """The 24 extended coordinates in the companion order (pose, phi, psi, theta)."""
    return (tuple(sp.symbols(" ".join(POSE), real=True)),
            *(indexed_symbols(name, LEGS) for name in ("phi", "psi", "theta")))


def _leg_symbols(i):
    b = point_symbols(f"b{i}")
    a = point_symbols(f"a{i}")
    return b, a, sp.Symbol(f"rho{i}", real=True)


def crank_rotation(rho, theta):
    """Crank frame: R_z(rho) R_x(theta); x is the R-joint axis, z runs along the crank."""
    return rot_z(rho) * rot_x(theta)


def coupler_rotation(phi, psi):
    """Coupler frame in world axes: R_y(phi) R_x(psi); z runs along the coupler."""
    return rot_y(phi) * rot_x(psi)


def extended_mechanism(name="six-rss-ecs", coupler="free"):
    """The 6-RSS in its extended configuration space (24 coordinates, 18 constraints).

    Bodies: the platform (pose from x and c), and per leg the crank (COM ``d_l`` from ``b_i`` along it,
    rotating with R_z(rho_i) R_x(theta_i)) and the coupler (COM ``d_r`` from the crank tip along it, placed by
    the world-axes R_y(phi_i) R_x(psi_i)). Inputs: the six motor torques tau_1..tau_6 (N m), the generalised
    forces of theta_1..theta_6.

    ``coupler`` (see the module docstring):

    * ``"free"`` -- the coupler's spin about its own axis is free (the mechanism as built). Exact for an
      axisymmetric coupler whose spin starts at rest: the coupler frame carries the spin-reduced inertia of
      :func:`spin_reduction`, ``diag(I_r_xx, I_r_xx, 0)``;
    * ``"slaved"`` (alias ``"consistent"``) -- the coupler turns with R_y(phi) R_x(psi), its spin slaved to
      the two angles, carrying its full inertia;
    * ``"companion"`` -- placed with R_y(phi) R_x(psi), but turning (angular velocity, inertia frame) with
      R_z(rho) R_x(theta) R_y(phi) R_x(psi) (conventions §8 item 13); it exists only to measure what that slip
      changes.
    """
    coupler = _coupler_model(coupler)
    if coupler != "free" and name == "six-rss-ecs":
        name = f"six-rss-ecs-{coupler}"
    pose, phi, psi, theta = coordinates()
    m_p, m_l, m_r, d_l, d_r, L, r, g = sp.symbols("m_p m_l m_r d_l d_r L r g", real=True)
    I_p, I_l, I_r = inertia_symbols("I_p"), inertia_symbols("I_l"), coupler_body_inertia(coupler)
    p, R = platform_frame(pose)
    bodies = [Body("platform", m_p, I_p, p, R)]
    eta = []
    ez = sp.Matrix([0, 0, 1])
    tau = indexed_symbols("tau", LEGS)
    for i in LEGS:
        b, a, rho = _leg_symbols(i)
        Rc = crank_rotation(rho, theta[i - 1])
        Rr = coupler_rotation(phi[i - 1], psi[i - 1])
        w, v = Rc * ez, Rr * ez
        s = b + L * w
        bodies.append(Body(f"crank{i}", m_l, I_l, b + d_l * w, Rc))
        turn = Rc * Rr if coupler == "companion" else Rr
        bodies.append(Body(f"coupler{i}", m_r, I_r, s + d_r * v, turn))
        eta.extend(list(s + r * v - (p + R * a)))
    coords = pose + phi + psi + theta
    forces = [0] * 18 + list(tau)
    mech = Mechanism(name, coords, bodies, gravity=(0, 0, -g), constraints=eta, inputs=tau, forces=forces)
    # every coupler model takes the same run-time parameters (those of parameter_values), even where the
    # reduction leaves some of the coupler's inertia entries out of the expressions
    used = set(mech.parameters)
    if set(inertia_symbols("I_r")) <= used:
        return mech
    parameters = tuple(sorted(used | set(inertia_symbols("I_r")), key=lambda s: s.name))
    return Mechanism(name, coords, bodies, gravity=(0, 0, -g), constraints=eta, inputs=tau, forces=forces,
                     parameters=parameters)


def parameter_values(params: SixRSSParameters) -> dict:
    """The numeric value of every parameter symbol of :func:`extended_mechanism`, by symbol name."""
    v = {"m_p": params.platform_mass, "m_l": params.crank_mass, "m_r": params.coupler_mass,
         "d_l": params.crank_com, "d_r": params.coupler_com, "L": params.crank_length,
         "r": params.coupler_length, "g": params.gravity}
    for prefix, I in (("I_p", params.platform_inertia), ("I_l", params.crank_inertia),
                      ("I_r", params.coupler_inertia)):
        v.update(inertia_values(prefix, I))
    rho = params.crank_axis_angles
    for i in LEGS:
        v[f"rho{i}"] = float(rho[i - 1])
        for j, ax in enumerate("xyz"):
            v[f"b{i}_{ax}"] = float(params.base_points[i - 1, j])
            v[f"a{i}_{ax}"] = float(params.platform_points[i - 1, j])
    return {k: float(val) for k, val in v.items()}


# guards of the closed-form inverse kinematics: every value must be > 0 where the map is valid
MIN_REACH_MARGIN = 1e-12   # sqrt(A^2 + B^2) - |C| (m^2): at 0 the crank and coupler are aligned (the loop
                           # is at the edge of its workspace, the two crank branches meet)
MIN_COS_PSI = 1e-9         # below this phi = atan2(v_x, v_z) is undefined (coupler gimbal)


def stroke_symbols():
    """The 6-RSS has no stroke limits: no run-time limit symbols."""
    return ()


def ik_coefficients(d, rho, L, r):
    """(A, B, C) of ``A cos theta + B sin theta + C = 0``, the loop closure ``|d - L w(theta)| = r`` of one leg,
    ``d = p + R a_i - b_i`` (works on sympy and numpy alike)."""
    dx, dy, dz = d[0], d[1], d[2]
    symbolic = "sympy" in sys.modules and isinstance(rho, sp.Basic)     # (numbers need no sympy imported)
    sin, cos = (sp.sin, sp.cos) if symbolic else (np.sin, np.cos)
    A = -2 * L * dz
    B = -2 * L * (dx * sin(rho) - dy * cos(rho))
    C = dx ** 2 + dy ** 2 + dz ** 2 + L ** 2 - r ** 2
    return A, B, C


def inverse_kinematics():
    """The closed-form inverse kinematics of the extended coordinates (conventions §6), symbolically.

    For every leg, with ``d_i = p + R(c) a_i - b_i``: ``theta_i = atan2(B, A) - acos(-C / sqrt(A^2 + B^2))``
    (the companion's branch), the crank tip ``s_i = b_i + L w(theta_i)``, the coupler direction
    ``v_i = (p + R a_i - s_i) / r``, ``psi_i = atan2(-v_y, sqrt(v_x^2 + v_z^2))``, ``phi_i = atan2(v_x, v_z)``.

    Returns ``(values, guards)``: ``values`` maps each of phi_1..6, psi_1..6, theta_1..6 to its expression in
    the pose and the parameters; ``guards`` is a list of ``(leg, reason, expression)`` whose expression is
    positive exactly where the map is valid: ``reach`` (|C| < sqrt(A^2 + B^2)) and ``gimbal`` (cos psi > 0).
    """
    pose, phi, psi, theta = coordinates()
    L, r = sp.symbols("L r", real=True)
    p, R = platform_frame(pose)
    values, guards = {}, []
    for i in LEGS:
        b, a, rho = _leg_symbols(i)
        d = p + R * a - b
        A, B, C = ik_coefficients(d, rho, L, r)
        n = sp.sqrt(A ** 2 + B ** 2)
        th = sp.atan2(B, A) - sp.acos(-C / n)
        w = sp.Matrix([sp.sin(rho) * sp.sin(th), -sp.cos(rho) * sp.sin(th), sp.cos(th)])
        vx, vy, vz = (d - L * w) / r
        h = sp.sqrt(vx ** 2 + vz ** 2)
        values[phi[i - 1]] = sp.atan2(vx, vz)
        values[psi[i - 1]] = sp.atan2(-vy, h)
        values[theta[i - 1]] = th
        guards += [(i, "reach", n - sp.Abs(C) - MIN_REACH_MARGIN), (i, "gimbal", h - MIN_COS_PSI)]
    return values, guards


def ik(params: SixRSSParameters, x):
    """Numeric closed-form IK of one pose x = (x, y, z, c1, c2, c3): (theta, phi, psi), each shape (6,).

    The same branch and formulas as :func:`inverse_kinematics`, in numpy (the reference the symbolic map is
    tested against). Raises :class:`~pmdyn.errors.KinematicsError` outside the workspace or at the gimbal."""
    from ...errors import KinematicsError
    from ...kinematics.rotations import cayley as cayley_np

    x = np.asarray(x, dtype=float)
    if x.shape != (6,) or not np.isfinite(x).all():
        raise KinematicsError(f"x must be 6 finite numbers, got {x!r}")
    R = cayley_np(x[3:])
    d = x[:3] + params.platform_points @ R.T - params.base_points
    rho = params.crank_axis_angles
    L, r = params.crank_length, params.coupler_length
    A, B, C = ik_coefficients(d.T, rho, L, r)
    n = np.hypot(A, B)
    bad = ~(np.abs(C) < n - MIN_REACH_MARGIN)
    if bad.any():
        i = int(np.argmax(bad)) + 1
        raise KinematicsError(f"leg {i} cannot reach the pose {x.tolist()}: |C| >= sqrt(A^2 + B^2)")
    theta = np.arctan2(B, A) - np.arccos(-C / n)
    w = np.column_stack([np.sin(rho) * np.sin(theta), -np.cos(rho) * np.sin(theta), np.cos(theta)])
    v = (d - L * w) / r
    h = np.hypot(v[:, 0], v[:, 2])
    if (h <= MIN_COS_PSI).any():
        i = int(np.argmax(h <= MIN_COS_PSI)) + 1
        raise KinematicsError(f"coupler {i} at its gimbal singularity (cos psi = 0) at the pose {x.tolist()}")
    return theta, np.arctan2(v[:, 0], v[:, 2]), np.arctan2(-v[:, 1], h)


def inertial_values(params: SixRSSParameters, values) -> SixRSSParameters:
    """A copy of ``params`` with the inertial parameters of :func:`extended_mechanism` (the masses, the inertia
    entries and the centre-of-mass offsets ``d_l``, ``d_r``) set from ``values`` ({symbol name: value}); those
    not given are kept (the inverse of :func:`parameter_values` on them). A coupler inertia given by ``I_r_xx``
    alone (the free coupler's transverse inertia) sets both transverse entries."""
    from dataclasses import replace
    from ...description.inertial import inertial_fields
    scalars = {"m_p": "platform_mass", "m_l": "crank_mass", "m_r": "coupler_mass", "d_l": "crank_com",
               "d_r": "coupler_com"}
    inertias = {"I_p": "platform_inertia", "I_l": "crank_inertia", "I_r": "coupler_inertia"}
    fields = inertial_fields(params, values, scalars, inertias)
    names = {str(k) for k in dict(values)}
    if "I_r_xx" in names and "I_r_yy" not in names:
        # the free coupler's one transverse inertia (coupler_body_inertia): both transverse entries, so that the
        # tensor stays axisymmetric
        I = fields["coupler_inertia"]
        I[1, 1] = I[0, 0]
    return replace(params, **fields)
