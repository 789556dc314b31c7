"""Rotation helpers (numpy), vectorised over leading axes.

Conventions (conventions, notation and §3, book Appendix D): ``skew(v) @ w == cross(v, w)``; ``vee`` takes the entries
(3,2), (1,3), (2,1); ``rot_x``, ``rot_y``, ``rot_z`` are the right-handed elementary rotations; the platform
orientation is given by Cayley/Gibbs parameters ``c`` (the thesis calls them "Rodrigues' parameters"):

    R(c) = (I - S(c))^-1 (I + S(c)) = I + 2/(1 + c.c) (S(c) + S(c)^2),

a rotation by ``2 atan|c|`` about ``c/|c|``. Angular velocities: world frame
``omega_w = (Rdot R^T)^vee = 2/(1 + c.c) (I + S(c)) cdot``, body frame
``omega_b = (R^T Rdot)^vee = 2/(1 + c.c) (I - S(c)) cdot``.

Angles in rad, angular velocities in rad/s, angular accelerations in rad/s^2.
"""

import numpy as np

from pmdyn.errors import KinematicsError

__all__ = ["skew", "vee", "rot_x", "rot_y", "rot_z", "cayley", "cayley_inverse", "omega_world", "omega_body",
           "cayley_rate_world", "cayley_rate_body", "alpha_world", "alpha_body"]


# Flat (row-major) positions of the off-diagonal entries of S(v), the component of v in each, and its sign.
_SKEW_DST = np.array([1, 2, 3, 5, 6, 7])
_SKEW_SRC = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])
_DIAG = np.array([0, 4, 8])


def _cross(a, b):
    """Cross product over the last axis with broadcasting (np.cross is slow on tiny arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _vec3(v, name):
    v = np.asarray(v, dtype=float)
    if v.ndim == 0 or v.shape[-1] != 3:
        raise KinematicsError(f"{name} must have shape (..., 3), got {v.shape}")
    return v


def skew(v):
    """Skew-symmetric matrix ``S(v)`` with ``S(v) @ w == cross(v, w)``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    v = _vec3(v, "v")
    if v.ndim == 1:
        # Single vector (the ODE right-hand-side case): Python floats beat several small numpy calls.
        x, y, z = v.tolist()
        return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    S = np.zeros(v.shape[:-1] + (9,))
    S[..., _SKEW_DST] = v[..., _SKEW_SRC] * _SKEW_SIGN
    return S.reshape(v.shape[:-1] + (3, 3))


def vee(S):
    """Inverse of :func:`skew`: ``(S[2,1], S[0,2], S[1,0])`` (no symmetrisation, as in the notebooks).

    Parameters
    ----------
    S : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    S = np.asarray(S, dtype=float)
    if S.ndim < 2 or S.shape[-2:] != (3, 3):
        raise KinematicsError(f"S must have shape (..., 3, 3), got {S.shape}")
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def _elementary(a, i, j, sign):
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -sign * s
    R[..., j, i] = sign * s
    return R


def rot_x(a):
    """Rotation about ``x`` by ``a`` (rad), shape ``a.shape + (3, 3)``."""
    return _elementary(a, 1, 2, 1.0)


def rot_y(a):
    """Rotation about ``y`` by ``a`` (rad), shape ``a.shape + (3, 3)``; ``[[c,0,s],[0,1,0],[-s,0,c]]``."""
    return _elementary(a, 0, 2, -1.0)


def rot_z(a):
    """Rotation about ``z`` by ``a`` (rad), shape ``a.shape + (3, 3)``."""
    return _elementary(a, 0, 1, 1.0)


def cayley(c):
    """Rotation matrix of Cayley/Gibbs parameters, ``R = I + 2/(1+c.c) (S(c) + S(c)^2)``.

    Parameters
    ----------
    c : array_like, shape (..., 3)
        Cayley parameters (dimensionless), ``c = tan(angle/2) * axis``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    c = _vec3(c, "c")
    # S(c)^2 = c c^T - (c.c) I, so R = (1 - c.c)/(1 + c.c) I + k (S(c) + c c^T) with k = 2/(1 + c.c):
    # no matrix product is needed.
    if c.ndim == 1:
        c1, c2, c3 = c.tolist()
        cc = c1 * c1 + c2 * c2 + c3 * c3
        k = 2.0 / (1.0 + cc)
        a = (1.0 - cc) / (1.0 + cc)
        return np.array([[a + k * c1 * c1, k * (c1 * c2 - c3), k * (c1 * c3 + c2)],
                         [k * (c1 * c2 + c3), a + k * c2 * c2, k * (c2 * c3 - c1)],
                         [k * (c1 * c3 - c2), k * (c2 * c3 + c1), a + k * c3 * c3]])
    cc = np.vecdot(c, c)
    k = 2.0 / (1.0 + cc)
    R = (k[..., None, None] * c[..., :, None]) * c[..., None, :]
    flat = R.reshape(c.shape[:-1] + (9,))
    flat[..., _DIAG] += ((1.0 - cc) / (1.0 + cc))[..., None]
    flat[..., _SKEW_DST] += (k[..., None] * _SKEW_SIGN) * c[..., _SKEW_SRC]
    return R


