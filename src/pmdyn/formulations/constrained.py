"""Forward dynamics of a constrained mechanism, in two ways.

* With multipliers (thesis Eqs. 2.4-2.9): M qdd + h + G = Q + J^T lambda together with the
  acceleration-level constraint J qdd + gamma = 0 gives lambda = -A^-1 (gamma + J M^-1 f), A = J M^-1 J^T,
  f = Q - h - G, and qdd = M^-1 (f + J^T lambda).
* Projected onto independent coordinates (thesis Eq. 5.6): with the coordinates split into independent
  ones x and dependent ones y, J_y ydot = -J_x xdot gives qdot = S xdot, S = [I; -J_y^-1 J_x] (rows
  re-ordered to the coordinate order), and qdd = S xdd + c with c = [0; -J_y^-1 gamma] (the derivative term
  dS/dt xdot, obtained from gamma without differentiating S). Then
  (S^T M S) xdd = S^T (Q - h - G - M c).

J_y is often block diagonal (one block per leg of a parallel manipulator); :class:`BlockSolver` finds the
blocks from the sparsity pattern once and solves them as a batch.
"""

from __future__ import annotations

import abc
import math

import numpy as np

from .. import validation as check
from ..errors import SingularityError
from ..numerics import COND_LIMIT, condition_number

_FLOAT = np.dtype(float)


def _check_cond(name, A, Ainv, limit, context=""):
    cond = condition_number(A, Ainv)
    if not np.isfinite(cond) or cond > limit:
        det = float(np.linalg.det(A))
        raise SingularityError(f"{name} is singular{context}: condition number {cond:.3g} > {limit:.1g}, "
                               f"det = {det:.3g}", matrix=name, cond=float(cond), det=det)
    return cond


def _inv(name, A, limit, context=""):
    try:
        Ainv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        raise SingularityError(f"{name} is exactly singular{context}", matrix=name, cond=np.inf,
                               det=0.0) from None
    _check_cond(name, A, Ainv, limit, context)
    return Ainv


def multipliers(M, h, G, J, gamma, Q=None, cond_limit=COND_LIMIT):
    """Constrained forward dynamics with Lagrange multipliers. Returns (qdd, lambda).

    Examples
    --------
    >>> import numpy as np
    >>> # a unit point mass in the plane held on the line y = 0 (J = [0, 1]) under gravity -9.81 e_y
    >>> qdd, lam = multipliers(np.eye(2), np.zeros(2), np.array([0.0, 9.81]), np.array([[0.0, 1.0]]), np.zeros(1))
    >>> qdd.tolist(), lam.round(6).tolist()
    ([0.0, 0.0], [9.81])
    """
    f = -h - G if Q is None else Q - h - G
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise SingularityError("mass matrix M is not positive definite", matrix="M",
                               cond=float(np.linalg.cond(M))) from None

    def Minv(b):
        return np.linalg.solve(L.T, np.linalg.solve(L, b))

    Minv_f = Minv(f)
    if J.shape[0] == 0:
        return Minv_f, np.zeros(0)
    Minv_JT = Minv(J.T)
    A = J @ Minv_JT
    Ainv = _inv("A = J M^-1 J^T", A, cond_limit)
    lam = -Ainv @ (gamma + J @ Minv_f)
    return Minv_f + Minv_JT @ lam, lam


