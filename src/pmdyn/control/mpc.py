"""Model-predictive control on the ECS->task model with leg-force limits as hard constraints (thesis §8.2).

The problem solved at every control step (time t, measured state (x, xd)), a condensed linear MPC:

* **Prediction model.** The task accelerations ``v_i`` (vectors of the task dimension n) are the decision
  variables, each held over one prediction interval ``delta`` (default 5 ms) of a horizon of ``N`` intervals
  (default 10: 50 ms). The pose is
  then an exact double integrator, ``x_{i+1} = x_i + delta xd_i + delta^2/2 v_i``, ``xd_{i+1} = xd_i + delta v_i``:
  the nonlinearity of the mechanism sits entirely in the inputs that produce ``v``.
* **Inputs.** The ECS->task model gives the inputs affinely in the acceleration, ``u = G v + g`` with
  ``G = A^-T M_x`` and ``g = A^-T h_x`` (:func:`~pmdyn.control.operational.input_map`, exact at the measured
  state). They are frozen over the horizon at the measured state (a linearisation refreshed at every step).
* **Constraints.** ``-F <= G v_i + g <= F`` for every leg and interval: hard limits on the leg forces. The first
  one is exact, so the applied forces respect the limits to the solver's tolerance.
* **Cost.** ``sum_i q_p |x_i - x_r(t_i)|^2 + q_v |xd_i - xd_r(t_i)|^2 + r |v_i - xdd_r(t_i)|^2`` plus the
  discrete Riccati terminal cost, with ``q_p / r = Kp^2`` and ``q_v / r = Kv^2 - 2 Kp``: the weights of the
  infinite-horizon LQR whose continuous-time gains are the computed-torque ``Kp, Kv`` ("same gains"). The
  reference is previewed over the horizon (``t_i = t + i delta``), so the corners of a square are seen coming.

The QP (n N variables, m N constraints for m inputs) is solved by OSQP, warm-started from the previous step;
its Hessian is constant, the constraint matrix (``kron(I_N, G)``), the linear term and the bounds are updated per step.

Example
-------
>>> from pmdyn.control import ModelPredictive, rectangle
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> ctl = ModelPredictive(ExtendedTask(), rectangle(0.5), force_limit=5000.0)
>>> x, xd, _ = ctl.trajectory(0.0)
>>> bool(abs(ctl.forces(0.0, x, xd)).max() <= 5000.0)
True
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from .. import validation as check
from ..errors import ParameterError, SimulationError
from .operational import input_map
from .tracking import KP, KV, ComputedTorque

__all__ = ["ModelPredictive", "HORIZON", "DELTA"]

HORIZON = 10        # prediction intervals
DELTA = 0.005       # s, one prediction interval


class ModelPredictive(ComputedTorque):
    """Condensed linear MPC with OSQP (see the module docstring).

    Parameters
    ----------
    task : TaskSpace
        The controller's model.
    trajectory : ReferenceTrajectory
    force_limit : float
        Symmetric input limit (N), a hard constraint on every input and interval.
    horizon : int
        Number of prediction intervals N.
    delta : float
        Prediction interval (s).
    kp, kv : float
        The gains whose LQR weights the cost uses.
    eps : float
        OSQP's absolute tolerance (forces in N or N m).
    eps_rel : float
        OSQP's relative tolerance. OSQP accepts a primal residual of ``eps + eps_rel |A v|``, so the relative
        tolerance bounds how far the solver's forces may exceed the limits: 1e-8 keeps that far inside the
        1e-6 relative check (with 1e-5 the 6-RSS's torques exceeded it by 3e-6).
    **settings
        Further OSQP settings (e.g. ``scaling=0``).

    Attributes
    ----------
    solve_times : list of float
        OSQP's solve time per call (s).
    violations : list of float
        Per call, ``max(|u| - F, 0) / F`` of the solver's forces before they are clipped to the limits.

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.control import ModelPredictive, rectangle
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> ref = rectangle(2.0)
    >>> mpc = ModelPredictive(ExtendedTask(), ref, force_limit=3000.0)
    >>> x, xd, _ = ref(0.0)
    >>> u = mpc.forces(0.0, x, xd)
    >>> u.shape, bool(np.abs(u).max() <= 3000.0 * (1 + 1e-6))
    ((6,), True)
    """

    def __init__(self, task, trajectory, force_limit, horizon=HORIZON, delta=DELTA, kp=KP, kv=KV, eps=1e-5,
                 eps_rel=1e-8, max_iter=4000, **settings):
        super().__init__(task, trajectory, kp, kv)
        import osqp
        self.force_limit = check.number(force_limit, "force_limit", low=0.0, low_open=True, unit="N")
        self.horizon = N = check.count(horizon, "horizon", minimum=1)
        self.delta = d = check.number(delta, "delta", low=0.0, low_open=True, unit="s")
        n = task.n_indep
        m = task.n_inputs
        if m != n:
            raise ParameterError(f"MPC needs as many inputs as task coordinates, got {m} and {n}")
        self.n = n
        qp, qv, r = kp ** 2, kv ** 2 - 2 * kp, 1.0
        if qv < 0:
            raise ParameterError(f"kv^2 must be at least 2 kp for the LQR weights, got kp = {kp}, kv = {kv}")
        Phi = np.array([[1.0, d], [0.0, 1.0]])
        Gam = np.array([[d * d / 2], [d]])
        Q = np.diag([qp, qv]) * d
        R = np.array([[r * d]])
        Pn = sla.solve_discrete_are(Phi, Gam, Q, R)
        # condensed one-coordinate prediction: s_i = Phi^i s0 + sum_k Phi^(i-1-k) Gam v_k, i = 1..N
        Sx = np.zeros((2 * N, 2))
        Su = np.zeros((2 * N, N))
        P = np.eye(2)
        for i in range(N):
            P = Phi @ P
            Sx[2 * i:2 * i + 2] = P
            for k in range(i + 1):
                Su[2 * i:2 * i + 2, k:k + 1] = np.linalg.matrix_power(Phi, i - k) @ Gam
        Qbar = sla.block_diag(*([Q] * (N - 1) + [Q + Pn]))
        H1 = Su.T @ Qbar @ Su + r * d * np.eye(N)           # (N, N), the same for every coordinate
        self._Sx, self._Su, self._Qbar, self._r = Sx, Su, Qbar, r * d
        self._L = Su.T @ Qbar                               # (N, 2N)
        # variables ordered v = [v_0 (n), v_1 (n), ...]: Hessian kron(H1, I_n), constraints kron(I_N, G)
        Pfull = sps.triu(sps.csc_matrix(np.kron(H1, np.eye(n)))).tocsc()
        blk = sps.csc_matrix(np.ones((n, n)))
        self._A = sps.kron(sps.identity(N, format="csc"), blk, format="csc")
        self._A.sort_indices()
        # CSC data order of kron(I, G): per block, column-major G
        self._solver = osqp.OSQP()
        self._solver.setup(P=Pfull, q=np.zeros(n * N), A=self._A, l=-np.ones(n * N), u=np.ones(n * N),
                           eps_abs=eps, eps_rel=eps_rel, warm_starting=True, verbose=False,
                           polishing=settings.pop("polishing", False),
                           scaling=settings.pop("scaling", 0),
                           # a fixed interval: OSQP's default (0) derives it from measured timings, which makes
                           # the iterates, and so the results at the solver's tolerance, depend on the machine's load
                           adaptive_rho_interval=settings.pop("adaptive_rho_interval", 25),
                           max_iter=max_iter, check_termination=5, **settings)
        self._cache = {}
        # the linearisation u = G v + g: one compiled call where the model has compiled kernels (n + 1 inverse
        # dynamics in C, the same numbers as input_map's n + 1 Python calls of them), else input_map
        from .compiled import compile_input_map
        imap = compile_input_map(task)
        self._input_map = imap if imap is not None else (lambda x, xdot, t: input_map(task, x, xdot, t))
        self._pos, self._vel, self._acc = (np.empty((N, n)) for _ in range(3))
        self._Xr = np.empty((2 * N, n))
        self._lo, self._hi, self._Ax = np.empty(n * N), np.empty(n * N), np.empty(n * n * N)
        self.solve_times, self.violations, self.iterations = [], [], []

    def _references(self, t):
        """Reference position and velocity at t + i delta (i = 1..N) and acceleration at t + i delta (i = 0..N-1),
        each (N, n); the evaluations are cached by time (0.1 us), since consecutive steps share most of them."""
        N = self.horizon
        pos, vel, acc = self._pos, self._vel, self._acc
        cache = self._cache
        for i in range(N + 1):
            ti = t + i * self.delta
            key = int(ti * 1e7 + 0.5)
            val = cache.get(key)
            if val is None:
                if len(cache) > 40 * (N + 1):
                    cache.clear()
                val = cache[key] = self.trajectory(ti)
            if i < N:
                acc[i] = val[2]
            if i:
                pos[i - 1], vel[i - 1] = val[0], val[1]
        return pos, vel, acc

    def forces_unchecked(self, t, x, xdot):
        N, n, F = self.horizon, self.n, self.force_limit
        G, g = self._input_map(x, xdot, t)
        pos, vel, acc = self._references(t)
        # per coordinate j: q_j = L (Sx s0_j - Xr_j) - r a_r_j
        Xr = self._Xr
        Xr[0::2], Xr[1::2] = pos, vel
        np.subtract(self._Sx[:, :1] * x + self._Sx[:, 1:] * xdot, Xr, out=Xr)
        q = self._L @ Xr - self._r * acc                    # (N, n)
        self._lo.reshape(N, n)[:] = -F - g
        self._hi.reshape(N, n)[:] = F - g
        self._Ax.reshape(N, n * n)[:] = G.T.ravel()          # kron(I_N, G), column-major blocks
        s = self._solver
        s.update(q=q.ravel(), l=self._lo, u=self._hi, Ax=self._Ax)
        res = s.solve(raise_error=False)
        status = res.info.status_val
        if status not in (1, 2):           # solved, solved inaccurate
            raise SimulationError(f"MPC at t = {t:.6g} s: OSQP returned status {res.info.status!r} "
                                  f"(force limit {F:g} N infeasible at this state?)")
        self.solve_times.append(res.info.solve_time + res.info.update_time)
        self.iterations.append(res.info.iter)
        u = G @ res.x[:n] + g
        self.violations.append(max(0.0, float(np.abs(u).max() - F)) / F)
        return np.clip(u, -F, F)

    def reset(self):
        """Forget the timings and the warm start."""
        self.solve_times.clear()
        self.violations.clear()
        self.iterations.clear()
        self._solver.warm_start(x=np.zeros(self.n * self.horizon), y=np.zeros(self.n * self.horizon))
