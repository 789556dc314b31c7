"""The base parameters of a mechanism: the combinations of its standard inertial parameters that its inverse
dynamics depends on (after Gautier and Khalil), found numerically.

The regressor stacked over many random states, W = [Y(s_1); ...; Y(s_N)], has the rank of the identifiable
space. QR with column pivoting, W P = Q R, orders the columns so that the first r are independent; with R11 the
leading r x r block and R12 the rest of its rows, the dependent columns are W_d = W_b K, K = R11^-1 R12, and

    Y pi = Y_b (pi_b + K pi_d) = Y_b beta:

the base parameters beta are the independent parameters plus the combinations K of the others that act like
them. Which columns are taken as independent is a choice (:func:`base_of` takes them in the parameters' order,
bodies nearer the platform first); the space they span, and so the identifiable motion, is not. A column that is
zero on every state (a first moment along a link's axis of symmetry that no motion
exposes, an inertia entry of a planar body about an axis it never turns about) has no effect at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import KinematicsError, ParameterError, SingularityError
from .regressor import ActuatorRegressor

__all__ = ["Base", "base_parameters", "random_states"]

#: relative size of a pivot of R below which a column counts as dependent
RANK_TOL = 1e-8


def random_states(reg: ActuatorRegressor, n, seed=0, rate=1.0, acceleration=3.0):
    """``n`` random task states (X, Xd, Xdd) in the model's workspace box (a rotation coordinate whose box has
    no width gets +-0.1), with rates and accelerations normal of scale ``rate`` and ``acceleration`` (units/s,
    units/s^2, times the box's half width); states outside the workspace or at a singularity are drawn again."""
    from ..control.workspace import workspace
    centre, half = workspace(reg.form)
    half = np.where(half > 0, half, 0.1)
    rng = np.random.default_rng(seed)
    X, Xd, Xdd = [], [], []
    tries = 0
    while len(X) < n:
        tries += 1
        if tries > 50 * n + 100:
            raise ParameterError(f"{reg.spec.name}: fewer than {n} valid states in {tries} random draws in the "
                                 "workspace box")
        x = centre + half * rng.uniform(-1, 1, centre.size)
        xd, xdd = rate * half * rng.normal(size=x.size), acceleration * half * rng.normal(size=x.size)
        try:
            reg(x, xd, xdd)
        except (KinematicsError, SingularityError):
            continue
        X.append(x)
        Xd.append(xd)
        Xdd.append(xdd)
    return np.array(X), np.array(Xd), np.array(Xdd)


@dataclass
class Base:
    """The base parameters of a regressor (module docstring).

    ``names`` of all standard parameters; ``independent`` and ``dependent`` their indices (the pivoted order);
    ``K`` (rank x dependent) with beta = pi[independent] + K pi[dependent]; ``unused`` the parameters that no
    state exposes (zero columns)."""

    names: list
    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    unused: list

    @property
    def rank(self):
        """The number of base parameters."""
        return len(self.independent)

    def matrix(self):
        """E (rank x parameters) with beta = E pi."""
        E = np.zeros((self.rank, len(self.names)))
        E[np.arange(self.rank), self.independent] = 1.0
        E[:, self.dependent] = self.K
        return E

    def values(self, pi):
        """beta of a standard parameter vector."""
        return self.matrix() @ np.asarray(pi, dtype=float)

    def columns(self, Y):
        """Y_b: the independent columns of a regressor (... x parameters), the one beta multiplies."""
        return np.asarray(Y)[..., self.independent]

    def expressions(self, digits=6):
        """Each base parameter as text, ``rod.Izz + 0.5 cylinder.Izz``: coefficients that are simple fractions
        (denominator up to 12) exactly, others rounded to ``digits`` significant digits."""
        out = []
        for i, j in enumerate(self.independent):
            terms = [(1.0, self.names[j])]
            terms += [(k, self.names[d]) for k, d in zip(self.K[i], self.dependent) if abs(k) > 1e-10]
            out.append(" ".join(_term(k, name, n == 0, digits) for n, (k, name) in enumerate(terms)))
        return out


def _term(k, name, first, digits):
    from fractions import Fraction
    f = Fraction(k).limit_denominator(12)
    text = str(abs(f)) if abs(float(f) - k) < 1e-9 * max(1.0, abs(k)) else f"{abs(k):.{digits}g}"
    sign = "-" if k < 0 else "+"
    coeff = "" if text == "1" else text + " "
    return (f"-{coeff}{name}" if sign == "-" else f"{coeff}{name}") if first else f"{sign} {coeff}{name}"


def base_parameters(reg: ActuatorRegressor, samples=None, seed=0, tol=RANK_TOL) -> Base:
    """The base parameters of ``reg`` from ``samples`` random states (:func:`random_states`; default five
    times as many rows as parameters) by QR with column pivoting (module docstring).

    Examples
    --------
    >>> from pmdyn.identification.regressor import ActuatorRegressor
    >>> base = base_parameters(ActuatorRegressor("3rpr"))
    >>> base.rank, "cylinder.m" in base.unused           # a cylinder turns about its fixed pivot
    (9, True)
    """
    if samples is None:
        samples = max(10, 5 * reg.n_parameters // max(1, reg.n_actuated))
    W = reg.stack(*random_states(reg, samples, seed)).reshape(-1, reg.n_parameters)
    return base_of(W, reg.names, tol)


def base_of(W, names, tol=RANK_TOL) -> Base:
    """The :class:`Base` of a stacked regressor W (rows x parameters): the rank from QR with column pivoting;
    the independent columns chosen in the parameters' own order (a column is dependent if it lies in the span
    of those before it: QR without pivoting, |R_jj| small), so that a later body's parameter folds into an
    earlier one's, e.g. the rods' masses into the platform's; if round-off makes that choice disagree with the
    rank, the pivoted choice."""
    W = np.asarray(W, dtype=float)
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max() if norms.size and norms.max() > 0 else 1.0
    unused = [names[j] for j in np.flatnonzero(norms <= tol * scale)]
    Ws = W / np.where(norms > tol * scale, norms, 1.0)        # unit columns: the rank test is scale-free
    _, Rp, piv = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    d = np.abs(np.diag(Rp))
    r = int(np.sum(d > tol * d[0])) if d.size and d[0] > 0 else 0
    _, R = np.linalg.qr(Ws)
    independent = np.flatnonzero(np.abs(np.diag(R)) > tol ** 0.5 * max(1.0, float(d[0]) if d.size else 1.0))
    independent = independent[norms[independent] > tol * scale]
    if len(independent) != r:
        independent = np.sort(piv[:r])
    dependent = np.array([j for j in range(W.shape[1]) if j not in set(independent.tolist())], dtype=np.intp)
    Wb = W[:, independent]
    K = np.linalg.lstsq(Wb, W[:, dependent], rcond=None)[0] if r else np.zeros((0, len(dependent)))
    K[np.abs(K) < 1e-9 * max(1.0, float(np.abs(K).max()) if K.size else 1.0)] = 0.0
    return Base(list(names), independent, dependent, K, unused)