class BlockSolver:
    """Solves J_y z = b for the square dependent-coordinate block J_y of a constraint Jacobian, using its
    block-diagonal structure (found once from the sparsity pattern) when it has one.

    Examples
    --------
    >>> import numpy as np
    >>> # J_y = diag(2, 4) given by its nonzero pattern (rows, cols) over the dependent columns 0 and 1
    >>> solver = BlockSolver(np.array([0, 1]), np.array([0, 1]), 2, np.array([0, 1]))
    >>> solve = solver.inverse(np.diag([2.0, 4.0]))
    >>> solve(np.array([2.0, 4.0])).tolist()
    [1.0, 1.0]
    """

    def __init__(self, rows, cols, n_rows, dep):
        dep = np.asarray(dep)
        col_of = {c: i for i, c in enumerate(dep)}
        parent = list(range(n_rows + len(dep)))      # union-find over constraint rows and dependent columns

        def find(a):
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for r, c in zip(rows, cols):
            if c in col_of:
                ra, rb = find(r), find(n_rows + col_of[c])
                if ra != rb:
                    parent[ra] = rb
        groups = {}
        for r in range(n_rows):
            groups.setdefault(find(r), ([], []))[0].append(r)
        for j in range(len(dep)):
            groups.setdefault(find(n_rows + j), ([], []))[1].append(j)
        blocks = sorted((sorted(r), sorted(c)) for r, c in groups.values())
        sizes = {(len(r), len(c)) for r, c in blocks}
        self.n = len(dep)
        if n_rows != len(dep):
            raise ValueError(f"the dependent block must be square: {n_rows} constraints, {len(dep)} dependent coordinates")
        self.batched = len(sizes) == 1 and all(len(r) == len(c) for r, c in blocks) and len(blocks) > 1
        if self.batched:
            self.block_rows = np.array([r for r, _ in blocks])          # (nb, s)
            self.block_cols = np.array([c for _, c in blocks])          # (nb, s) positions within dep
        self.blocks = blocks

    def inverse(self, Jy, context="", cond_limit=COND_LIMIT, name="J_y"):
        """Returns a function b -> Jy^-1 b (b of shape (n,) or (n, m)), after checking conditioning."""
        if not self.batched:
            Jinv = _inv(name, Jy, cond_limit, context)
            return lambda b: Jinv @ b
        R, C = self.block_rows, self.block_cols
        B = Jy[R[:, :, None], C[:, None, :]]                              # (nb, s, s)
        try:
            Binv = np.linalg.inv(B)
        except np.linalg.LinAlgError:              # which block: the same words as the compiled path's
            dets = np.linalg.det(B)
            worst = int(np.argmin(np.abs(dets)))
            raise SingularityError(f"{name} is singular{context}: block {worst + 1} has condition number inf > "
                                   f"{cond_limit:.1g}, det = {float(dets[worst]):.3g}", matrix=name, cond=np.inf,
                                   det=float(dets[worst])) from None
        conds = condition_number(B, Binv)
        worst = int(np.argmax(conds))
        if not np.isfinite(conds[worst]) or conds[worst] > cond_limit:
            det = float(np.linalg.det(B[worst]))
            raise SingularityError(f"{name} is singular{context}: block {worst + 1} has condition number "
                                   f"{conds[worst]:.3g} > {cond_limit:.1g}, det = {det:.3g}",
                                   matrix=name, cond=float(conds[worst]), det=det)

        def solve(b):
            b = np.asarray(b)
            rhs = b[R]                                                    # (nb, s) or (nb, s, m)
            if rhs.ndim == 2:
                z = np.einsum("bij,bj->bi", Binv, rhs)
            else:
                z = np.einsum("bij,bjm->bim", Binv, rhs)
            out = np.empty_like(b, dtype=float)
            out[C] = z
            return out

        return solve


