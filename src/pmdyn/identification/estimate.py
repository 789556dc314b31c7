"""Estimating the inertial parameters from measured motion and inputs.

* :func:`least_squares` -- the base parameters by weighted least squares (after Gautier): an ordinary fit
  first, whose residual gives each actuator's noise level sigma_j, then every row divided by its actuator's
  sigma_j; the covariance of the estimate is (W^T W)^-1 of the weighted regressor W, its square roots on the
  diagonal the standard deviations.
* :func:`consistent` -- a physically consistent set of all standard parameters (cvxpy with Clarabel): every
  body's pseudo-inertia

      J = [[tr(I_o)/2 1 - I_o, m c], [(m c)^T, m]]  >= 0

  (positive semidefinite, after Wensing, Kim and Slotine: a positive mass and inertias that a real mass
  distribution has), fitting the same weighted data, and closest to a prior set in the directions the data
  cannot see (a small weight on the distance to it).
* :func:`parameter_set` -- the estimate written as the model's parameter set (the form ``--params`` reads).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..errors import ParameterError
from .base import Base

__all__ = ["Fit", "least_squares", "cramer_rao", "unexplained", "consistent", "pseudo_inertia", "parameter_set",
           "MIN_ROWS_PER_PARAMETER"]

#: the fewest rows per base parameter a fit accepts
MIN_ROWS_PER_PARAMETER = 3
#: the condition number of the weighted base regressor above which the data are not exciting enough
MAX_CONDITION = 1e8


@dataclass
class Fit:
    """A weighted least-squares estimate of the base parameters: ``beta`` and its standard deviations ``std``,
    the covariance ``cov``, each actuator's noise level ``sigma`` (the input unit), the residual's root mean
    square ``rms`` (per actuator), the condition number ``cond`` of the weighted regressor and the number of
    ``rows``."""

    beta: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    rms: np.ndarray
    cond: float
    rows: int

    @property
    def relative_std(self):
        """std / |beta| (inf where beta is 0)."""
        with np.errstate(divide="ignore"):
            return self.std / np.abs(self.beta)


def _solve(A, b):
    return np.linalg.lstsq(A, b, rcond=None)[0]


def least_squares(Yb, tau) -> Fit:
    """Weighted least squares (module docstring) of tau = Yb beta; ``Yb`` (samples, actuated, base),
    ``tau`` (samples, actuated). Raises ParameterError for too few rows or a rank-deficient (not exciting)
    regressor."""
    Yb, tau = np.asarray(Yb, dtype=float), np.asarray(tau, dtype=float)
    N, na, nb = Yb.shape
    if tau.shape != (N, na):
        raise ParameterError(f"the inputs must have shape {(N, na)} (samples, actuated), got {tau.shape}")
    if N * na < MIN_ROWS_PER_PARAMETER * nb:
        raise ParameterError(f"too few samples: {N} samples x {na} inputs = {N * na} equations for {nb} base "
                             f"parameters (at least {MIN_ROWS_PER_PARAMETER * nb} needed)")
    A, b = Yb.reshape(-1, nb), tau.reshape(-1)
    cond = np.linalg.cond(A / np.maximum(np.linalg.norm(A, axis=0), 1e-300))
    if not np.isfinite(cond) or cond > MAX_CONDITION:
        raise ParameterError(f"the data are not exciting enough: the regressor's condition number (columns "
                             f"scaled to unit norm) is {cond:.3g} > {MAX_CONDITION:.0e}; some base parameters "
                             "have no effect on these motions")
    beta0 = _solve(A, b)
    res = (b - A @ beta0).reshape(N, na)
    dof = max(N - nb / na, 1.0)
    sigma = np.sqrt(np.sum(res ** 2, axis=0) / dof)
    sigma = np.where(sigma > 0, sigma, max(float(sigma.max()), 1e-300))
    Aw = (Yb / sigma[None, :, None]).reshape(-1, nb)
    bw = (tau / sigma[None, :]).reshape(-1)
    beta = _solve(Aw, bw)
    res_w = bw - Aw @ beta
    s2 = float(res_w @ res_w) / max(N * na - nb, 1)       # 1 if the noise levels are right
    cov = s2 * np.linalg.inv(Aw.T @ Aw)
    rms = np.sqrt(np.mean((tau - Yb @ beta) ** 2, axis=0))
    return Fit(beta, np.sqrt(np.diag(cov)), cov, sigma, rms, float(np.linalg.cond(Aw)), N)


def cramer_rao(Yb, sigma):
    """The Cramer-Rao bound of the base parameters: the smallest covariance an unbiased estimate can have from
    inputs tau = Yb beta + noise, the noise independent and Gaussian with standard deviation ``sigma`` per actuator
    (the input unit) and the regressor ``Yb`` (samples, actuated, base) known exactly: (sum_k Y_k^T S^-2 Y_k)^-1
    with S = diag(sigma). Weighted least squares attains it; an estimate from filtered, noisy poses need not.

    Examples
    --------
    >>> Y = np.ones((4, 1, 1))                      # four samples of one input and one parameter
    >>> float(cramer_rao(Y, [2.0])[0, 0])           # sigma^2 / N
    1.0
    """
    Yb = np.asarray(Yb, dtype=float)
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), Yb.shape[1:2])
    A = (Yb / sigma[None, :, None]).reshape(-1, Yb.shape[2])
    return np.linalg.inv(A.T @ A)


def unexplained(W, beta=None):
    """How well base parameters explain a motion without inputs (a free fall: 0 = W beta, so only their ratios
    can be known): the force left over, ||W beta||, as a fraction of the forces the parameters contribute one by
    one, sqrt(sum_j ||W_j beta_j||^2); 0 for parameters that explain the motion exactly, whatever their scale.
    ``W`` (rows, base) is the stacked base regressor. With ``beta`` None: the smallest fraction any parameters
    reach (the direction of least singular value of W with its columns scaled to unit norm) and those parameters.

    Examples
    --------
    >>> W = np.array([[1.0, -1.0], [2.0, -2.0]])          # the motion says: beta_1 = beta_2
    >>> unexplained(W, [1.0, 1.0]), round(float(unexplained(W, [1.0, 0.0])), 6)
    (0.0, 1.0)
    """
    W = np.asarray(W, dtype=float)
    if beta is None:
        norms = np.linalg.norm(W, axis=0)
        norms = np.where(norms > 0, norms, 1.0)
        beta = np.linalg.svd(W / norms)[2][-1] / norms
        return unexplained(W, beta), beta
    beta = np.asarray(beta, dtype=float)
    parts = float(np.sqrt(np.sum((W * beta) ** 2)))
    return float(np.linalg.norm(W @ beta)) / parts if parts > 0 else float("inf")


def pseudo_inertia(pi10):
    """The 4x4 pseudo-inertia matrix of one body's standard parameters (m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz,
    Izz) as a numpy array; positive semidefinite exactly where a mass distribution has them."""
    m, mx, my, mz, xx, xy, xz, yy, yz, zz = pi10
    I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    J = np.zeros((4, 4))
    J[:3, :3] = np.trace(I) / 2 * np.eye(3) - I
    J[:3, 3] = J[3, :3] = (mx, my, mz)
    J[3, 3] = m
    return J


def consistent(Y, tau, sigma, prior, base: Base, groups, structure=None, prior_weight=1e-6, margin=0.0):
    """A physically consistent estimate of every standard parameter (module docstring).

    Parameters
    ----------
    Y : (samples, actuated, parameters) the full regressor; tau : (samples, actuated) the inputs
    sigma : (actuated,) each actuator's noise level (:attr:`Fit.sigma`), the weights
    prior : (parameters,) the prior standard parameters, which the estimate stays closest to where the data
        do not decide
    base : the :class:`~pmdyn.identification.base.Base` of the regressor: the fit is on Y_b beta (its rows
        scaled), the prior's weight on the distance in every parameter
    groups : the regressor's groups (:func:`pmdyn.symbolic.regressor.groups`), ten parameters each
    structure : optional (parameters,) bool: True where a parameter is free; the others are held at the prior
        (parameters the model's parameter set cannot represent, e.g. a first moment off a link's axis)
    prior_weight : the weight of the prior, relative to the data term per row
    margin : the smallest eigenvalue each pseudo-inertia must keep (kg m^2)

    Returns the standard parameters (numpy array). Raises ParameterError if the solver finds no solution.
    """
    import cvxpy as cp
    Y, tau, sigma, prior = (np.asarray(a, dtype=float) for a in (Y, tau, sigma, prior))
    N, na, P = Y.shape
    E = base.matrix()
    Yb = base.columns(Y)
    A = (Yb / sigma[None, :, None]).reshape(-1, base.rank)
    b = (tau / sigma[None, :]).reshape(-1)
    # the data term in the base coordinates, by a QR factor of A (rows x rank -> rank x rank): the same optimum,
    # a small problem
    Q, R = np.linalg.qr(A)
    c = Q.T @ b
    weight = 1.0 / prior_scale(prior)
    pi = cp.Variable(P)
    cost = cp.sum_squares(R @ (E @ pi) - c) + prior_weight * N * na * cp.sum_squares(cp.multiply(weight,
                                                                                                   pi - prior))
    cons = []
    for k, _ in enumerate(groups):
        m, mx, my, mz, xx, xy, xz, yy, yz, zz = (pi[10 * k + j] for j in range(10))
        tr = (xx + yy + zz) / 2
        J = cp.bmat([[tr - xx, -xy, -xz, mx], [-xy, tr - yy, -yz, my], [-xz, -yz, tr - zz, mz],
                     [mx, my, mz, m]])
        cons.append((J + J.T) / 2 >> margin * np.eye(4))
    if structure is not None:
        fixed = np.flatnonzero(~np.asarray(structure, dtype=bool))
        if fixed.size:
            cons.append(pi[fixed] == prior[fixed])
    prob = cp.Problem(cp.Minimize(cost), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise ParameterError(f"the consistent estimate failed: {exc}") from None
    if pi.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise ParameterError(f"the consistent estimate failed: the solver says {prob.status!r}")
    return np.asarray(pi.value, dtype=float)


def prior_scale(prior, floor=1e-3):
    """The scale of each standard parameter's distance to the prior: its own size, or its kind's in the same body
    where it is zero (the largest first moment, the largest diagonal inertia entry), at least ``floor``; so a
    first moment or an inertia entry that the prior has at zero (a planar body's inertia about the axes it never
    turns about) is not held at zero harder than its body's other entries."""
    prior = np.abs(np.asarray(prior, dtype=float)).reshape(-1, 10)
    scale = prior.copy()
    scale[:, 1:4] = np.maximum(scale[:, 1:4], scale[:, 1:4].max(axis=1, keepdims=True))
    scale[:, 4:] = np.maximum(scale[:, 4:], prior[:, [4, 7, 9]].max(axis=1, keepdims=True))
    return np.maximum(scale, floor).reshape(-1)


