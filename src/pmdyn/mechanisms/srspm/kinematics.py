"""Closed-form inverse kinematics of the SRSPM (conventions §2, §4.3).

Pose ``x = (x, y, z, c1, c2, c3)``: platform centre ``p`` (m) in the world frame and Cayley parameters ``c``
of the platform orientation (see :mod:`pmdyn.kinematics.rotations`). For every leg ``i``

    d_i = p + R(c) a_{l,i} - b_i,    l_i = |d_i|,
    psi_i = atan2(-d_iy, +sqrt(d_ix^2 + d_iz^2)),    phi_i = atan2(d_ix, d_iz),

which inverts ``d_i = l_i R_y(phi_i) R_x(psi_i) e_z`` on the branch ``cos psi_i > 0`` (the order
``l -> psi -> phi`` of the thesis §6.1.2). Rates come from the chain rule on
``ddot_i = pdot + omega_w x (R a_{l,i})``, with ``omega_w`` the world-frame platform angular velocity.

Every function accepts one pose, shape (6,), or a trajectory, shape (N, 6), and returns arrays with the
same leading shape. Angles in rad, lengths in m, time derivatives per s.

Failures raise :class:`pmdyn.errors.KinematicsError` naming the leg (1-based), the pose and, for a
trajectory, the sample index: non-finite or mis-shaped input, a leg shorter than 1e-9 m, a leg outside
``params.stroke`` (when set), or ``cos psi_i < 1e-9`` (the U-joint at its gimbal singularity, where
``phi_i`` is undefined).
"""

import functools

import numpy as np

from pmdyn.errors import KinematicsError
from pmdyn.kinematics.rotations import cayley, cayley_rate_world, skew

__all__ = ["ik", "ik_velocity", "ik_state", "ik_acceleration", "ik_jacobian", "leg_jacobian", "platform_vertices",
           "leg_axes",
           "MIN_LEG_LENGTH", "MIN_COS_PSI"]

# the same guards as the symbolic IK that the fast path is generated from
from pmdyn.mechanisms.srspm.description import MIN_COS_PSI, MIN_LEG_LENGTH  # noqa: E402


def _as_poses(x, name="x", like=None):
    """Float array of x, shape (6,) or (N, 6), and whether it is a single pose; checks shape and finiteness."""
    try:
        X = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise KinematicsError(f"{name} must be a real array of shape (6,) or (N, 6), got {x!r}") from exc
    if like is not None and X.shape != like:
        raise KinematicsError(f"{name} must have the shape of x, {like}, got {X.shape}")
    if X.shape == (6,):
        single = True
    elif X.ndim == 2 and X.shape[1] == 6:
        single = False
    else:
        raise KinematicsError(f"{name} must have shape (6,) or (N, 6), got {X.shape}")
    if not np.isfinite(X).all():
        if single:
            raise KinematicsError(f"{name} must be finite, got {name} = {_fmt(X)}")
        n = int(np.argmax(~np.isfinite(X).all(axis=1)))
        raise KinematicsError(f"sample {n}: {name} must be finite, got {name} = {_fmt(X[n])}")
    return X, single


def _finite_out(fn):
    """Decorate a kinematics function so that it never returns a non-finite value: an overflow (a pose or
    rate too large for double precision, e.g. a Cayley parameter of 1e154) raises KinematicsError instead."""
    @functools.wraps(fn)
    def checked(params, x, *rates):
        out = fn(params, x, *rates)
        for arr in out if isinstance(out, tuple) else (out,):
            if not np.isfinite(arr).all():
                X = np.asarray(x, dtype=float)
                bad = np.isfinite(arr).reshape(arr.shape[:X.ndim - 1] + (-1,)).all(axis=-1) if X.ndim == 2 else None
                where = f"sample {int(np.argmin(bad))}: " if bad is not None else ""
                pose = X[int(np.argmin(bad))] if bad is not None else X
                raise KinematicsError(f"{where}{fn.__name__} overflows at pose x = {_fmt(pose)}"
                                      f"{' with its rates' if rates else ''}: the values are too large for double "
                                      "precision")
        return out
    return checked


def _fmt(v):
    return np.array2string(np.asarray(v), precision=6, separator=", ", floatmode="maxprec").replace("\n", "")