class Projection:
    """The split of coordinates into independent (``indep``) and dependent ones, with the block solver of
    the dependent part of the constraint Jacobian (whose sparsity pattern is given by ``rows, cols``).

    Examples
    --------
    >>> import numpy as np
    >>> # three coordinates, q_0 independent, one constraint q_1 + q_2 - q_0 = 0 and one q_2 = 0 (J rows)
    >>> proj = Projection(3, [0], np.array([0, 0, 0, 1]), np.array([0, 1, 2, 2]), 2)
    >>> proj.indep.tolist(), proj.dep.tolist()
    ([0], [1, 2])
    """

    def __init__(self, n, indep, rows, cols, n_constraints):
        self.n = n
        self.indep = np.asarray(indep, dtype=np.intp)
        self.dep = np.array([i for i in range(n) if i not in set(self.indep.tolist())], dtype=np.intp)
        if len(self.dep) != n_constraints:
            raise ValueError(f"{n} coordinates, {n_constraints} constraints: need {n - n_constraints} "
                             f"independent coordinates, got {len(self.indep)}")
        self.solver = BlockSolver(rows, cols, n_constraints, self.dep)

    def factor(self, J, context="", cond_limit=COND_LIMIT):
        """Factor the dependent block of J once: returns (S, solve) with qdot = S xdot and
        solve(b) = J_y^-1 b for the acceleration bias."""
        solve = self.solver.inverse(J[:, self.dep], context, cond_limit)
        S = np.zeros((self.n, len(self.indep)))
        S[self.indep, np.arange(len(self.indep))] = 1.0
        S[self.dep] = -solve(J[:, self.indep])
        return S, solve

    def basis(self, J, gamma, context="", cond_limit=COND_LIMIT):
        """(S, c) with qdot = S xdot and qdd = S xdd + c."""
        S, solve = self.factor(J, context, cond_limit)
        return S, self.bias(solve, gamma)

    def bias(self, solve, gamma):
        """c = [0; -J_y^-1 gamma]: the derivative term dS/dt xdot, so that qdd = S xdd + c."""
        c = np.zeros(self.n)
        c[self.dep] = -solve(gamma)
        return c

    def reduce(self, M, h, G, J, gamma, Q=None, context="", cond_limit=COND_LIMIT, factored=None):
        """(M_x, b_x, S, c): the independent-coordinate equations M_x xdd = b_x.

        ``factored`` = the (S, solve) of :meth:`factor` for this J, to avoid factoring it again."""
        S, solve = factored if factored is not None else self.factor(J, context, cond_limit)
        c = self.bias(solve, gamma)
        f = -h - G if Q is None else Q - h - G
        Mx = S.T @ M @ S
        bx = S.T @ (f - M @ c)
        return Mx, bx, S, c


    def inverse(self, M, h, G, J, gamma, xdd, context="", cond_limit=COND_LIMIT, factored=None):
        """Inverse dynamics in the independent coordinates: the generalised forces Q_x = S^T Q that give the
        independent accelerations xdd, Q_x = S^T (M (S xdd + c) + h + G). For the leg lengths of a parallel
        manipulator (S with identity rows on them) these are the actuator forces."""
        S, solve = factored if factored is not None else self.factor(J, context, cond_limit)
        c = self.bias(solve, gamma)
        return S.T @ (M @ (S @ xdd + c) + h + G)


def solve_spd(Mx, bx, context=""):
    """Solve M_x xdd = b_x for a symmetric positive-definite M_x, raising SingularityError otherwise.

    Examples
    --------
    >>> import numpy as np
    >>> xdd = solve_spd(np.array([[2.0, 1.0], [1.0, 4.0]]), np.array([3.0, 5.0]))
    >>> bool(np.allclose(xdd, [1.0, 1.0], rtol=1e-14))
    True
    """
    try:
        L = np.linalg.cholesky(Mx)
    except np.linalg.LinAlgError:
        raise SingularityError(f"reduced mass matrix is not positive definite{context}", matrix="M_x",
                               cond=float(np.linalg.cond(Mx))) from None
    return np.linalg.solve(L.T, np.linalg.solve(L, bx))


def consistency(model, p, q, qd, qdd, terms):
    """The thesis's Sec. 4.2 checks at one state of a model: ``(e1, e2, e3, E)`` = (max|eta|, max|J qd|,
    max|J qdd + gamma|, T + V), with ``terms`` the model's coefficients at (q, qd) (J, gamma).

    The one implementation behind every formulation's ``checks``.
    """
    eta, _ = model.constraints(q, p)
    e1 = np.max(np.abs(eta)) if eta.size else np.float64(0.0)
    e2 = np.max(np.abs(terms.J @ qd)) if eta.size else np.float64(0.0)
    e3 = np.max(np.abs(terms.J @ qdd + terms.gamma)) if eta.size else np.float64(0.0)
    kin, pot = model.energy(q, qd, p)
    return e1, e2, e3, kin + pot


