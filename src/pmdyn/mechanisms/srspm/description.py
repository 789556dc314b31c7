"""The semi-regular Stewart platform manipulator (SRSPM) written in the description language.

Extended configuration space (thesis Ch. 5; companion conventions §4.5): 24 coordinates
q_e = (x, y, z, c1, c2, c3, phi_1..6, psi_1..6, l_1..6) -- the platform pose (centre position and Cayley
parameters), the U-joint angles and the leg lengths -- and 18 constraints, three per leg, stating that the
leg tip reached from the base, b_i + l_i R_y(phi_i) R_x(psi_i) e_z, is the platform vertex p + R(c) a_{l,i}
(thesis Eq. 5.1, with the companion code's sign).

Every mechanical parameter is a symbol: the joint points, the masses, full symmetric inertias and the
centre-of-mass offsets of the 13 bodies, and g. :func:`parameter_values` maps an
:class:`~pmdyn.mechanisms.srspm.parameters.SRSPMParameters` onto them.
"""

from __future__ import annotations

from ...lazy import sympy as sp

from ...description import (Body, Mechanism, indexed_symbols, inertia_symbols, inertia_values, platform_frame,
                             point_symbols, rot_x, rot_y)
from ...description.inertial import inertial_fields
from .parameters import SRSPMParameters

LEGS = range(1, 7)
POSE = ("x", "y", "z", "c1", "c2", "c3")


def coordinates():
    """The 24 extended coordinates in the companion order (pose, phi, psi, l)."""
    return (tuple(sp.symbols(" ".join(POSE), real=True)),
            *(indexed_symbols(name, LEGS) for name in ("phi", "psi", "l")))


def leg_rotation(phi, psi):
    """U-joint orientation of a leg: first phi about the base y axis, then psi about the new x axis."""
    return rot_y(phi) * rot_x(psi)


def extended_mechanism(name="srspm-ecs"):
    """The SRSPM in its extended configuration space (24 coordinates, 18 constraints).

    Bodies: the platform (pose from x and c) and, per leg, the rod (COM ``d_rod`` below the platform joint)
    and the cylinder (COM ``d_cyl`` above the base joint), both turning with the U-joint frame.
    Inputs: the six actuator forces f_1..f_6 along the legs (N), the generalised forces of l_1..l_6.
    """
    pose, phi, psi, l = coordinates()
    f = indexed_symbols("f", LEGS)              # the inputs: one force along each leg
    m_p, m_rod, m_cyl, d_rod, d_cyl, g = sp.symbols("m_p m_rod m_cyl d_rod d_cyl g", real=True)
    I_p, I_rod, I_cyl = inertia_symbols("I_p"), inertia_symbols("I_rod"), inertia_symbols("I_cyl")
    p, R = platform_frame(pose)
    bodies = [Body("platform", m_p, I_p, p, R)]
    eta = []
    ez = sp.Matrix([0, 0, 1])
    for i in LEGS:
        b = point_symbols(f"b{i}")
        a = point_symbols(f"a{i}")
        Ri = leg_rotation(phi[i - 1], psi[i - 1])
        u = Ri * ez
        bodies.append(Body(f"rod{i}", m_rod, I_rod, b + (l[i - 1] - d_rod) * u, Ri))
        bodies.append(Body(f"cylinder{i}", m_cyl, I_cyl, b + d_cyl * u, Ri))
        eta.extend(list(b + l[i - 1] * u - (p + R * a)))
    coords = pose + phi + psi + l
    forces = [0] * 18 + list(f)
    return Mechanism(name, coords, bodies, gravity=(0, 0, -g), constraints=eta, inputs=f, forces=forces)


def parameter_values(params: SRSPMParameters) -> dict:
    """The numeric value of every parameter symbol of :func:`extended_mechanism`, by symbol name."""
    v = {"m_p": params.platform_mass, "m_rod": params.rod_mass, "m_cyl": params.cylinder_mass,
         "d_rod": params.rod_com, "d_cyl": params.cylinder_com, "g": params.gravity}
    for prefix, I in (("I_p", params.platform_inertia), ("I_rod", params.rod_inertia),
                      ("I_cyl", params.cylinder_inertia)):
        v.update(inertia_values(prefix, I))
    for i in LEGS:
        for j, ax in enumerate("xyz"):
            v[f"b{i}_{ax}"] = float(params.base_points[i - 1, j])
            v[f"a{i}_{ax}"] = float(params.platform_points[i - 1, j])
    return {k: float(val) for k, val in v.items()}


# guards of the closed-form inverse kinematics: every value must be > 0 where the map is valid
MIN_LEG_LENGTH = 1e-9   # m: below this the leg direction is undefined
MIN_COS_PSI = 1e-9      # below this phi = atan2(d_x, d_z) is undefined


def stroke_symbols():
    """The run-time stroke limits (m) of the IK guards: l_min, l_max (use -inf/inf for no stroke)."""
    return sp.symbols("l_min l_max", real=True)


def inverse_kinematics():
    """The closed-form inverse kinematics of the extended coordinates (conventions §4.3), symbolically.

    For every leg, ``d_i = p + R(c) a_i - b_i`` is the leg vector; ``l_i = |d_i|``,
    ``phi_i = atan2(d_x, d_z)`` and ``psi_i = atan2(-d_y, sqrt(d_x^2 + d_z^2))`` invert
    ``d_i = l_i R_y(phi_i) R_x(psi_i) e_z`` on the branch ``cos psi_i > 0`` (this is the constraint of
    :func:`extended_mechanism` solved for the leg coordinates; the tests check ``eta(q(x)) = 0``).

    Returns ``(values, guards)``: ``values`` maps each of phi_1..6, psi_1..6, l_1..6 to its expression in
    the pose and the parameters; ``guards`` is a list of ``(leg, reason, expression)`` whose expression is
    positive exactly where the map is valid (leg length, stroke ``[l_min, l_max]``, U-joint gimbal).
    """
    pose, phi, psi, l = coordinates()
    p, R = platform_frame(pose)
    l_min, l_max = stroke_symbols()
    values, guards = {}, []
    for i in LEGS:
        b = point_symbols(f"b{i}")
        a = point_symbols(f"a{i}")
        dx, dy, dz = p + R * a - b
        h = sp.sqrt(dx ** 2 + dz ** 2)
        length = sp.sqrt(dx ** 2 + dy ** 2 + dz ** 2)
        values[phi[i - 1]] = sp.atan2(dx, dz)
        values[psi[i - 1]] = sp.atan2(-dy, h)
        values[l[i - 1]] = length
        guards += [(i, "length", length - MIN_LEG_LENGTH), (i, "stroke_min", length - l_min),
                   (i, "stroke_max", l_max - length), (i, "gimbal", h - MIN_COS_PSI * length)]
    return values, guards


def inertial_values(params: SRSPMParameters, values) -> SRSPMParameters:
    """A copy of ``params`` with the inertial parameters of :func:`extended_mechanism` (the masses, the inertia
    entries and the centre-of-mass offsets ``d_rod``, ``d_cyl``) set from ``values`` ({symbol name: value});
    those not given are kept (the inverse of :func:`parameter_values` on them)."""
    return params.replace(**inertial_fields(params, values, _MASSES, _INERTIAS))


_MASSES = {"m_p": "platform_mass", "m_rod": "rod_mass", "m_cyl": "cylinder_mass", "d_rod": "rod_com",
           "d_cyl": "cylinder_com"}
_INERTIAS = {"I_p": "platform_inertia", "I_rod": "rod_inertia", "I_cyl": "cylinder_inertia"}