def _raise_leg(bad, X, reason):
    """Raise for the first (sample, leg) flagged in ``bad`` (shape (6,) or (N, 6)); ``reason(idx)`` describes it."""
    idx = np.unravel_index(int(np.argmax(bad)), bad.shape)
    leg = int(idx[-1]) + 1
    if bad.ndim == 1:
        raise KinematicsError(f"leg {leg} {reason(idx)} at pose x = {_fmt(X)}")
    raise KinematicsError(f"sample {int(idx[0])}: leg {leg} {reason(idx)} at pose x = {_fmt(X[idx[0]])}")


# Internally vectors are stored component-first, shape (..., 3, 6): row k holds component k of the six legs.
# Then d_x, d_y, d_z are contiguous rows and a single matmul R @ A^T rotates all six vertices.

def _legs(params, X, check="full"):
    """Leg vectors of the poses X, shape (6,) or (N, 6).

    Returns ``R`` (..., 3, 3), ``r = R a_l`` and ``d`` (..., 3, 6), ``l`` and ``h = sqrt(dx^2 + dz^2)`` (..., 6).
    ``check``: "full" (length, stroke, gimbal), "stroke" (length, stroke) or "length".
    """
    R = cayley(X[..., 3:])
    r = R @ params.platform_points.T
    d = r + (X[..., :3, None] - params.base_points.T)
    dx, dy, dz = d[..., 0, :], d[..., 1, :], d[..., 2, :]
    h2 = dx * dx + dz * dz
    l = np.sqrt(h2 + dy * dy)
    h = np.sqrt(h2)
    if (l < MIN_LEG_LENGTH).any():
        _raise_leg(l < MIN_LEG_LENGTH, X,
                   lambda k: f"has length {l[k]:.3g} m < {MIN_LEG_LENGTH:g} m (direction undefined)")
    if check != "length" and params.stroke is not None:
        lo, hi = params.stroke
        out = (l < lo) | (l > hi)
        if out.any():
            _raise_leg(out, X, lambda k: f"length {l[k]:.9g} m is outside the stroke [{lo:g}, {hi:g}] m")
    if check == "full":
        gimbal = h < MIN_COS_PSI * l
        if gimbal.any():
            _raise_leg(gimbal, X, lambda k: f"is at its U-joint gimbal singularity (cos psi = {h[k] / l[k]:.3g} "
                                            f"< {MIN_COS_PSI:g}, phi undefined)")
    return R, r, d, l, h


# (a x b)_k = sum_ij EPS[k, 3i + j] a_i b_j: a cross product of many column pairs in one matmul.
_EPS = np.zeros((3, 9))
for _k, _i, _j in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_k, 3 * _i + _j] = 1.0
    _EPS[_k, 3 * _j + _i] = -1.0
del _k, _i, _j


def _cross_cols(a, b):
    """Column-wise cross products of (..., 3, K) arrays."""
    outer = a[..., :, None, :] * b[..., None, :, :]
    return _EPS @ outer.reshape(outer.shape[:-3] + (9, outer.shape[-1]))


@_finite_out
def ik(params, x):
    """Closed-form inverse kinematics: leg lengths and U-joint angles of a pose.

    Parameters
    ----------
    params : SRSPMParameters
    x : array_like, shape (6,) or (N, 6)
        Pose ``(x, y, z, c1, c2, c3)``: platform centre (m) and Cayley parameters.

    Returns
    -------
    theta : ndarray, shape (..., 6)
        Leg lengths ``l_i`` (m), the actuated coordinates.
    phi : ndarray, shape (..., 6)
        First U-joint angle, about the base ``y`` axis (rad).
    psi : ndarray, shape (..., 6)
        Second U-joint angle, about the rotated ``x`` axis (rad), in ``(-pi/2, pi/2)``.

    Raises
    ------
    KinematicsError
        Bad input, leg too short or outside the stroke, or gimbal singularity (names leg and sample).
    """
    X, _ = _as_poses(x)
    _, _, d, l, h = _legs(params, X)
    # phi = atan2(d_x / (l cos psi), d_z / (l cos psi)); the common positive factor cancels.
    return l, np.arctan2(d[..., 0, :], d[..., 2, :]), np.arctan2(-d[..., 1, :], h)