class Formulation(abc.ABC):
    """The interface of every formulation: the public entries with their argument checks
    (:mod:`pmdyn.validation`), the hooks of the compiled driver and an explicit reset.

    A subclass sets ``n_indep`` (the state is ``(x, xdot)``, ``2 n_indep`` numbers) and ``n_inputs`` (the
    number of actuator inputs), both from its mechanism's description, and defines :meth:`initial_state`,
    :meth:`_accelerations` and, if it has a faster one, :meth:`rhs_unchecked`. :meth:`rhs` and
    :meth:`accelerations` check their arguments and results once per call; :meth:`rhs_unchecked` is the
    integrator's right-hand side, which skips them (the integrators check their state and every derivative
    themselves).

    The driver hooks (:meth:`driver_rhs`, :meth:`driver_sampler`, :meth:`driver_sync`) offer a right-hand side
    in C to :mod:`pmdyn.simulation.compiled`; by default there is none. A formulation that warm-starts from its
    last solution (root tracking) says so in :meth:`reset`, which :func:`pmdyn.simulate` calls before it
    evaluates the outputs of a run from its start again.

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.formulations.extended import TaskSpace
    >>> form = TaskSpace("3rpr")                                 # a Formulation
    >>> y0 = form.initial_state([0.05, -0.05, 0.1])
    >>> xdd = form.accelerations(0.0, y0)[0]                     # (t, state, inputs=None)
    >>> bool(np.allclose(form.rhs(0.0, y0)[3:], xdd, rtol=1e-9, atol=1e-9))    # compiled vs numpy path
    True
    """

    #: the number of independent coordinates (the state has twice as many numbers)
    n_indep: int
    #: the number of actuator inputs
    n_inputs: int
    #: the numbers of task and actuated coordinates in a trajectory's outputs (its pose and its legs)
    n_task: int
    n_actuated: int

    def _arguments(self, t, y, forces=None, time_required=False):
        y = check.vector(y, "y", 2 * self.n_indep)
        if t is not None or time_required:
            t = check.number(t, "t", unit="s")
        if forces is not None:
            forces = check.vector(forces, "forces", self.n_inputs)
        return t, y, forces

    @abc.abstractmethod
    def initial_state(self, x0, xdot0=None):
        """The state (independent coordinates and rates) at the task pose x0 and its rate xdot0 (default 0),
        checked; a formulation that tracks a branch starts on that of x0."""

    @abc.abstractmethod
    def _accelerations(self, t, y, forces=None):
        """(independent accelerations, q, qd, qdd, terms) at the state y, unchecked."""

    def reset(self, x0=None):
        """Forget any warm start kept from earlier calls; with a task pose ``x0``, restart it on the branch
        of ``x0`` (as :meth:`initial_state` does). Nothing to forget by default."""

    def driver_rhs(self):
        """(address, context) of a right-hand side in C for :mod:`pmdyn.codegen.driver`, or None (none)."""
        return None

    def driver_sampler(self):
        """(sampler, p, lim) of the per-output samples in C, or None (none)."""
        return None

    def driver_sync(self):
        """Take the C side's warm start back after a run in C (nothing by default)."""

    def accelerations(self, t, y, forces=None):
        """(independent accelerations, q, qd, qdd, terms) at the state y (time t in s, may be None)."""
        t, y, forces = self._arguments(t, y, forces)
        out = self._accelerations_at(t, y, forces)
        check.finite(out[0], "accelerations", t)
        return out

    def _accelerations_at(self, t, y, forces=None):
        return self._accelerations(t, y, forces)

    def rhs(self, t, y):
        """dy/dt = (xdot, xddot) at time t (s) and state y (checked; see :meth:`rhs_unchecked`)."""
        # the fast check of the common call (a float time and a float array of the state's size): the sum of the
        # entries (as Python floats: no floating-point warnings) is non-finite if any entry is NaN or infinite
        # (or if the sum overflows); whatever it does not pass takes the full checks, which word the error (or
        # accept what the fast check was too strict for)
        n = 2 * self.n_indep
        if (isinstance(t, float) and type(y) is np.ndarray and y.dtype is _FLOAT and y.shape == (n,)
                and math.isfinite(t) and math.isfinite(sum(y.tolist()))):
            out = self.rhs_unchecked(t, y)
            if type(out) is np.ndarray and out.shape == (n,) and math.isfinite(sum(out.tolist())):
                return out
            return check.finite(out, "dy/dt", t)
        t, y, _ = self._arguments(t, y, time_required=True)
        return check.finite(self.rhs_unchecked(t, y), "dy/dt", t)

    def rhs_unchecked(self, t, y):
        """:meth:`rhs` without the argument and result checks: the integrator's right-hand side."""
        acc = self._accelerations_at(t, y)[0]
        return np.concatenate([y[len(y) // 2:], acc])

