"""Root tracking of the SRSPM's forward kinematics along a sampled leg-length trajectory (thesis Sec. 3.1.2).

For leg lengths ``l`` the dependent extended coordinates ``y = (x, y, z, c1, c2, c3, phi_1..6, psi_1..6)``
(18 of them) solve the 18 vertex constraints of the extended space (conventions §4.5),

    eta(y, l) = b_i + l_i R_y(phi_i) R_x(psi_i) e_z - (p + R(c) a_{l,i}) = 0,    i = 1..6,

evaluated, with their Jacobian, by the generated constraint kernel of
:func:`pmdyn.mechanisms.srspm.specification.extended_model`. Three trackers follow one solution branch through the
samples ``t_k`` of a given trajectory ``l(t)``:

* :func:`track_newton` -- Method 3: Newton-Raphson at every sample, warm-started from the previous one;
* :func:`track_nearest` -- Method 1: at every sample a set of forward-kinematics (FK) solutions, here the
  distinct roots reached by Newton from random starting poses (plus the previous solution), and the one
  nearest the previous sample. This set is *not* guaranteed to contain every real FK solution;
* :func:`track_integrate` -- Method 2: integration of the first-order constraint
  ``ydot = -J_eta,y^-1 J_eta,l ldot`` from sample to sample; nothing pulls the result back onto
  ``eta = 0``, so the loop-closure error drifts.

Each returns a :class:`Tracked` with the tracked extended coordinates and per-step statistics. Failures raise
:class:`~pmdyn.errors.KinematicsError` or :class:`~pmdyn.errors.SingularityError` naming the sample index and
time. Lengths in m, times in s, angles in rad; Cayley parameters are dimensionless.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...errors import KinematicsError, SimulationError, SingularityError
from ... import ode as integrators
from ...codegen.model import Model
from .description import extended_mechanism, parameter_values
from ...numerics import condition_number
from .kinematics import ik
from ...kinematics.tracking import COND_LIMIT, newton

__all__ = ["Tracked", "track_newton", "track_nearest", "track_integrate", "random_starts", "canonical",
           "wrapped_distance", "ConstraintKernel", "condition_number", "MERGE_TOL", "ACCEPT_TOL", "INTEGRATORS"]

DEP = slice(0, 18)       # dependent coordinates y = (pose, phi, psi) inside q_e
ANGLES = slice(6, 18)    # phi_1..6, psi_1..6 inside y
LEGS = slice(18, 24)
MERGE_TOL = 1e-8         # two FK solutions closer than this (max-abs, angles wrapped) are one solution
ACCEPT_TOL = 1e-10       # m: an FK solution must close every loop to this
INTEGRATORS = ("euler", "rk4", "rkf45", "dop853")


@dataclass
class Tracked:
    """Result of a tracker: one row per sample.

    Attributes
    ----------
    method : str
        "newton" (Method 3), "nearest" (Method 1) or "integrate-<integrator>" (Method 2).
    t : ndarray (N,)
        Sample times (s).
    q : ndarray (N, 24)
        Tracked extended coordinates (x, y, z, c1, c2, c3, phi, psi, l) per sample (m, 1, rad, m).
    residual : ndarray (N,)
        Loop-closure error max|eta| at each sample (m).
    iterations : ndarray (N,)
        Newton iterations of the sample (Method 3; Method 1: summed over all starts), or right-hand-side
        evaluations of the integrator (Method 2).
    seconds : ndarray (N,)
        Wall-clock time spent on each sample (s), statistics excluded.
    cond : ndarray (N,)
        1-norm condition number of J_eta,y at the tracked coordinates.
    n_solutions : ndarray (N,) or None
        Method 1: number of distinct FK solutions found at each sample.
    gap : ndarray (N,) or None
        Method 1: distance to the chosen solution divided by the distance to the runner-up (1 means a tie:
        the choice is ambiguous; NaN when only one solution was found).
    steps : ndarray (N,) or None
        Method 2: accepted integration steps in the interval ending at each sample.
    solutions : list or None
        Method 1: the distinct solutions (array (n_k, 18), canonical form) found at each sample.
    """

    method: str
    t: np.ndarray
    q: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    seconds: np.ndarray
    cond: np.ndarray
    n_solutions: np.ndarray | None = None
    gap: np.ndarray | None = None
    steps: np.ndarray | None = None
    solutions: list | None = field(default=None, repr=False)

    @property
    def pose(self):
        """Tracked platform poses (x, y, z, c1, c2, c3), shape (N, 6)."""
        return self.q[:, :6]

    @property
    def legs(self):
        return self.q[:, LEGS]


# ---------------------------------------------------------------------------------------------------------
# shared helpers

_MODEL = []


def _extended_model():
    """The generated SRSPM ECS model (one per process; the same cache entry the formulations load)."""
    if not _MODEL:
        _MODEL.append(Model(extended_mechanism()))
    return _MODEL[0]


class ConstraintKernel:
    """eta and J_eta of the extended-space model at (y, l), with the parameter vector of ``params``.

    ``residual(y)`` returns (eta, J_eta,y) at the leg lengths set by ``set_legs(l)`` (the form that
    :func:`pmdyn.kinematics.tracking.newton` takes); ``full(y, l)`` returns (eta, J_eta,y, J_eta,l).
    """

    def __init__(self, params):
        self.params = params
        self.model = _extended_model()
        self.p = self.model.parameters(parameter_values(params))
        self.q = np.zeros(24)

    def set_legs(self, l):
        self.q[LEGS] = l

    def residual(self, y):
        self.q[DEP] = y
        eta, J = self.model.constraints(self.q, self.p)
        return eta, J[:, DEP]

    def full(self, y, l):
        q = np.empty(24)
        q[DEP], q[LEGS] = y, l
        eta, J = self.model.constraints(q, self.p)
        return eta, J[:, DEP], J[:, LEGS]


def _where(k, t):
    return f" at sample {k} (t = {t:.6g} s)"


def _inputs(params, times, legs, x0, ldot=None):
    try:
        T = np.asarray(times, dtype=float)
        L = np.asarray(legs, dtype=float)
        X0 = np.asarray(x0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise KinematicsError(f"times, legs and x0 must be real arrays: {exc}") from exc
    if T.ndim != 1 or T.size < 1:
        raise KinematicsError(f"times must have shape (N,) with N >= 1, got {T.shape}")
    if L.shape != (T.size, 6):
        raise KinematicsError(f"legs must have shape (N, 6) = ({T.size}, 6), got {L.shape}")
    if X0.shape != (6,):
        raise KinematicsError(f"x0 must be a pose of shape (6,), got {X0.shape}")
    if T.size > 1 and not (np.diff(T) > 0).all():
        k = int(np.argmax(~(np.diff(T) > 0))) + 1
        raise KinematicsError(f"times must increase strictly: sample {k} (t = {T[k]:.6g} s) does not")
    for name, A in (("times", T), ("legs", L), ("x0", X0)):
        if not np.isfinite(A).all():
            raise KinematicsError(f"{name} must be finite")
    if (L <= 0).any():
        k, i = np.unravel_index(int(np.argmax(L <= 0)), L.shape)
        raise KinematicsError(f"leg {i + 1} has non-positive length {L[k, i]:.6g} m{_where(k, T[k])}")
    out = [T, L, X0]
    if ldot is not None:
        Ld = np.asarray(ldot, dtype=float)
        if Ld.shape != L.shape:
            raise KinematicsError(f"ldot must have the shape of legs, {L.shape}, got {Ld.shape}")
        if not np.isfinite(Ld).all():
            raise KinematicsError("ldot must be finite")
        out.append(Ld)
    return out


def _guess(params, x0):
    """[x0, phi, psi] of the closed-form IK at x0: the branch the trackers start on."""
    _, phi, psi = ik(params, x0)
    return np.concatenate([x0, phi, psi])




def _sample(kern, k, t, y, tol, max_iter, cond_limit):
    """Newton at sample k from y, with the sample named in every error; (y, iterations, max|eta|)."""
    try:
        yk, it, err = newton(kern.residual, y, tol=tol, max_iter=max_iter, cond_limit=cond_limit,
                             context=_where(k, t))
    except SingularityError as exc:
        exc.time = float(t)
        exc.sample = k
        raise
    except KinematicsError as exc:
        exc.time = float(t)
        exc.sample = k
        raise
    return yk, it, err


def _statistics(kern, T, Q):
    res = np.empty(len(T))
    cond = np.empty(len(T))
    for k in range(len(T)):
        eta, Jy, _ = kern.full(Q[k, DEP], Q[k, LEGS])
        res[k] = np.max(np.abs(eta))
        cond[k] = condition_number(Jy)
    return res, cond


# ---------------------------------------------------------------------------------------------------------
# Method 3

def track_newton(params, times, legs, x0, tol=1e-13, max_iter=25, cond_limit=COND_LIMIT):
    """Method 3: Newton-Raphson root tracking, warm-started from the previous sample.

    Parameters
    ----------
    params : SRSPMParameters
    times : array_like (N,)
        Sample times (s), strictly increasing.
    legs : array_like (N, 6)
        Leg lengths l_1..l_6 at the samples (m).
    x0 : array_like (6,)
        Pose near the solution at the first sample (m, Cayley parameters); the closed-form IK at x0 gives
        the U-joint branch (cos psi > 0) and the first guess.
    tol : float
        Numerical zero of the loop closure, max|eta| (m).
    max_iter : int
        Iteration cap per sample.
    cond_limit : float
        Largest 1-norm condition number of J_eta,y accepted at any iterate. The default (1e12) stops only at
        a numerically singular Jacobian. A much smaller value works as a guard that stops the tracker before
        a singularity, where branches merge and a silent branch jump becomes possible (Chapter 3).

    Returns
    -------
    Tracked

    Raises
    ------
    SingularityError, KinematicsError
        Naming the sample index and time (also set as the attributes ``sample`` and ``time``).
    """
    T, L, X0 = _inputs(params, times, legs, x0)
    kern = ConstraintKernel(params)
    n = T.size
    Q = np.empty((n, 24))
    its = np.zeros(n, dtype=int)
    secs = np.zeros(n)
    y = _guess(params, X0)
    for k in range(n):
        t0 = time.perf_counter()
        kern.set_legs(L[k])
        y, its[k], _ = _sample(kern, k, T[k], y, tol, max_iter, cond_limit)
        secs[k] = time.perf_counter() - t0
        Q[k, DEP], Q[k, LEGS] = y, L[k]
    res, cond = _statistics(kern, T, Q)
    return Tracked("newton", T, Q, res, its, secs, cond)


# ---------------------------------------------------------------------------------------------------------
# Method 1

def canonical(y):
    """The representative of an FK solution (array (..., 18)): U-joints on the branch cos psi >= 0 and every
    angle wrapped into [-pi, pi).

    (phi, psi) and (phi + pi, pi - psi) give the same leg axis (the leg turned by pi about itself), and
    angles are defined modulo 2 pi; these copies are one solution.
    """
    y = np.array(y, dtype=float)
    phi, psi = y[..., 6:12], y[..., 12:18]
    flip = np.cos(psi) < 0
    phi[flip] += np.pi
    psi[flip] = np.pi - psi[flip]
    y[..., ANGLES] = np.mod(y[..., ANGLES] + np.pi, 2 * np.pi) - np.pi
    return y


def wrapped_distance(a, b):
    """max |a - b| over the 18 dependent coordinates, the angle differences wrapped into [-pi, pi).

    The thesis's Method 1 maps the angles into [0, 2 pi] before differencing; wrapping the *difference*
    gives the same distance away from the seam and removes the false jump of 2 pi across it
    (phi_1 = -0.18 rad at the reference pose lies just below the seam at 0).
    """
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[..., ANGLES] = np.mod(d[..., ANGLES] + np.pi, 2 * np.pi) - np.pi
    return np.max(np.abs(d), axis=-1)


def random_starts(params, rng, n):
    """n random starting points y = (pose, IK angles) for the FK search.

    Positions uniform in |x|, |y| <= 0.6 r_b and 0.3 r_b <= |z| <= 1.4 r_b on either side of the base plane
    (r_b the largest base radius), orientations about a uniformly random axis by an angle uniform in
    [0, pi/2), written as Cayley parameters; the U-joint angles are the closed-form IK of that pose.
    """
    rb = float(np.max(np.linalg.norm(params.base_points, axis=1)))
    out = np.empty((n, 18))
    for s in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        c = np.tan(rng.uniform(0.0, np.pi / 2) / 2) * axis
        pos = np.array([rng.uniform(-0.6, 0.6) * rb, rng.uniform(-0.6, 0.6) * rb,
                        rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 1.4) * rb])
        out[s] = _guess(params, np.concatenate([pos, c]))
    return out


def _solutions(kern, starts, tol, max_iter):
    """Distinct canonical FK roots reached by Newton from the starts; (array (m, 18), total iterations)."""
    found = []
    total = 0
    for y0 in starts:
        try:
            y, it, err = newton(kern.residual, y0, tol=tol, max_iter=max_iter)
        except (KinematicsError, SingularityError):
            continue
        total += it
        if not err <= ACCEPT_TOL:
            continue
        y = canonical(y)
        if not found or wrapped_distance(np.asarray(found), y).min() >= MERGE_TOL:
            found.append(y)
    return np.asarray(found).reshape(-1, 18), total


def track_nearest(params, times, legs, x0, n_starts=40, seed=0, tol=1e-12, max_iter=25):
    """Method 1: nearest-neighbour root tracking over a set of FK solutions found at every sample.

    At sample k Newton runs from the previous solution and from ``n_starts`` random starting points
    (:func:`random_starts`, generator ``numpy.random.default_rng(seed)``); the converged roots that close the
    loops to 1e-10 m are put in canonical form (:func:`canonical`) and merged when within 1e-8. Of these,
    the one with the smallest :func:`wrapped_distance` to the previous sample is chosen (at the first
    sample, to the IK of x0). The set is what random-start Newton found, *not* a completeness-guaranteed FK.

    Parameters
    ----------
    params, times, legs, x0 : as :func:`track_newton`
    n_starts : int
        Random starts per sample (besides the previous solution).
    seed : int
        Seed of the random starts (the result is reproducible).
    tol, max_iter : Newton's numerical zero (m) and iteration cap per start.

    Returns
    -------
    Tracked
        With ``n_solutions``, ``gap`` and ``solutions`` set; ``iterations`` sums the Newton iterations of all
        converged starts of a sample.

    Raises
    ------
    KinematicsError
        When no start converges at a sample (names the sample and time).
    """
    T, L, X0 = _inputs(params, times, legs, x0)
    if int(n_starts) < 0:
        raise KinematicsError(f"n_starts must be >= 0, got {n_starts}")
    kern = ConstraintKernel(params)
    rng = np.random.default_rng(seed)
    n = T.size
    Q = np.empty((n, 24))
    its = np.zeros(n, dtype=int)
    secs = np.zeros(n)
    count = np.zeros(n, dtype=int)
    gap = np.full(n, np.nan)
    sols = []
    prev = canonical(_guess(params, X0))
    for k in range(n):
        t0 = time.perf_counter()
        kern.set_legs(L[k])
        starts = np.vstack([prev[None, :], random_starts(params, rng, int(n_starts))])
        found, its[k] = _solutions(kern, starts, tol, max_iter)
        if len(found) == 0:
            exc = KinematicsError(f"no forward-kinematics solution found from {len(starts)} starts{_where(k, T[k])}")
            exc.sample, exc.time = k, float(T[k])
            raise exc
        dist = wrapped_distance(found, prev)
        order = np.argsort(dist, kind="stable")
        prev = found[order[0]]
        secs[k] = time.perf_counter() - t0
        if len(found) > 1:
            gap[k] = dist[order[0]] / dist[order[1]]
        count[k] = len(found)
        sols.append(found)
        Q[k, DEP], Q[k, LEGS] = prev, L[k]
    res, cond = _statistics(kern, T, Q)
    return Tracked("nearest", T, Q, res, its, secs, cond, n_solutions=count, gap=gap, solutions=sols)


# ---------------------------------------------------------------------------------------------------------
# Method 2

def _hermite(ta, tb, la, lb, va, vb):
    """Cubic Hermite interpolant of l on [ta, tb] from the end values and rates: t -> (l(t), ldot(t))."""
    h = tb - ta

    def f(t):
        s = (t - ta) / h
        s2, s3 = s * s, s * s * s
        l = (2 * s3 - 3 * s2 + 1) * la + (s3 - 2 * s2 + s) * h * va + (-2 * s3 + 3 * s2) * lb + (s3 - s2) * h * vb
        ld = ((6 * s2 - 6 * s) * la + (3 * s2 - 4 * s + 1) * h * va + (-6 * s2 + 6 * s) * lb
              + (3 * s2 - 2 * s) * h * vb) / h
        return l, ld

    return f


def track_integrate(params, times, legs, ldot, x0, method="rkf45", rtol=1e-6, atol=1e-6, substeps=1,
                    cond_limit=COND_LIMIT, tol=1e-13, max_iter=25):
    """Method 2: integration of the first-order constraint from sample to sample.

    Between samples k-1 and k the leg lengths are the cubic Hermite interpolant of (l, ldot) at the two
    samples, and the dependent coordinates obey

        ydot = -J_eta,y(y, l)^-1 J_eta,l(y) ldot(t),

    integrated from the previous sample's value (thesis Method 2). The exact flow keeps eta constant (its
    time derivative J_eta,y ydot + J_eta,l ldot vanishes identically), so the loop-closure error at a sample
    is the sum of the integrator's local errors mapped through J_eta,y: it drifts and is never corrected.
    The first sample is solved by Newton from the IK of x0 (a consistent initial condition).

    Parameters
    ----------
    params, times, legs, x0 : as :func:`track_newton`
    ldot : array_like (N, 6)
        Leg-length rates at the samples (m/s).
    method : {"euler", "rk4", "rkf45", "dop853"}
        Explicit Euler or classical RK4 with ``substeps`` equal steps per sample interval, or the adaptive
        :func:`pmdyn.ode.rkf45` (GSL semantics) / ``dop853`` with ``rtol``, ``atol``.
    cond_limit : float
        Largest 1-norm condition number of J_eta,y accepted at a right-hand-side evaluation.
    tol, max_iter : Newton's settings for the first sample.

    Returns
    -------
    Tracked
        ``iterations`` holds the right-hand-side evaluations per interval and ``steps`` the accepted steps.

    Raises
    ------
    SingularityError, KinematicsError
        Naming the sample (the end of the interval being integrated) and the time.
    """
    T, L, X0, Ld = _inputs(params, times, legs, x0, ldot)
    if method not in INTEGRATORS:
        raise KinematicsError(f"unknown integrator {method!r}; choose one of {INTEGRATORS}")
    if int(substeps) < 1:
        raise KinematicsError(f"substeps must be >= 1, got {substeps}")
    kern = ConstraintKernel(params)
    n = T.size
    Q = np.empty((n, 24))
    nfev = np.zeros(n, dtype=int)
    steps = np.zeros(n, dtype=int)
    secs = np.zeros(n)
    t0 = time.perf_counter()
    kern.set_legs(L[0])
    y, nfev[0], _ = _sample(kern, 0, T[0], _guess(params, X0), tol, max_iter, cond_limit)
    secs[0] = time.perf_counter() - t0
    Q[0, DEP], Q[0, LEGS] = y, L[0]
    calls = [0]

    for k in range(1, n):
        legs_at = _hermite(T[k - 1], T[k], L[k - 1], L[k], Ld[k - 1], Ld[k])
        where = _where(k, T[k])

        def rhs(t, yy, legs_at=legs_at, where=where):
            calls[0] += 1
            l, ld = legs_at(t)
            _, Jy, Jl = kern.full(yy, l)
            try:
                Jinv = np.linalg.inv(Jy)
            except np.linalg.LinAlgError:
                raise SingularityError(f"J_eta,y is exactly singular at t = {t:.6g} s, integrating to{where}",
                                       matrix="J_eta,y", cond=np.inf, det=0.0, time=float(t)) from None
            cond = condition_number(Jy, Jinv)
            if cond > cond_limit:
                raise SingularityError(f"J_eta,y is singular at t = {t:.6g} s, integrating to{where}: condition "
                                       f"number {cond:.3g} > {cond_limit:.1g}", matrix="J_eta,y",
                                       cond=float(cond), det=float(np.linalg.det(Jy)), time=float(t))
            return -Jinv @ (Jl @ ld)

        t0 = time.perf_counter()
        calls[0] = 0
        try:
            y, steps[k] = _advance(rhs, T[k - 1], T[k], y, method, rtol, atol, int(substeps))
        except SimulationError as exc:
            cause = exc.cause if exc.cause is not None else exc
            if isinstance(cause, SingularityError):
                cause.sample = k
                raise cause from None
            err = KinematicsError(f"integration of the first-order constraint failed{where}: {cause}")
            err.sample, err.time = k, float(T[k])
            raise err from exc
        except SingularityError as exc:
            exc.sample = k
            raise
        secs[k] = time.perf_counter() - t0
        nfev[k] = calls[0]
        if not np.isfinite(y).all():
            err = KinematicsError(f"integration of the first-order constraint diverged{where}")
            err.sample, err.time = k, float(T[k])
            raise err
        Q[k, DEP], Q[k, LEGS] = y, L[k]
    res, cond = _statistics(kern, T, Q)
    return Tracked(f"integrate-{method}", T, Q, res, nfev, secs, cond, steps=steps)


def _advance(rhs, ta, tb, y, method, rtol, atol, substeps):
    """y at tb from y at ta; (y, accepted steps)."""
    if method == "euler":
        h = (tb - ta) / substeps
        for i in range(substeps):
            y = y + h * rhs(ta + i * h, y)
        return y, substeps
    if method == "rk4":
        h = (tb - ta) / substeps
        for i in range(substeps):
            y = integrators.rk4_step(rhs, ta + i * h, y, h)
        return y, substeps
    if method == "rkf45":
        sol = integrators.rkf45(rhs, (ta, tb), y, t_eval=[tb], rtol=rtol, atol=atol, h0=(tb - ta))
    else:
        sol = integrators.dop853(rhs, (ta, tb), y, t_eval=[tb], rtol=rtol, atol=atol)
    return sol.y[-1].copy(), sol.nsteps
