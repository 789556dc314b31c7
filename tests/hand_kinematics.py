"""The SRSPM's leg kinematics written out by hand: an independent reference for the generated ones.

The package's controllers use :class:`pmdyn.formulations.extended.ActuatorKinematics`, generated from the
mechanism description by forward-mode jets. This file keeps a hand derivation of the same quantities (vector
algebra on the leg vectors, no sympy), so the tests compare the generated kinematics with code that shares none of
their derivation. It lives in tests/ because the package holds no hand-typed expression.
"""

import numpy as np

from pmdyn.errors import ParameterError
from pmdyn.kinematics.rotations import cayley, cayley_rate_world
from pmdyn.mechanisms.srspm.kinematics import MIN_LEG_LENGTH, leg_jacobian


def _cross(a, b):
    """Row-wise cross products of (6, 3) arrays (or a (3,) with a (6, 3)); np.cross costs ~20 us here."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def leg_kinematics(params, x, xdot, xddot=None):
    """The SRSPM's leg lengths and their rates at one pose: ``(l, ldot, lddot, J)`` with ``J = dl/dx`` (6, 6),
    written out by hand (see the module docstring).

    The leg-length rows of :func:`~pmdyn.mechanisms.srspm.kinematics.ik`, :func:`~pmdyn.mechanisms.srspm.kinematics.ik_velocity`,
    :func:`~pmdyn.mechanisms.srspm.kinematics.ik_acceleration` and :func:`~pmdyn.mechanisms.srspm.kinematics.leg_jacobian` in one
    pass (the tests compare them). ``xddot=None`` gives ``lddot = Jdot xdot``. A leg that is too short or
    outside the stroke raises the kinematics module's :class:`~pmdyn.errors.KinematicsError`.
    """
    if not hasattr(params, "stroke"):
        raise ParameterError(f"leg_kinematics is the SRSPM's (SRSPMParameters); for {type(params).__name__} use the "
                             "generated ActuatorKinematics (TaskSpace.kinematics)")
    x, xdot = np.asarray(x, float), np.asarray(xdot, float)
    c, cd = x[3:], xdot[3:]
    r = params.platform_points @ cayley(c).T                 # (6, 3) R a_l
    d = r + (x[:3] - params.base_points)
    l = np.sqrt(np.einsum("ij,ij->i", d, d))
    if not (np.isfinite(l).all() and (l >= MIN_LEG_LENGTH).all()) or (
            params.stroke is not None and ((l < params.stroke[0]) | (l > params.stroke[1])).any()):
        leg_jacobian(params, x)                              # raises the worded error
    u = d / l[:, None]
    G = cayley_rate_world(c)
    w = G @ cd
    wr = _cross(w, r)
    dd = xdot[:3] + wr
    ld = np.einsum("ij,ij->i", u, dd)
    J = np.concatenate([u, _cross(r, u) @ G], axis=1)
    # alpha_w = G cddot - (2 c.cdot / (1 + c.c)) omega_w (rotations.alpha_world)
    a = -(2.0 * (c @ cd) / (1.0 + c @ c)) * w
    ddd = _cross(w, wr)
    if xddot is not None:
        xddot = np.asarray(xddot, float)
        a = a + G @ xddot[3:]
        ddd = ddd + xddot[:3]
    ddd = ddd + _cross(a, r)
    ldd = (np.einsum("ij,ij->i", dd, dd) + np.einsum("ij,ij->i", d, ddd) - ld * ld) / l
    return l, ld, ldd, J