def _rates(X, Xd, r, d, l, h):
    """First-order quantities shared by the velocity and acceleration levels."""
    G = cayley_rate_world(X[..., 3:])
    w = (G @ Xd[..., 3:, None])[..., 0]                      # world-frame platform angular velocity
    dd = Xd[..., :3, None] + skew(w) @ r                     # ddot_i = pdot + omega_w x R a_l
    ld = np.vecdot(d, dd, axis=-2) / l
    dx, dy, dz = d[..., 0, :], d[..., 1, :], d[..., 2, :]
    ddx, ddy, ddz = dd[..., 0, :], dd[..., 1, :], dd[..., 2, :]
    qx = dx * ddx + dz * ddz                                 # h hdot
    hd = qx / h
    phid = (dz * ddx - dx * ddz) / (h * h)
    psid = (dy * hd - h * ddy) / (l * l)
    return G, w, dd, ld, qx, hd, phid, psid


@_finite_out
def ik_velocity(params, x, xdot):
    """Rates of the IK coordinates, by the analytic chain rule.

    Parameters
    ----------
    params : SRSPMParameters
    x : array_like, shape (6,) or (N, 6)
        Pose (m, Cayley parameters).
    xdot : array_like, same shape as x
        Pose rates ``(pdot, cdot)`` (m/s, 1/s).

    Returns
    -------
    thetadot, phidot, psidot : ndarray, shape (..., 6)
        Leg-length rates (m/s) and U-joint angle rates (rad/s).
    """
    X, _ = _as_poses(x)
    Xd, _ = _as_poses(xdot, "xdot", like=X.shape)
    _, r, d, l, h = _legs(params, X)
    _, _, _, ld, _, _, phid, psid = _rates(X, Xd, r, d, l, h)
    return ld, phid, psid


@_finite_out
def ik_acceleration(params, x, xdot, xddot):
    """Second time derivatives of the IK coordinates, analytic.

    With ``dddot_i = pddot + alpha_w x r_i + omega_w x (omega_w x r_i)`` (``r_i = R a_{l,i}``):
    ``lddot = (|ddot|^2 + d.dddot - ldot^2) / l``,
    ``phiddot = (d_z dddot_x - d_x dddot_z - 2 phidot (h hdot)) / h^2``,
    ``psiddot = (d_y hddot - h dddot_y - 2 psidot l ldot) / l^2`` with ``h = sqrt(d_x^2 + d_z^2)``.

    Parameters
    ----------
    params : SRSPMParameters
    x, xdot, xddot : array_like, shape (6,) or (N, 6), all the same shape
        Pose, its rate (m/s, 1/s) and its second derivative (m/s^2, 1/s^2).

    Returns
    -------
    thetaddot, phiddot, psiddot : ndarray, shape (..., 6)
        m/s^2 and rad/s^2.
    """
    X, _ = _as_poses(x)
    Xd, _ = _as_poses(xdot, "xdot", like=X.shape)
    Xdd, _ = _as_poses(xddot, "xddot", like=X.shape)
    _, r, d, l, h = _legs(params, X)
    G, w, dd, ld, qx, hd, phid, psid = _rates(X, Xd, r, d, l, h)
    c, cd = X[..., 3:], Xd[..., 3:]
    # alpha_w = G cddot - (2 c.cdot / (1 + c.c)) omega_w (see rotations.alpha_world), reusing G.
    s = 2.0 * np.vecdot(c, cd) / (1.0 + np.vecdot(c, c))
    a = (G @ Xdd[..., 3:, None])[..., 0] - s[..., None] * w
    Sw = skew(w)
    ddd = Xdd[..., :3, None] + (skew(a) + Sw @ Sw) @ r
    dx, dy, dz = d[..., 0, :], d[..., 1, :], d[..., 2, :]
    ddx, ddz = dd[..., 0, :], dd[..., 2, :]
    dddx, dddy, dddz = ddd[..., 0, :], ddd[..., 1, :], ddd[..., 2, :]
    ldd = (np.vecdot(dd, dd, axis=-2) + np.vecdot(d, ddd, axis=-2) - ld * ld) / l
    phidd = (dz * dddx - dx * dddz - 2.0 * phid * qx) / (h * h)
    # h hddot = d/dt(h hdot) - hdot^2, and d/dt(h hdot) = |ddot_xz|^2 + d_xz . dddot_xz
    hdd = (ddx * ddx + ddz * ddz + dx * dddx + dz * dddz - hd * hd) / h
    psidd = (dy * hdd - h * dddy - 2.0 * psid * l * ld) / (l * l)
    return ldd, phidd, psidd


