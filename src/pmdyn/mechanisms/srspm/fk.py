"""Forward kinematics of the SRSPM: *all* real poses for given leg lengths, by homotopy continuation.

Formulation (Study parameters)
------------------------------
A pose is written with Study parameters ``z = (e, g) = (e0, e1, e2, e3, g0, g1, g2, g3)``, a point of the
projective space ``P^7``: ``e`` is a quaternion (not necessarily unit) for the rotation and ``g`` carries the
translation,

    R = Rhat(e) / |e|^2,    Rhat(e) v = e v conj(e),    p = 2 vec(g conj(e)) / |e|^2,

with the *Study quadric* ``S(z) = e . g = e0 g0 + e1 g1 + e2 g2 + e3 g3 = 0`` (it makes ``g conj(e)`` a pure
quaternion). ``z`` and ``k z`` (``k != 0``) are the same pose, and ``e = 0`` is no pose at all.

On the Study quadric ``p = 2 g conj(e) / |e|^2``, so right-multiplying the leg vector
``d_i = p + R a_i - b_i`` (``a_i``, ``b_i`` as pure quaternions) by ``e`` gives

    d_i e = e a_i + 2 g - b_i e,    hence    |e|^2 (|d_i|^2 - l_i^2) = |e a_i - b_i e + 2 g|^2 - l_i^2 |e|^2.

The right-hand side is a homogeneous quadric ``Q_i(z) = z^T A_i z`` (``|q|^2`` is the sum of squares of the
components, a polynomial, also for complex ``z``): the leg condition cleared of its denominator and reduced
modulo the Study quadric (M. Husty's formulation of 1996). :func:`leg_quadric` derives it with sympy, and
:func:`leg_quadric_matrix` takes ``A_i`` as half its Hessian. ``A_i`` is a polynomial of degree 2 in the leg
parameters ``pi_i = (a_i, b_i, l_i^2)``; its 36 coefficient matrices are extracted once per process and
evaluated with numpy (:func:`quadric_matrices`).

The system and its root count
-----------------------------
Six leg quadrics, the Study quadric and a random complex linear chart ``c . z = 1`` are 8 equations in ``C^8``
with Bezout number ``2^7 = 128``. Their solution set consists of the isolated *poses* and of the *excess
component* ``e = 0, g.g = 0`` (every leg quadric reduces to ``4 g.g`` there), which is not a pose. A general
Gough-Stewart platform has 40 complex poses: the number found by Raghavan (1993) with a homotopy, by Husty (1996)
and Wampler (1996), and the degree of the univariate polynomial of Lee and Shim (2001).

Method
------
1. *Generic instance* (:func:`generic_start`): random complex ``a_i, b_i, l_i^2`` (fixed seed), solved by the
   total-degree homotopy ``H = (1 - t) F + t gamma G`` with ``G_k = z_k^2 - z_8^2`` (k = 1..7, 128 start
   points ``(+-1, ..., +-1, 1)`` scaled onto the chart) and a random ``gamma`` (:mod:`pmdyn.kinematics.homotopy`).
   Endpoints are polished by Newton and classified: finite and nonsingular with ``e != 0`` (poses), on the
   excess component (``e`` = 0), singular, or failed. Completeness check: exactly 40 distinct nonsingular poses,
   the known generic root count. Then every isolated solution of *every* instance of the family lies at the
   end of one of the 40 parameter paths below (Morgan and Sommese's coefficient-parameter theorem), with
   probability one over the random choices.
2. *Target* (:func:`forward_kinematics`): the parameter homotopy moves ``pi(t) = (1 - t) pi_target + t
   pi_generic`` along the straight segment from the generic complex parameters (t = 1) to the real SRSPM
   parameters (t = 0); the 40 generic poses are its start points. The generic end is random complex, so the
   segment misses the (real codimension 2) discriminant with probability one.
3. Endpoints that are finite (``|e|`` not small), real (after scaling, imaginary parts below ``real_tol``) are
   converted to ``(p, R)``, refined by real Newton on the six leg equations (in local pose coordinates
   ``R <- cayley(delta) R``, which works for every rotation), converted to Cayley parameters ``c`` when the
   rotation is not (numerically) a half turn, checked with the closed-form IK to ``ACCEPT_TOL`` and merged when
   within ``MERGE_TOL``.

Half turns cannot be written with Cayley parameters; such solutions are kept, with ``representable = False``,
their rotation matrix in ``rotations`` and no row in ``poses``.

Lengths in m; Cayley parameters dimensionless; times in s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ...errors import KinematicsError
from ...kinematics.homotopy import CONVERGED, DIVERGED, HomotopyError, PathResult, newton_polish, straight_line, track
from ...kinematics.rotations import cayley, cayley_inverse

__all__ = ["forward_kinematics", "FKResult", "GenericStart", "generic_start", "leg_quadric", "study_quadric",
           "leg_quadric_matrix", "loop_closure_numerator", "symbols", "quadric_matrices", "study_to_pose",
           "pose_to_study", "leg_lengths", "GENERIC_ROOT_COUNT", "BEZOUT", "ACCEPT_TOL", "MERGE_TOL", "REAL_TOL",
           "GENERIC_SEED"]

GENERIC_ROOT_COUNT = 40     # complex poses of a general Gough-Stewart platform
BEZOUT = 2 ** 7             # 7 quadrics and a linear chart in C^8
REAL_TOL = 1e-6             # an endpoint is real when its imaginary part is below this, relative to its size
ACCEPT_TOL = 1e-10          # m: a real solution must close every loop to this (max |l(x) - l|)
MERGE_TOL = 1e-8            # two real solutions closer than this (max-abs over p (m) and R) are one
GENERIC_SEED = 20240606     # the fixed seed of the generic instance
SINGULAR_MERGE_TOL = 1e-5   # the merge distance of solutions at a singularity (known to ~sqrt(eps) only)
HALF_TURN_MARGIN = 1e-8     # 1 + tr R below this: a (numerical) half turn, no Cayley parameters
COND_SINGULAR = 1e8         # an endpoint whose Jacobian has a larger condition number is singular
EXCESS_TOL = 1e-2           # |e| / |z| below this at a singular endpoint: it lies on the excess component e = 0
REAL_E_BOUND = 1.0 / np.sqrt(1.0 + 9.0 / 4.0)   # every real pose has |e| / |z| >= this (lengths scaled to <= 1)
NEAR_END = 1e-2             # a path that stalled at t below this ends at a singular point (polished, classified)


# ---------------------------------------------------------------------------------------------------------
# symbolic derivation (one source of truth for the quadrics)

def _qmul(p, q):
    """Hamilton product of two quaternions given as 4-sequences (scalar first)."""
    p0, p1, p2, p3 = p
    q0, q1, q2, q3 = q
    return (p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0)


@lru_cache(maxsize=None)
def symbols():
    """sympy symbols ``(z, a, b, l)``: Study parameters (8), platform point (3), base point (3), leg length."""
    import sympy as sp

    z = sp.symbols("e0:4") + sp.symbols("g0:4")
    a = sp.symbols("a_x a_y a_z")
    b = sp.symbols("b_x b_y b_z")
    return z, a, b, sp.Symbol("l")


@lru_cache(maxsize=None)
def leg_quadric():
    """The leg quadric ``Q = |e a - b e + 2 g|^2 - l^2 |e|^2`` (expanded sympy expression, see the module notes)."""
    import sympy as sp

    z, a, b, l = symbols()
    e, g = z[:4], z[4:]
    A, B = (0,) + a, (0,) + b
    v = [x - y + 2 * w for x, y, w in zip(_qmul(e, A), _qmul(B, e), g)]
    return sp.expand(sum(x * x for x in v) - l ** 2 * sum(x * x for x in e))


@lru_cache(maxsize=None)
def study_quadric():
    """The Study quadric ``e . g`` (sympy expression)."""
    z, _, _, _ = symbols()
    return sum(z[k] * z[k + 4] for k in range(4))


@lru_cache(maxsize=None)
def leg_quadric_matrix():
    """Symmetric 8x8 sympy matrix ``A`` with ``Q = z^T A z``: half the Hessian of :func:`leg_quadric`."""
    import sympy as sp

    z, _, _, _ = symbols()
    return (sp.hessian(leg_quadric(), z) / 2).applyfunc(sp.expand)


def loop_closure_numerator():
    """The pose form of the leg condition cleared of denominators: ``|Rhat a + 2 vec(g conj e) - |e|^2 b|^2 -
    l^2 |e|^4`` (a quartic in z; equals ``|e|^2 Q`` modulo the Study quadric, which the tests check)."""
    import sympy as sp

    z, a, b, l = symbols()
    e, g = z[:4], z[4:]
    ee = sum(x * x for x in e)
    conj_e = (e[0], -e[1], -e[2], -e[3])
    ra = _qmul(_qmul(e, (0,) + a), conj_e)[1:]          # Rhat(e) a
    t2 = _qmul(g, conj_e)[1:]                            # vec(g conj e) = |e|^2 p / 2
    d = [ra[k] + 2 * t2[k] - ee * b[k] for k in range(3)]  # |e|^2 d
    return sp.expand(sum(x * x for x in d) - l ** 2 * ee ** 2)


@lru_cache(maxsize=None)
def _coefficients():
    """Monomial exponents (36, 7) in pi = (a, b, l^2) and coefficient matrices (36, 8, 8) of A(pi)."""
    import sympy as sp

    _, a, b, l = symbols()
    lam = sp.Symbol("lambda")
    A = leg_quadric_matrix().subs(l ** 2, lam)
    gens = a + b + (lam,)
    exps = [(0,) * 7]
    exps += [tuple(int(i == k) for i in range(7)) for k in range(7)]
    exps += [tuple(int(i == j) + int(i == k) for i in range(7)) for j in range(7) for k in range(j, 7)]
    index = {m: n for n, m in enumerate(exps)}
    M = np.zeros((len(exps), 8, 8))
    for r in range(8):
        for c in range(8):
            for mono, coeff in sp.Poly(A[r, c], *gens).terms():
                M[index[mono], r, c] = float(coeff)
    E = np.array(exps, dtype=float)
    M.flags.writeable = False
    return E, M


def quadric_matrices(a, b, lam):
    """Numeric ``A_i`` for leg parameters ``a`` (..., 3), ``b`` (..., 3), ``lam = l^2`` (...): shape (..., 8, 8).

    Complex input is allowed (the homotopy needs complex parameters).
    """
    E, M = _coefficients()
    pi = np.concatenate([np.asarray(a), np.asarray(b), np.asarray(lam)[..., None]], axis=-1)
    mono = np.prod(pi[..., None, :] ** E, axis=-1)          # (..., 36)
    return np.tensordot(mono, M, axes=(-1, 0))


_STUDY = np.zeros((8, 8))
_STUDY[:4, 4:] = _STUDY[4:, :4] = 0.5 * np.eye(4)


# ---------------------------------------------------------------------------------------------------------
# numeric systems

def _system(A, chart):
    """F(z) = (z^T A_k z for the 7 quadrics, chart . z - 1) and its Jacobian, batched; A (7, 8, 8)."""

    def F(z):
        return _quadrics_and_chart(np.einsum("kij,nj->nki", A, z), z, chart)

    return F


def _quadrics_and_chart(Az, z, chart):
    """Values z^T A_k z and chart . z - 1 and their Jacobian from the products A_k z, shape (n, 7, 8)."""
    vals = np.empty((len(z), 8), dtype=complex)
    vals[:, :7] = np.einsum("nki,ni->nk", Az, z)
    vals[:, 7] = z @ chart - 1.0
    J = np.empty((len(z), 8, 8), dtype=complex)
    J[:, :7] = 2.0 * Az
    J[:, 7] = chart
    return vals, J


def _total_degree_start(z):
    """G_k = z_k^2 - z_8^2 (k = 1..7) and the chart row (filled by the caller's shared chart equation)."""
    vals = np.zeros(z.shape, dtype=complex)
    vals[:, :7] = z[:, :7] ** 2 - z[:, 7:8] ** 2
    J = np.zeros(z.shape + (8,), dtype=complex)
    k = np.arange(7)
    J[:, k, k] = 2.0 * z[:, :7]
    J[:, :7, 7] = -2.0 * z[:, 7:8]
    return vals, J


def _parameter_homotopy(P_target, P_start, chart):
    """H(z, t) = F(z; pi(t)), pi(t) = (1 - t) P_target + t P_start, with A(pi(t)) = A0 + t A1 + t^2 A2 exactly."""
    def A_at(t):
        P = (1.0 - t) * P_target + t * P_start
        return quadric_matrices(P[:, :3], P[:, 3:6], P[:, 6])

    A_0, A_h, A_1 = A_at(0.0), A_at(0.5), A_at(1.0)
    C0 = np.concatenate([A_0, _STUDY[None]])
    C1 = np.concatenate([4 * A_h - 3 * A_0 - A_1, np.zeros((1, 8, 8))])
    C2 = np.concatenate([2 * A_1 - 4 * A_h + 2 * A_0, np.zeros((1, 8, 8))])

    def H(z, t):
        tt = t[:, None, None, None]
        A = C0 + tt * C1 + tt * tt * C2                       # (n, 7, 8, 8)
        dA = C1 + 2.0 * tt * C2
        vals, J = _quadrics_and_chart(np.einsum("nkij,nj->nki", A, z), z, chart)
        Ht = np.zeros((len(z), 8), dtype=complex)
        Ht[:, :7] = np.einsum("nkij,ni,nj->nk", dA, z, z)
        return vals, J, Ht

    return H


def _classify(z, cond, paths):
    """Endpoint classes of polished endpoints ``z`` with Jacobian condition numbers ``cond``.

    'pose': nonsingular (cond < COND_SINGULAR); 'diverged': ``|z|`` grew beyond the tracker's ``max_norm`` (in a
    random chart this has probability zero); 'excess': singular with ``|e| / |z| < EXCESS_TOL`` (the excess
    component ``e = 0`` is positive-dimensional, so its points are singular, and a path heading there stalls
    once its Jacobian is too ill-conditioned for the corrector, typically at t ~ 1e-4); 'singular': singular
    with ``e != 0`` (a multiple pose); 'failed': the path stalled before ``t = NEAR_END``.

    Why ``e`` small means "no real pose": the lengths are scaled so that every ``|a_i|``, ``|b_i|``, ``l_i`` is at
    most 1, so a real pose has ``|p| <= 3`` and, since ``|g| = |p| |e| / 2``, ``|e| / |z| >= 1 / sqrt(1 + 9/4) =
    0.55`` (:data:`REAL_E_BOUND`). A path ending at such a pose
    cannot be at ``|e| / |z| < 0.01`` for some ``t < 0.01``, unless it moves by ~0.5 over that last stretch.
    """
    ok = (paths.status == CONVERGED) | (np.abs(paths.t) < NEAR_END)
    e_rel = np.linalg.norm(z[:, :4], axis=1) / np.linalg.norm(z, axis=1)
    cls = np.where(~ok, "failed", np.where(cond < COND_SINGULAR, "pose",
                                           np.where(e_rel < EXCESS_TOL, "excess", "singular")))
    cls[paths.status == DIVERGED] = "diverged"
    return cls.astype(object), e_rel


def _distinct(z, tol):
    """Indices of the projectively distinct rows of z (each row scaled by its largest e-component).

    ``tol`` (per row) is the relative max-abs distance within which two rows are one point; a pair uses the
    larger of its two tolerances.
    """
    w = z / z[np.arange(len(z)), np.argmax(np.abs(z[:, :4]), axis=1)][:, None]
    tol = np.broadcast_to(np.asarray(tol, dtype=float), (len(z),))
    keep = []
    for k in range(len(w)):
        if keep:
            d = np.max(np.abs(w[keep] - w[k]), axis=1) / max(1.0, float(np.max(np.abs(w[k]))))
            if np.any(d <= np.maximum(tol[keep], tol[k])):
                continue
        keep.append(k)
    return np.array(keep, dtype=int)


@dataclass
class GenericStart:
    """A generic complex instance and its poses: the start of every parameter homotopy.

    Attributes
    ----------
    parameters : ndarray (6, 7), complex
        Leg parameters ``(a_i, b_i, l_i^2)`` of the instance.
    chart : ndarray (8,), complex
        The linear chart ``chart . z = 1``.
    solutions : ndarray (40, 8), complex
        Its distinct finite nonsingular poses (Study parameters on the chart).
    paths : PathResult
        The 128 total-degree paths.
    classes : dict
        Endpoint classes of the 128 paths: 'pose', 'excess', 'singular', 'diverged', 'failed', and the number
        of 'distinct poses'.
    seed, gamma, seconds
    """

    parameters: np.ndarray
    chart: np.ndarray
    solutions: np.ndarray
    paths: PathResult = field(repr=False)
    classes: dict
    seed: int
    gamma: complex
    seconds: float


@lru_cache(maxsize=4)
def generic_start(seed=GENERIC_SEED):
    """Solve the generic complex instance of ``seed`` by the total-degree homotopy (cached per process).

    Raises
    ------
    HomotopyError
        If the count of distinct nonsingular poses is not :data:`GENERIC_ROOT_COUNT` (40) -- the completeness
        check of the start system.
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)

    def cnormal(*shape):
        return (rng.normal(size=shape) + 1j * rng.normal(size=shape)) / np.sqrt(2.0)

    P = np.concatenate([cnormal(6, 3), cnormal(6, 3), 1.0 + cnormal(6, 1)], axis=1)
    chart = cnormal(8)
    gamma = np.exp(2j * np.pi * rng.uniform())
    A = np.concatenate([quadric_matrices(P[:, :3], P[:, 3:6], P[:, 6]), _STUDY[None]])
    F = _system(A, chart)
    signs = np.array(np.meshgrid(*[[1.0, -1.0]] * 7, indexing="ij")).reshape(7, -1).T
    W = np.concatenate([signs, np.ones((len(signs), 1))], axis=1).astype(complex)
    starts = W / (W @ chart)[:, None]

    def G(z):
        vals, J = _total_degree_start(z)
        vals[:, 7] = z @ chart - 1.0
        J[:, 7] = chart
        return vals, J

    paths = track(straight_line(F, G, gamma), starts, t_start=1.0, t_end=0.0)
    z, _, cond = newton_polish(F, paths.z)
    cls, _ = _classify(z, cond, paths)
    poses = np.flatnonzero(cls == "pose")
    sols = z[poses[_distinct(z[poses], MERGE_TOL)]]
    classes = {k: int(np.sum(cls == k)) for k in ("pose", "excess", "singular", "diverged", "failed")}
    classes["distinct poses"] = len(sols)
    if len(sols) != GENERIC_ROOT_COUNT:
        raise HomotopyError(f"generic instance (seed {seed}): {len(sols)} distinct nonsingular poses, expected "
                            f"{GENERIC_ROOT_COUNT}; endpoint classes {classes}; {paths.summary()}", result=paths)
    return GenericStart(P, chart, sols, paths, classes, int(seed), complex(gamma), time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------------------
# poses

def study_to_pose(z):
    """Position ``p`` (..., 3) and rotation ``R`` (..., 3, 3) of real Study parameters ``z`` (..., 8).

    ``R = Rhat(e) / |e|^2`` and ``p = 2 vec(g conj e) / |e|^2``; ``z`` must satisfy ``e . g = 0`` (not checked).
    """
    z = np.asarray(z, dtype=float)
    e, g = z[..., :4], z[..., 4:]
    ee = np.sum(e * e, axis=-1)
    e0, e1, e2, e3 = np.moveaxis(e, -1, 0)
    R = np.stack([np.stack([e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)], -1),
                  np.stack([2 * (e1 * e2 + e0 * e3), e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3, 2 * (e2 * e3 - e0 * e1)], -1),
                  np.stack([2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3], -1)],
                 -2) / ee[..., None, None]
    conj = e * np.array([1.0, -1.0, -1.0, -1.0])
    p = 2.0 * np.stack(_qmul(np.moveaxis(g, -1, 0), np.moveaxis(conj, -1, 0))[1:], -1) / ee[..., None]
    return p, R


def pose_to_study(x):
    """Study parameters (..., 8) of poses ``x = (p, c)`` (..., 6): ``e = (1, c)``, ``g = p e / 2``."""
    x = np.asarray(x, dtype=float)
    e = np.concatenate([np.ones(x.shape[:-1] + (1,)), x[..., 3:]], axis=-1)
    P = np.concatenate([np.zeros(x.shape[:-1] + (1,)), x[..., :3]], axis=-1)
    g = 0.5 * np.stack(_qmul(np.moveaxis(P, -1, 0), np.moveaxis(e, -1, 0)), -1)
    return np.concatenate([e, g], axis=-1)


def leg_lengths(params, p, R):
    """Leg lengths ``|p + R a_i - b_i|`` (..., 6) of positions ``p`` (..., 3) and rotation matrices ``R``."""
    d = np.asarray(p)[..., None, :] + params.platform_points @ np.swapaxes(R, -1, -2) - params.base_points
    return np.linalg.norm(d, axis=-1)


def _refine(params, legs, p, R, iterations=12):
    """Real Newton on the six leg equations in local coordinates (dp, delta), R <- cayley(delta) R.

    Returns (p, R, max|l - legs|, condition number of the leg Jacobian).
    """
    p, R = np.array(p, dtype=float), np.array(R, dtype=float)
    cond = np.inf
    for _ in range(iterations + 1):
        r = params.platform_points @ R.T                      # R a_i, (6, 3)
        d = p + r - params.base_points
        l = np.linalg.norm(d, axis=1)
        res = l - legs
        u = d / l[:, None]
        J = np.concatenate([u, 2.0 * np.cross(r, u)], axis=1)
        cond = float(np.linalg.cond(J))
        if np.max(np.abs(res)) <= 1e-14 * max(1.0, float(np.max(legs))) or not np.isfinite(cond):
            break
        try:
            step = np.linalg.solve(J, -res)
        except np.linalg.LinAlgError:
            break
        p = p + step[:3]
        R = cayley(step[3:]) @ R
    U, _, Vt = np.linalg.svd(R)                               # back onto SO(3) against drift
    R = U @ Vt
    res = float(np.max(np.abs(leg_lengths(params, p, R) - legs)))
    return p, R, res, cond


# ---------------------------------------------------------------------------------------------------------
# the forward kinematics

@dataclass
class FKResult:
    """All real forward-kinematics solutions for one set of leg lengths.

    Attributes
    ----------
    poses : ndarray (k, 6)
        Real poses ``(x, y, z, c1, c2, c3)`` (m, Cayley parameters) of the solutions that Cayley parameters can
        represent, sorted by decreasing ``z``, then ``x``, ``y``.
    positions, rotations : ndarray (n, 3), (n, 3, 3)
        Every real solution (the ``k`` of ``poses`` first, in the same order, then the half turns).
    representable : ndarray (n,), bool
        False for a (numerical) half turn, which has no Cayley parameters and no row in ``poses``.
    residuals : ndarray (n,)
        Loop closure ``max_i |l_i(x) - l_i|`` of each real solution (m), by the closed-form IK.
    leg_cond : ndarray (n,)
        Condition number of the leg Jacobian at each real solution (large: near a singularity).
    n_paths : int
        Paths of the parameter homotopy (40).
    n_start_paths : int
        Paths of the generic total-degree homotopy (128).
    n_complex : int
        Distinct finite complex solutions at the target (poses with ``e != 0``, real ones included).
    n_real : int
        Distinct real solutions (``len(positions)``).
    n_nonsingular, n_singular, n_excess, n_diverged, n_failed : int
        Endpoints of the 40 paths that are finite and nonsingular, finite but singular, on the excess component
        ``e = 0`` (poses gone to infinity at this target), paths whose Study parameters diverged in the chart
        (probability zero) and paths that could not be tracked.
    n_duplicates : int
        Real endpoints merged into another one (several paths ending at one solution).
    max_residual : float
        Largest entry of ``residuals`` (m); 0 if there is no real solution.
    complex_solutions : ndarray (n_complex, 8), complex
        The finite complex solutions (Study parameters, each scaled by its largest ``e`` component).
    paths : PathResult
        Statistics of the parameter homotopy.
    seconds : dict
        ``generic`` (the generic solve; ~0 when cached in this process), ``track``, ``refine``, ``total`` (s).
    """

    poses: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    representable: np.ndarray
    residuals: np.ndarray
    leg_cond: np.ndarray
    n_paths: int
    n_start_paths: int
    n_complex: int
    n_real: int
    n_nonsingular: int
    n_singular: int
    n_excess: int
    n_diverged: int
    n_failed: int
    n_duplicates: int
    max_residual: float
    complex_solutions: np.ndarray = field(repr=False)
    paths: PathResult = field(repr=False)
    seconds: dict
    bound: int = GENERIC_ROOT_COUNT

    @property
    def complete(self):
        """True when every one of the 40 paths was tracked to its end (the completeness argument holds)."""
        return self.n_failed == 0 and self.n_diverged == 0

    def summary(self):
        """One line: counts against the bound, residual and time."""
        half = int(np.sum(~self.representable))
        return (f"{self.n_real} real of {self.n_complex} finite complex solutions (bound {self.bound}; "
                f"{self.n_paths} paths: {self.n_nonsingular} nonsingular, {self.n_singular} singular, "
                f"{self.n_excess} to infinity, {self.n_diverged} diverged, {self.n_failed} failed"
                f"{f'; {half} half turns' if half else ''}); max loop closure {self.max_residual:.1e} m; "
                f"{self.seconds['total']:.3f} s")


def _check_legs(params, legs):
    try:
        L = np.asarray(legs, dtype=float)
    except (TypeError, ValueError) as exc:
        raise KinematicsError(f"legs must be a real array of shape (6,), got {legs!r}") from exc
    if L.shape != (6,):
        raise KinematicsError(f"legs must have shape (6,), got {L.shape}")
    bad = ~np.isfinite(L)
    if bad.any():
        i = int(np.argmax(bad))
        raise KinematicsError(f"leg {i + 1} length must be finite, got {L[i]!r}")
    if (L <= 0).any():
        i = int(np.argmax(L <= 0))
        raise KinematicsError(f"leg {i + 1} length must be > 0 m, got {L[i]:.6g} m")
    if params.stroke is not None:
        lo, hi = params.stroke
        out = (L < lo) | (L > hi)
        if out.any():
            i = int(np.argmax(out))
            raise KinematicsError(f"leg {i + 1} length {L[i]:.9g} m is outside the stroke [{lo:g}, {hi:g}] m")
    return L


def _merge_dist(cond, merge_tol):
    """Merge distance of a real solution whose leg Jacobian has condition number ``cond``."""
    return merge_tol if cond < COND_SINGULAR else SINGULAR_MERGE_TOL


def _ik_residual(params, poses, legs):
    """max |l(x) - l| per pose by the closed-form IK (falls back to the direct formula if the IK refuses)."""
    from .kinematics import ik

    out = np.empty(len(poses))
    for k, x in enumerate(poses):
        try:
            out[k] = np.max(np.abs(ik(params, x)[0] - legs))
        except KinematicsError:          # U-joint gimbal singularity: l is still defined
            out[k] = np.max(np.abs(leg_lengths(params, x[:3], cayley(x[3:])) - legs))
    return out


def forward_kinematics(params, legs, *, seed=GENERIC_SEED, real_tol=REAL_TOL, accept_tol=ACCEPT_TOL,
                       merge_tol=MERGE_TOL):
    """All real poses of the SRSPM with leg lengths ``legs``, by a coefficient-parameter homotopy.

    Parameters
    ----------
    params : SRSPMParameters
        Any geometry (base and platform points need not be planar).
    legs : array_like (6,)
        Leg lengths (m), positive and finite (and within ``params.stroke`` when set).
    seed : int
        Seed of the generic start instance (:func:`generic_start`, cached per process).
    real_tol : float
        An endpoint is taken as real when the imaginary parts of its scaled Study parameters are below
        ``real_tol`` times their size; the real Newton refinement then decides.
    accept_tol : float
        Loop-closure tolerance (m) a refined real solution must meet.
    merge_tol : float
        Real solutions closer than this (max-abs over ``p`` and ``R``) are merged; at a singular configuration
        (leg-Jacobian condition number above 1e8) the distance is ``SINGULAR_MERGE_TOL`` (1e-5) instead,
        since a multiple root is determined to about the square root of the rounding error only.

    Returns
    -------
    FKResult

    Raises
    ------
    KinematicsError
        Bad leg lengths (names the leg and the cause).
    HomotopyError
        If the generic start instance does not have 40 solutions (never for the default seed).

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> from pmdyn.mechanisms.srspm.kinematics import ik
    >>> P = SRSPMParameters.thesis()
    >>> x = np.array([0.02, -0.01, 1.1, 0.01, 0.0, 0.02])
    >>> # a few seconds, so not run here (tests/test_srspm_fk.py runs it)
    >>> found = forward_kinematics(P, ik(P, x)[0])                   # doctest: +SKIP
    >>> bool(np.min(np.abs(found.poses - x).max(axis=1)) < 1e-9)     # doctest: +SKIP
    True
    """
    from .parameters import SRSPMParameters

    if not isinstance(params, SRSPMParameters):
        raise KinematicsError(f"params must be SRSPMParameters, got {type(params).__name__}")
    L = _check_legs(params, legs)
    t_all = time.perf_counter()
    start = generic_start(seed)
    t_generic = time.perf_counter() - t_all               # ~0 when cached

    t0 = time.perf_counter()
    # lengths in units of the largest |a_i|, |b_i| or l_i: every real pose then has |p| = |b_i + d_i - R a_i| <= 3
    scale = float(max(np.linalg.norm(params.platform_points, axis=1).max(),
                      np.linalg.norm(params.base_points, axis=1).max(), L.max()))
    P_target = np.concatenate([params.platform_points / scale, params.base_points / scale,
                               (L / scale)[:, None] ** 2], axis=1).astype(complex)
    H = _parameter_homotopy(P_target, start.parameters, start.chart)
    paths = track(H, start.solutions, t_start=1.0, t_end=0.0)
    bad = ~paths.converged & (np.abs(paths.t) >= NEAR_END)
    if bad.any():                                        # retry paths that stalled early, with small steps
        again = track(H, start.solutions[bad], t_start=1.0, t_end=0.0, h_init=1e-3, h_max=0.01, max_steps=20000)
        for name in ("z", "t", "status", "residual", "cond"):
            getattr(paths, name)[bad] = getattr(again, name)
        for name in ("steps", "rejected", "newton"):
            getattr(paths, name)[bad] += getattr(again, name)
        paths.seconds += again.seconds
    A = np.concatenate([quadric_matrices(P_target[:, :3], P_target[:, 3:6], P_target[:, 6]), _STUDY[None]])
    F = _system(A, start.chart)
    # Endpoints of paths that stopped just short of t = 0 (singular endpoints) are polished too.
    z, _, cond = newton_polish(F, paths.z)
    cls, _ = _classify(z, cond, paths)
    finite = np.flatnonzero((cls == "pose") | (cls == "singular"))
    # a multiple root is determined only to about sqrt(eps): singular endpoints merge within SINGULAR_MERGE_TOL
    tol = np.where(cls[finite] == "singular", SINGULAR_MERGE_TOL, merge_tol)
    distinct = finite[_distinct(z[finite], tol)] if finite.size else finite
    t_track = time.perf_counter() - t0

    t0 = time.perf_counter()
    W = z[distinct] / z[distinct, np.argmax(np.abs(z[distinct, :4]), axis=1)][:, None]
    real = np.flatnonzero(np.max(np.abs(W.imag), axis=1) <= real_tol * np.max(np.abs(W), axis=1))
    found = []
    n_dup = 0
    for k in real:
        p, R = study_to_pose(W[k].real)
        p, R, res, jc = _refine(params, L, p * scale, R)
        if not res <= accept_tol:
            continue
        if any(max(np.max(np.abs(p - q)), np.max(np.abs(R - S))) < max(_merge_dist(jc, merge_tol),
                                                                          _merge_dist(jq, merge_tol))
               for q, S, _, jq in found):
            n_dup += 1
            continue
        found.append((p, R, res, jc))
    # Duplicates among the complex endpoints (two paths at one singular solution) were merged by _distinct.
    n_dup += int(finite.size - distinct.size)
    pos = np.array([f[0] for f in found]).reshape(-1, 3)
    rot = np.array([f[1] for f in found]).reshape(-1, 3, 3)
    jcond = np.array([f[3] for f in found])
    rep = 1.0 + np.trace(rot, axis1=1, axis2=2) > HALF_TURN_MARGIN
    c = np.zeros((len(pos), 3))
    if rep.any():
        c[rep] = cayley_inverse(rot[rep])
    X = np.concatenate([pos, c], axis=1)
    order = np.lexsort((X[:, 1].round(9), X[:, 0].round(9), -X[:, 2].round(9), ~rep))
    pos, rot, rep, X, jcond = pos[order], rot[order], rep[order], X[order], jcond[order]
    residuals = np.array([f[2] for f in found])[order] if found else np.zeros(0)
    if rep.any():           # the accepted loop closure, measured with the closed-form IK in Cayley coordinates
        residuals[rep] = np.maximum(residuals[rep], _ik_residual(params, X[rep], L))
    t_refine = time.perf_counter() - t0

    return FKResult(
        poses=X[rep], positions=pos, rotations=rot, representable=rep, residuals=residuals, leg_cond=jcond,
        n_paths=len(start.solutions), n_start_paths=len(start.paths.status), n_complex=int(distinct.size),
        n_real=len(pos), n_nonsingular=int(np.sum(cls == "pose")), n_singular=int(np.sum(cls == "singular")),
        n_excess=int(np.sum(cls == "excess")), n_diverged=int(np.sum(cls == "diverged")),
        n_failed=int(np.sum(cls == "failed")), n_duplicates=n_dup,
        max_residual=float(residuals.max(initial=0.0)), complex_solutions=W if distinct.size else np.zeros((0, 8)),
        paths=paths, seconds={"generic": t_generic, "track": t_track, "refine": t_refine,
                              "total": time.perf_counter() - t_all})
