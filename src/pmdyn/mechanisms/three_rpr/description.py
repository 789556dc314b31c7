"""The planar 3-RPR parallel manipulator, written only with the public description API (issue 14 point 4).

Three legs join a triangular platform to three base pivots. Leg i turns about a revolute (R) joint at the base
point ``A_i`` (angle ``phi_i`` from the world x axis), changes length along an actuated prismatic (P) joint
(``rho_i``, the distance from ``A_i`` to the platform pivot) and meets the platform in a revolute joint at the
platform point ``B_i`` (platform frame). The plane of motion is the vertical x-y plane: gravity is ``-g e_y``.

Configuration space (9 coordinates, 6 constraints, 3 degrees of freedom):
``q = (x, y, alpha, phi_1, phi_2, phi_3, rho_1, rho_2, rho_3)`` -- the platform pose (centre and angle), the
leg angles and the leg lengths -- with two constraints per leg,
``A_i + rho_i (cos phi_i, sin phi_i) - (p + R(alpha) B_i) = 0``.

Bodies (all turning about the world z axis): the platform (mass ``m_p``, moment of inertia ``I_p`` about its
centre), per leg a cylinder fixed to the base pivot (mass ``m_c``, COM ``d_c`` from ``A_i`` along the leg,
``I_c`` about it) and a rod sliding in it (mass ``m_r``, COM ``d_r`` back from the platform pivot, ``I_r``).
The inputs are the three leg forces ``f_i`` (N, positive extending), the generalised forces of ``rho_i``.

Kinematics in this file: the closed-form inverse kinematics (:func:`ik`, and symbolically
:func:`inverse_kinematics` with its guards) and the complete forward kinematics (:func:`forward_kinematics`):
every assembly mode of given leg lengths, up to six, from the classical univariate polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np
from ...lazy import sympy as sp

from ...description import Body, Mechanism, rot_z
from ...errors import KinematicsError, ParameterError

LEGS = range(1, 4)
POSE = ("x", "y", "alpha")
MIN_LENGTH = 1e-9     # m: below it the leg direction phi_i is undefined (the guard of the IK)


@dataclass(frozen=True, eq=False)
class ThreeRPRParameters:
    """Mechanical parameters of the planar 3-RPR (SI units), immutable.

    ``base_points`` (3, 2) world coordinates of the base pivots ``A_i`` (m); ``platform_points`` (3, 2)
    platform-frame coordinates of the platform pivots ``B_i`` (m); masses (kg); moments of inertia about
    the COM and the z axis (kg m^2); ``cylinder_com`` the cylinder's COM distance from ``A_i``,
    ``rod_com`` the rod's COM distance from ``B_i`` (m); ``gravity`` (m/s^2, along ``-y``).

    Examples
    --------
    >>> P = ThreeRPRParameters.example()
    >>> P.base_points.shape, P.rod_com
    ((3, 2), 0.3)
    """

    base_points: np.ndarray
    platform_points: np.ndarray
    platform_mass: float
    platform_inertia: float
    cylinder_mass: float
    cylinder_inertia: float
    cylinder_com: float
    rod_mass: float
    rod_inertia: float
    rod_com: float
    gravity: float = 9.81
    name: str = field(default="3-RPR")

    def __post_init__(self):
        set_ = object.__setattr__
        for nm in ("base_points", "platform_points"):
            a = np.array(getattr(self, nm), dtype=float)
            if a.shape != (3, 2) or not np.isfinite(a).all():
                raise ParameterError(f"{nm} must be a finite (3, 2) array, got {a!r}")
            a.setflags(write=False)
            set_(self, nm, a)
        for nm in ("platform_mass", "platform_inertia", "cylinder_mass", "cylinder_inertia", "rod_mass",
                   "rod_inertia", "gravity"):
            v = float(getattr(self, nm))
            if not np.isfinite(v) or v <= 0:
                raise ParameterError(f"{nm} must be a positive finite number, got {v!r}")
            set_(self, nm, v)
        for nm in ("cylinder_com", "rod_com"):
            v = float(getattr(self, nm))
            if not np.isfinite(v):
                raise ParameterError(f"{nm} must be finite, got {v!r}")
            set_(self, nm, v)

    def replace(self, **changes):
        """A copy with some fields changed."""
        return replace(self, **changes)

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def example(cls):
        """A generic (non-symmetric) 3-RPR, whose leg lengths can have six assembly modes: base pivots at
        (0, 0), (1, 0), (0.5, 1.2) m and platform pivots at (0, 0), (0.45, 0), (0.75, 0.45) m, each triangle
        taken about its centroid (the platform frame's origin, where its COM is); a 2 kg plate, legs of a 0.6 m
        cylinder of 0.8 kg and a 0.6 m rod of 0.4 kg (uniform slender bodies), g = 9.81 m/s^2; the plate's moment
        of inertia is m_p mean(|B_i|^2) / 2."""
        A = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.2]])
        B = np.array([[0.0, 0.0], [0.45, 0.0], [0.75, 0.45]])
        m_p, m_c, l_c, m_r, l_r = 2.0, 0.8, 0.6, 0.4, 0.6
        Bc = B - B.mean(axis=0)
        return cls(base_points=A - A.mean(axis=0), platform_points=Bc, platform_mass=m_p,
                   platform_inertia=m_p * float(np.mean(np.sum(Bc ** 2, axis=1))) / 2,
                   cylinder_mass=m_c, cylinder_inertia=m_c * l_c ** 2 / 12, cylinder_com=l_c / 2,
                   rod_mass=m_r, rod_inertia=m_r * l_r ** 2 / 12, rod_com=l_r / 2)


def coordinates():
    """The 9 coordinates: pose (x, y, alpha), leg angles phi_1..3, leg lengths rho_1..3."""
    pose = sp.symbols(" ".join(POSE), real=True)
    phi = sp.symbols(" ".join(f"phi_{i}" for i in LEGS), real=True)
    rho = sp.symbols(" ".join(f"rho_{i}" for i in LEGS), real=True)
    return tuple(pose), tuple(phi), tuple(rho)


def _points(i):
    A = sp.Matrix([*sp.symbols(f"A{i}_x A{i}_y", real=True), 0])
    B = sp.Matrix([*sp.symbols(f"B{i}_x B{i}_y", real=True), 0])
    return A, B


def _planar_inertia(I):
    """A body turning about z only: its inertia about the other axes never enters (zero, not a parameter)."""
    return sp.diag(0, 0, I)


def mechanism(name="3rpr"):
    """The 3-RPR in its configuration space (9 coordinates, 6 constraints): see the module docstring.

    Examples
    --------
    >>> mech = mechanism()
    >>> mech.n, mech.k, len(mech.bodies), [f.name for f in mech.inputs]
    (9, 6, 7, ['f_1', 'f_2', 'f_3'])
    """
    pose, phi, rho = coordinates()
    x, y, alpha = pose
    m_p, I_p, m_c, I_c, d_c, m_r, I_r, d_r, g = sp.symbols("m_p I_p m_c I_c d_c m_r I_r d_r g", real=True)
    p = sp.Matrix([x, y, 0])
    R = rot_z(alpha)
    bodies = [Body("platform", m_p, _planar_inertia(I_p), p, R)]
    eta = []
    f = sp.symbols(" ".join(f"f_{i}" for i in LEGS), real=True)
    for i in LEGS:
        A, B = _points(i)
        Rl = rot_z(phi[i - 1])
        u = Rl * sp.Matrix([1, 0, 0])
        bodies.append(Body(f"cylinder{i}", m_c, _planar_inertia(I_c), A + d_c * u, Rl))
        bodies.append(Body(f"rod{i}", m_r, _planar_inertia(I_r), A + (rho[i - 1] - d_r) * u, Rl))
        closure = A + rho[i - 1] * u - (p + R * B)
        eta.extend([closure[0], closure[1]])
    coords = pose + phi + rho
    return Mechanism(name, coords, bodies, gravity=(0, -g, 0), constraints=eta, inputs=f,
                     forces=[0] * 6 + list(f))


#: indices of the task coordinates (the platform pose) and of the actuated ones (the leg lengths) in q
TASK = (0, 1, 2)
ACTUATED = (6, 7, 8)


def parameter_values(params: ThreeRPRParameters) -> dict:
    """The numeric value of every parameter symbol of :func:`mechanism`, by symbol name.

    Examples
    --------
    >>> values = parameter_values(ThreeRPRParameters.example())
    >>> values["m_p"], len(values)
    (2.0, 21)
    """
    P = params
    v = {"m_p": P.platform_mass, "I_p": P.platform_inertia, "m_c": P.cylinder_mass, "I_c": P.cylinder_inertia,
         "d_c": P.cylinder_com, "m_r": P.rod_mass, "I_r": P.rod_inertia, "d_r": P.rod_com, "g": P.gravity}
    for i in LEGS:
        for j, ax in enumerate("xy"):
            v[f"A{i}_{ax}"] = float(P.base_points[i - 1, j])
            v[f"B{i}_{ax}"] = float(P.platform_points[i - 1, j])
    return {k: float(val) for k, val in v.items()}


_INERTIAL = {"m_p": "platform_mass", "I_p": "platform_inertia", "m_c": "cylinder_mass", "I_c": "cylinder_inertia",
             "d_c": "cylinder_com", "m_r": "rod_mass", "I_r": "rod_inertia", "d_r": "rod_com"}


def inertial_values(params: ThreeRPRParameters, values) -> ThreeRPRParameters:
    """A copy of ``params`` with the inertial parameters of :func:`mechanism` (masses, moments of inertia about
    z, centre-of-mass offsets) set from ``values`` ({symbol name: value}); those not given are kept.

    Examples
    --------
    >>> inertial_values(ThreeRPRParameters.example(), {"m_p": 3.0}).platform_mass
    3.0
    """
    values = {str(k): float(v) for k, v in dict(values).items()}
    unknown = sorted(set(values) - set(_INERTIAL))
    if unknown:
        raise ParameterError(f"no inertial parameter(s) {unknown} in the 3-RPR description (those are "
                             f"{sorted(_INERTIAL)})")
    return params.replace(**{_INERTIAL[k]: v for k, v in values.items()})


# ------------------------------------------------------------------------------------------ kinematics
def inverse_kinematics():
    """The closed-form inverse kinematics, symbolically: ``(values, guards)``.

    ``values`` maps phi_1..3 and rho_1..3 to expressions in the pose and the parameters,
    ``rho_i = |p + R B_i - A_i|``, ``phi_i = atan2(d_y, d_x)``; ``guards`` lists ``(leg, "length", expr)`` with
    ``expr > 0`` where the map is valid (a leg of zero length has no direction).

    Examples
    --------
    >>> values, guards = inverse_kinematics()
    >>> len(values), guards[0][:2]
    (6, (1, 'length'))
    """
    pose, phi, rho = coordinates()
    x, y, alpha = pose
    R = rot_z(alpha)
    values, guards = {}, []
    for i in LEGS:
        A, B = _points(i)
        d = sp.Matrix([x, y, 0]) + R * B - A
        length = sp.sqrt(d[0] ** 2 + d[1] ** 2)
        values[phi[i - 1]] = sp.atan2(d[1], d[0])
        values[rho[i - 1]] = length
        guards.append((i, "length", length - MIN_LENGTH))
    return values, guards


def _rot2(alpha):
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s], [s, c]])


def platform_pivots(params: ThreeRPRParameters, x):
    """World coordinates (3, 2) of the platform pivots at the pose x = (x, y, alpha).

    Examples
    --------
    >>> P = ThreeRPRParameters.example()
    >>> bool(np.allclose(platform_pivots(P, [0.0, 0.0, 0.0]), P.platform_points))
    True
    """
    x = np.asarray(x, dtype=float)
    return x[:2] + params.platform_points @ _rot2(x[2]).T


def ik(params: ThreeRPRParameters, x):
    """Numeric closed-form IK of one pose x = (x, y, alpha): (rho, phi), each shape (3,).

    Raises :class:`~pmdyn.errors.KinematicsError` for a non-finite pose or a leg of zero length.

    Examples
    --------
    >>> rho, phi = ik(ThreeRPRParameters.example(), [0.05, -0.05, 0.1])
    >>> rho.shape, bool((rho > 0).all())
    ((3,), True)
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (3,) or not np.isfinite(x).all():
        raise KinematicsError(f"x must be 3 finite numbers (x, y, alpha), got {x!r}")
    d = platform_pivots(params, x) - params.base_points
    rho = np.hypot(d[:, 0], d[:, 1])
    if (rho <= MIN_LENGTH).any():
        raise KinematicsError(f"leg {int(np.argmin(rho)) + 1} has zero length at the pose {x.tolist()}")
    return rho, np.arctan2(d[:, 1], d[:, 0])


def ik_velocity(params: ThreeRPRParameters, x, xdot):
    """(rhodot, phidot) at the pose x with rates xdot = (xdot, ydot, alphadot).

    Examples
    --------
    >>> P, x, xd = ThreeRPRParameters.example(), np.array([0.05, -0.05, 0.1]), np.array([0.1, 0.0, 0.2])
    >>> h = 1e-6
    >>> fd = (ik(P, x + h * xd)[0] - ik(P, x - h * xd)[0]) / (2 * h)
    >>> bool(np.allclose(ik_velocity(P, x, xd)[0], fd, atol=1e-8))
    True
    """
    x, xdot = np.asarray(x, float), np.asarray(xdot, float)
    rho, phi = ik(params, x)
    rb = params.platform_points @ _rot2(x[2]).T                    # R B_i
    v = xdot[:2] + xdot[2] * np.column_stack([-rb[:, 1], rb[:, 0]])
    u = np.column_stack([np.cos(phi), np.sin(phi)])
    n = np.column_stack([-np.sin(phi), np.cos(phi)])
    return np.einsum("ij,ij->i", u, v), np.einsum("ij,ij->i", n, v) / rho


def configuration(params: ThreeRPRParameters, x):
    """The 9 coordinates q = (x, y, alpha, phi, rho) of the pose x by the closed-form IK.

    Examples
    --------
    >>> configuration(ThreeRPRParameters.example(), [0.0, 0.0, 0.0]).shape
    (9,)
    """
    rho, phi = ik(params, x)
    return np.concatenate([np.asarray(x, float), phi, rho])


def _polymul(a, b):
    return np.polynomial.polynomial.polymul(a, b)


def _linear(cc, cs, c1):
    """cc cos(alpha) + cs sin(alpha) + c1 times (1 + t^2), t = tan(alpha / 2): coefficients in t (low first)."""
    return np.array([cc + c1, 2 * cs, c1 - cc])


def forward_polynomial(params: ThreeRPRParameters, rho):
    """The univariate polynomial in ``t = tan(alpha / 2)`` whose real roots are the assembly modes.

    Subtracting leg 1's closure ``|p + R B_1 - A_1|^2 = rho_1^2`` from legs 2 and 3 leaves two equations linear
    in ``p``, ``K(alpha) p = r(alpha)``, with K and r linear in (cos alpha, sin alpha, 1). Cramer's rule gives
    ``p = N / D`` (N, D quadratic); leg 1's closure times ``D^2`` is then a form of degree 5 in
    (cos, sin, 1), a polynomial of degree 10 in t after multiplying by ``(1 + t^2)^5``. Two factors ``1 + t^2``
    (the roots +-i) are spurious, which leaves the classical sextic. Returns the coefficients, lowest first.

    Examples
    --------
    >>> len(forward_polynomial(ThreeRPRParameters.example(), [1.05, 0.5, 1.35]))    # degree 6
    7
    """
    A, B = params.base_points, params.platform_points
    rho = np.asarray(rho, dtype=float)
    # e_i = R B_i - A_i = cos * (B_x, B_y) + sin * (-B_y, B_x) - A_i; each entry a linear form (cc, cs, c1)
    def e(i):
        return [np.array([B[i, 0], -B[i, 1], -A[i, 0]]), np.array([B[i, 1], B[i, 0], -A[i, 1]])]

    def sq_minus(i):
        # |e_i|^2 - rho_i^2 = |B|^2 + |A|^2 - 2 A.R B - rho^2, linear in (cos, sin, 1)
        ax, ay = A[i]
        bx, by = B[i]
        return np.array([-2 * (ax * bx + ay * by), -2 * (ay * bx - ax * by),
                         bx * bx + by * by + ax * ax + ay * ay - rho[i] ** 2])

    T = lambda f: _linear(*f)  # noqa: E731 - a linear form as a polynomial in t (times 1 + t^2)
    e1 = e(0)
    K, r = [], []
    for i in (1, 2):
        ei = e(i)
        K.append([T(2 * (ei[0] - e1[0])), T(2 * (ei[1] - e1[1]))])
        r.append(T(-(sq_minus(i) - sq_minus(0))))
    D = np.polynomial.polynomial.polysub(_polymul(K[0][0], K[1][1]), _polymul(K[0][1], K[1][0]))
    Nx = np.polynomial.polynomial.polysub(_polymul(r[0], K[1][1]), _polymul(K[0][1], r[1]))
    Ny = np.polynomial.polynomial.polysub(_polymul(K[0][0], r[1]), _polymul(r[0], K[1][0]))
    w = np.array([1.0, 0.0, 1.0])                      # 1 + t^2
    E1x, E1y, S1 = T(e1[0]), T(e1[1]), T(sq_minus(0))
    # (N/D + e1)^2 = rho1^2  <=>  |N|^2 + 2 D (N . e1) + D^2 (|e1|^2 - rho1^2) = 0, homogenised to degree 5
    terms = [_polymul(_polymul(Nx, Nx) + 0, w), _polymul(_polymul(Ny, Ny), w),
             2 * _polymul(D, _polymul(Nx, E1x) + 0), 2 * _polymul(D, _polymul(Ny, E1y)),
             _polymul(_polymul(D, D), S1)]
    P = np.zeros(11)
    for c in terms:
        P[:len(c)] += c
    # divide out the spurious (1 + t^2)^2
    q, rem = np.polynomial.polynomial.polydiv(P, _polymul(w, w))
    scale = max(np.max(np.abs(P)), 1e-300)
    if np.max(np.abs(rem)) > 1e-8 * scale:             # pragma: no cover - a derivation error, not an input error
        raise KinematicsError("forward_polynomial: (1 + t^2)^2 does not divide the eliminant")
    return q


def _pose_of_angle(params, rho, alpha):
    A, B = params.base_points, params.platform_points
    R = _rot2(alpha)
    e = B @ R.T - A                                    # e_i (3, 2)
    K = 2 * (e[1:] - e[0])
    s = np.einsum("ij,ij->i", e, e) - np.asarray(rho) ** 2
    r = -(s[1:] - s[0])
    return np.linalg.solve(K, r)


def _residual(params, rho, x):
    return ik(params, x)[0] - rho


def forward_kinematics(params: ThreeRPRParameters, rho, *, tol=1e-10, polish=3):
    """Every assembly mode of the leg lengths rho (3,): an array (m, 3) of poses (x, y, alpha), alpha in
    (-pi, pi], sorted by alpha; m is 0, 2, 4 or 6 (a double root, at a singular pose, counts once).

    The real roots of :func:`forward_polynomial` give alpha, a linear solve gives (x, y), and ``polish``
    Newton steps on the three closures refine each pose; a root whose pose misses the leg lengths by more
    than ``tol`` (m) is dropped. (alpha = pi, t infinite, is covered by also solving in the rotated variable.)

    Examples
    --------
    >>> P = ThreeRPRParameters.example()
    >>> x = np.array([0.05, -0.1, 0.2])
    >>> modes = forward_kinematics(P, ik(P, x)[0])
    >>> bool(np.min(np.abs(modes - x).max(axis=1)) < 1e-12)
    True
    """
    rho = np.asarray(rho, dtype=float)
    if rho.shape != (3,) or not np.isfinite(rho).all() or (rho <= 0).any():
        raise KinematicsError(f"rho must be 3 positive leg lengths, got {rho!r}")
    alphas = []
    for offset in (0.0, np.pi):                        # the second pass sees alpha = pi as t = 0
        P = params.replace(platform_points=params.platform_points @ _rot2(offset).T) if offset else params
        coeffs = forward_polynomial(P, rho)
        roots = np.polynomial.polynomial.polyroots(np.trim_zeros(coeffs, "b")) if np.any(coeffs) else []
        for t in roots:
            if abs(t.imag) <= 1e-7 * max(1.0, abs(t.real)) and abs(t.real) <= 1.0:   # |alpha| <= pi/2
                alphas.append(2 * np.arctan(t.real) + offset)
    poses = []
    for a in alphas:
        a = (a + np.pi) % (2 * np.pi) - np.pi
        try:
            x = np.r_[_pose_of_angle(params, rho, a), a]
            for _ in range(polish):
                r = _residual(params, rho, x)
                J = np.empty((3, 3))
                for k in range(3):
                    dx = np.zeros(3)
                    dx[k] = 1e-7
                    J[:, k] = (_residual(params, rho, x + dx) - _residual(params, rho, x - dx)) / 2e-7
                x = x - np.linalg.lstsq(J, r, rcond=None)[0]
            if np.max(np.abs(_residual(params, rho, x))) > tol:
                continue
        except (np.linalg.LinAlgError, KinematicsError):
            continue
        x[2] = (x[2] + np.pi) % (2 * np.pi) - np.pi
        if not any(np.max(np.abs(x - y)) < 1e-7 for y in poses):
            poses.append(x)
    poses.sort(key=lambda v: v[2])
    return np.array(poses).reshape(-1, 3)