def _pose_rows(g, r, G):
    """Rows ``g^T d(d_i)/dx`` (..., K, 6) for gradients g w.r.t. the leg vectors, columns (..., 3, K).

    ``d(d_i)/dp = I`` and ``d(d_i)/dc = -S(r_i) G_w``; ``-g^T S(r) = (r x g)^T``.
    """
    return np.concatenate([np.swapaxes(g, -1, -2), np.swapaxes(_cross_cols(r, g), -1, -2) @ G], axis=-1)


@_finite_out
def ik_jacobian(params, x):
    """Jacobian of the IK coordinates ``q = (phi_1..6, psi_1..6, l_1..6)`` w.r.t. the pose.

    Parameters
    ----------
    params : SRSPMParameters
    x : array_like, shape (6,) or (N, 6)

    Returns
    -------
    ndarray, shape (..., 18, 6)
        ``dq/dx`` (rows phi, psi, l as in the configuration-space order; columns x, y, z, c1, c2, c3);
        rad/m, rad, m/m, m.
    """
    X, _ = _as_poses(x)
    R, r, d, l, h = _legs(params, X)
    dx, dy, dz = d[..., 0, :], d[..., 1, :], d[..., 2, :]
    h2, l2 = h * h, l * l
    g = np.empty(X.shape[:-1] + (3, 18))
    # d phi / d d = (d_z, 0, -d_x) / h^2;  d psi / d d = (d_y d_x / h, -h, d_y d_z / h) / l^2;  d l / d d = u.
    g[..., 0, :6] = dz / h2
    g[..., 1, :6] = 0.0
    g[..., 2, :6] = -dx / h2
    t = dy / (h * l2)
    g[..., 0, 6:12] = dx * t
    g[..., 1, 6:12] = -h / l2
    g[..., 2, 6:12] = dz * t
    g[..., :, 12:] = d / l[..., None, :]
    return _pose_rows(g, np.concatenate([r, r, r], axis=-1), cayley_rate_world(X[..., 3:]))


@_finite_out
def leg_jacobian(params, x):
    """Jacobian ``dl/dx`` of the leg lengths w.r.t. the pose: row i is ``[u_i, (r_i x u_i)^T G_w(c)]``.

    ``u_i`` is the leg axis, ``r_i = R a_{l,i}`` and ``G_w`` is :func:`~pmdyn.kinematics.rotations.cayley_rate_world`.
    Checks leg length and stroke, not the gimbal singularity (``l`` does not depend on phi, psi).

    Parameters
    ----------
    params : SRSPMParameters
    x : array_like, shape (6,) or (N, 6)

    Returns
    -------
    ndarray, shape (..., 6, 6)
        m/m for the position columns, m per unit Cayley parameter for the others.
    """
    X, _ = _as_poses(x)
    _, r, d, l, _ = _legs(params, X, check="stroke")
    return _pose_rows(d / l[..., None, :], r, cayley_rate_world(X[..., 3:]))


@_finite_out
def platform_vertices(params, x):
    """World positions ``a_i = p + R(c) a_{l,i}`` of the platform joints (m), shape (..., 6, 3).

    No leg checks (the vertices are defined at every finite pose).
    """
    X, _ = _as_poses(x)
    return params.platform_points @ np.swapaxes(cayley(X[..., 3:]), -1, -2) + X[..., None, :3]


@_finite_out
def leg_axes(params, x):
    """Unit leg vectors ``u_i = d_i / l_i = R_y(phi_i) R_x(psi_i) e_z``, shape (..., 6, 3).

    ``u = (sin phi cos psi, -sin psi, cos phi cos psi)``. Only the leg length is checked (> 1e-9 m): the
    axis is defined at the gimbal singularity and outside the stroke.
    """
    X, _ = _as_poses(x)
    _, _, d, l, _ = _legs(params, X, check="length")
    return np.swapaxes(d / l[..., None, :], -1, -2)


def ik_state(params, x, xdot=None):
    """A pose and its rate (default: at rest) as float arrays with the legs' coordinates and rates by the
    closed-form IK: ``(x, xdot, (l, phi, psi), (ldot, phidot, psidot))`` (:func:`ik`, :func:`ik_velocity`).

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> x, xdot, (l, phi, psi), (ld, _, _) = ik_state(SRSPMParameters.thesis(), [0, 0, 1.1, 0, 0, 0])
    >>> l.shape, bool((ld == 0).all())
    ((6,), True)
    """
    x = np.asarray(x, float)
    xdot = np.zeros(6) if xdot is None else np.asarray(xdot, float)
    return x, xdot, ik(params, x), ik_velocity(params, x, xdot)