def representable(groups):
    """(parameters,) bool: True for the standard parameters a parameter set of the description can take: the
    mass, the first moments along the directions its centre-of-mass offsets move it, and the inertia entries
    that are parameters of the description (with those the offsets produce)."""
    out = []
    for g in groups:
        com = sp.Matrix(g.com)
        moments = [bool(com[k].free_symbols) for k in range(3)]
        I = sp.Matrix(g.inertia)
        entries = []
        for r, c in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
            entries.append(bool(I[r, c].free_symbols))
        out += [bool(sp.sympify(g.mass).free_symbols), *moments, *entries]
    return np.array(out, dtype=bool)


def parameter_set(spec, prior_params, pi, groups):
    """The model's parameter set with the inertial parameters of the standard parameters ``pi`` (the
    geometry and everything else from ``prior_params``): per group, the mass, the centre-of-mass offsets that
    best give c = m c / m, and the inertia about the centre of mass (the parallel-axis theorem), written with
    :class:`~pmdyn.formulations.registry.Specification`'s ``inertial``. Raises ParameterError for a model without it
    or a mass that is not positive."""
    if spec.inertial is None:
        raise ParameterError(f"model {spec.name!r} cannot write identified parameters (its specification has no "
                             "'inertial' map)")
    pi = np.asarray(pi, dtype=float)
    values = {}
    for k, g in enumerate(groups):
        m, mc, Io = pi[10 * k], pi[10 * k + 1:10 * k + 4], pi[10 * k + 4:10 * k + 10]
        if not m > 0:
            raise ParameterError(f"{g.name}: the estimated mass {m:.6g} kg is not positive")
        c = mc / m
        com = sp.Matrix(g.com)
        offsets = list(g.offsets)
        if offsets:
            C = np.array(com.jacobian(offsets), dtype=float)          # com is linear in the offsets
            d = np.linalg.lstsq(C, c, rcond=None)[0]
            values.update({s.name: float(v) for s, v in zip(offsets, d)})
            c = C @ d
        else:
            c = np.zeros(3)
        I = np.array([[Io[0], Io[1], Io[2]], [Io[1], Io[3], Io[4]], [Io[2], Io[4], Io[5]]])
        Ic = I - m * (c @ c * np.eye(3) - np.outer(c, c))
        # an estimate on the boundary of the consistent set (a moment the data do not support) leaves a diagonal
        # entry at round-off from zero, either side (-1.8e-10 kg m^2 has been seen): written as a hair above zero
        # (1e-9 of the body's inertia scale), as a parameter set needs a positive moment
        scale = max(float(np.trace(np.abs(I))), float(m * (c @ c)), 1e-300)
        for r in range(3):
            if -1e-6 * scale < Ic[r, r] < 1e-9 * scale:
                Ic[r, r] = 1e-9 * scale
        mass = sp.sympify(g.mass)
        if isinstance(mass, sp.Symbol):
            values[mass.name] = float(m)
        inertia = sp.Matrix(g.inertia)
        for r in range(3):
            for s in range(r, 3):
                e = inertia[r, s]
                if isinstance(e, sp.Symbol):
                    values[e.name] = float(Ic[r, s])
    return spec.inertial(prior_params, values)