def cayley_inverse(R, min_margin=1e-12):
    """Cayley parameters of a rotation matrix, ``c = vee(R - R^T) / (1 + tr R)``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (not checked for orthonormality).
    min_margin : float
        Smallest accepted ``1 + tr R`` (= ``2 + 2 cos(angle)``).

    Returns
    -------
    ndarray, shape (..., 3)

    Raises
    ------
    KinematicsError
        If a rotation angle is (numerically) pi, where ``|c|`` is infinite.
    """
    R = np.asarray(R, dtype=float)
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise KinematicsError(f"R must have shape (..., 3, 3), got {R.shape}")
    den = 1.0 + np.trace(R, axis1=-2, axis2=-1)
    if np.any(~(den > min_margin)):
        raise KinematicsError(
            f"cayley_inverse: rotation angle is pi (1 + tr R = {np.min(den):.3g}); Cayley parameters are infinite")
    return vee(R - np.swapaxes(R, -1, -2)) / den[..., None]


def _cayley_rate(c, sign):
    c = _vec3(c, "c")
    if c.ndim == 1:
        c1, c2, c3 = c.tolist()
        k = 2.0 / (1.0 + c1 * c1 + c2 * c2 + c3 * c3)
        s1, s2, s3 = sign * k * c1, sign * k * c2, sign * k * c3
        return np.array([[k, -s3, s2], [s3, k, -s1], [-s2, s1, k]])
    k = 2.0 / (1.0 + np.vecdot(c, c))
    return k[..., None, None] * (np.eye(3) + sign * skew(c))


def cayley_rate_world(c):
    """Matrix ``2/(1+c.c) (I + S(c))``, shape (..., 3, 3) in rad per unit of Cayley parameter, mapping the rates
    ``cdot`` of Cayley parameters ``c`` (shape (..., 3)) to the world-frame angular velocity."""
    return _cayley_rate(c, 1.0)


def cayley_rate_body(c):
    """Matrix ``2/(1+c.c) (I - S(c))`` mapping ``cdot`` to the body-frame angular velocity (shapes and units as
    :func:`cayley_rate_world`)."""
    return _cayley_rate(c, -1.0)


def _omega(c, cdot, sign):
    """2/(1+c.c) (cdot + sign c x cdot): the world (+1) or body (-1) frame angular velocity."""
    c, cdot = _vec3(c, "c"), _vec3(cdot, "cdot")
    k = 2.0 / (1.0 + np.vecdot(c, c))
    return k[..., None] * (cdot + sign * _cross(c, cdot))


def omega_world(c, cdot):
    """World-frame angular velocity ``(Rdot R^T)^vee = 2/(1+c.c) (cdot + c x cdot)`` (rad/s).

    Parameters
    ----------
    c, cdot : array_like, shape (..., 3)
        Cayley parameters and their rates (1/s).

    Returns
    -------
    ndarray, shape (..., 3)
    """
    return _omega(c, cdot, 1.0)


def omega_body(c, cdot):
    """Body-frame angular velocity ``(R^T Rdot)^vee = 2/(1+c.c) (cdot - c x cdot)`` (rad/s; shapes as
    :func:`omega_world`)."""
    return _omega(c, cdot, -1.0)


def alpha_world(c, cdot, cddot):
    """World-frame angular acceleration, the time derivative of :func:`omega_world` (rad/s^2).

    ``d/dt [k (I + S(c)) cdot] = k (cddot + c x cddot) - (2 c.cdot / (1 + c.c)) omega_w`` with
    ``k = 2/(1 + c.c)``; the ``S(cdot) cdot`` term vanishes.

    Parameters
    ----------
    c, cdot, cddot : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    return _alpha(c, cdot, cddot, 1.0)


def alpha_body(c, cdot, cddot):
    """Body-frame angular acceleration, the time derivative of :func:`omega_body` (rad/s^2; shapes as
    :func:`alpha_world`)."""
    return _alpha(c, cdot, cddot, -1.0)


def _alpha(c, cdot, cddot, sign):
    # the world (+1) or body (-1) frame angular acceleration: multiplying by sign = +-1 is exact, so both are the
    # same bits as their written-out forms
    c, cdot, cddot = _vec3(c, "c"), _vec3(cdot, "cdot"), _vec3(cddot, "cddot")
    den = 1.0 + np.vecdot(c, c)
    w = (2.0 / den)[..., None] * (cdot + sign * _cross(c, cdot))
    return (2.0 / den)[..., None] * (cddot + sign * _cross(c, cddot)) - (2.0 * np.vecdot(c, cdot) / den)[..., None] * w
