"""The SRSPM's extended-configuration-space (ECS) dynamics mapped to independent coordinates.

* :class:`ExtendedTask` (thesis Sec. 5.2): state (x, xdot), x the platform pose. The passive coordinates
  come from the closed-form IK at every call, the velocities from qdot = S xdot with
  S = [I; -J_eta,q^-1 J_eta,x] (Eq. 5.6); J_eta,q is block diagonal, one 3x3 block per leg.
* :class:`ExtendedActuator` (thesis Sec. 5.3): state (l, ldot), the leg lengths. The pose and the U-joint
  angles come from Newton-Raphson root tracking on the 18 constraints, warm-started from the last call.

On their numpy path both evaluate the generated kernels (M, h, G, Q, gamma; eta and J_eta) and map to the
independent coordinates with numpy. With a C compiler, ExtendedTask's right-hand side and inverse dynamics run
instead as one generated C function each (:func:`reduced_task_kernel`, :mod:`pmdyn.codegen.reduced`), which the
tests compare with the numpy path.
"""

from __future__ import annotations

import numpy as np

import sympy as sp

from ..codegen.model import Model
from ..codegen.reduced import BLOCK_SINGULAR, FORCE_MAP_SINGULAR, GUARD, NOT_SPD, ReducedKernel, generate_reduced
from ..errors import KinematicsError, ParameterError, SingularityError
from ..kinematics.srspm import ik
from ..kinematics.tracking import newton
from ..mechanisms.srspm import extended_mechanism, inverse_kinematics, parameter_values, stroke_symbols
from ..symbolic.inverse import INVERSE_VERSION, inverse_dynamics_system
from ..mechanisms.srspm_parameters import SRSPMParameters
from .. import validation as check
from .constrained import COND_LIMIT, Formulation, Projection, solve_spd

POSE = slice(0, 6)
PHI = slice(6, 12)
PSI = slice(12, 18)
LEGS = slice(18, 24)

_MODELS = {}
_REDUCED = {}


def extended_model(backend=None) -> Model:
    """The generated ECS model (kernels loaded once per process and backend)."""
    key = backend or "default"
    if key not in _MODELS:
        _MODELS[key] = Model(extended_mechanism(), backend=backend)
    return _MODELS[key]


class _Where:
    """Where an evaluation happens, formatted only if an error message needs it."""

    __slots__ = ("t", "q")

    def __init__(self, t, q):
        self.t, self.q = t, q

    def __format__(self, spec):
        pose = np.array2string(np.asarray(self.q[POSE]), precision=5)
        return f" at t = {self.t:.6g} s (pose {pose})" if self.t is not None else f" at pose {pose}"

    def __str__(self):
        return format(self, "")


class _Extended(Formulation):
    n_indep = 6

    def __init__(self, params: SRSPMParameters | None = None, backend=None, cond_limit=COND_LIMIT):
        self.params = params if params is not None else SRSPMParameters.thesis()
        self.model = extended_model(backend)
        self.p = self.model.parameters(parameter_values(self.params))
        bJ = self.model.constraint_kernel.block("J")
        self.projection = Projection(24, self.indep, bJ.rows, bJ.cols, 18)
        self.cond_limit = cond_limit
        self._forces = np.zeros(6)

    @property
    def forces(self):
        """The six actuator forces (N, positive extending) applied by :meth:`rhs`."""
        return self._forces

    @forces.setter
    def forces(self, value):
        value = np.asarray(value, dtype=float)
        if value.shape != (6,) or not np.isfinite(value).all():
            raise ParameterError(f"forces must be 6 finite actuator forces (N), got {value!r}")
        self._forces[:] = value        # in place: the compiled path reads this buffer directly

    # full extended state from the independent state ------------------------------------------------
    def configuration(self, y, t=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def expand(self, y, t=None):
        """(q_e, qd_e, (S, solve)) at the state y = (independent coordinates, their rates)."""
        q = self.configuration(y[:6], t)
        _, J = self.model.constraints(q, self.p)
        factored = self.projection.factor(J, _Where(t, q), self.cond_limit)
        return q, factored[0] @ y[6:], factored

    def _accelerations(self, t, y, forces=None):
        """Independent accelerations and the full (q, qd, qdd, terms) at state y (unchecked: see
        :meth:`accelerations`)."""
        q, qd, factored = self.expand(y, t)
        u = self.forces if forces is None else forces
        T = self.model.evaluate(q, qd, self.p, u)
        where = _Where(t, q)
        Mx, bx, S, c = self.projection.reduce(T.M, T.h, T.G, T.J, T.gamma, T.Q, where, self.cond_limit, factored)
        xdd = solve_spd(Mx, bx, where)
        return xdd, q, qd, S @ xdd + c, T

    def checks(self, t, y):
        """Thesis Sec. 4.2 checks at one state: (e1, e2, e3, E) = (max|eta|, max|J qd|, max|J qdd + gamma|, T + V)."""
        _, q, qd, qdd, T = self.accelerations(t, y)
        eta, _ = self.model.constraints(q, self.p)
        e1 = np.max(np.abs(eta))
        e2 = np.max(np.abs(T.J @ qd))
        e3 = np.max(np.abs(T.J @ qdd + T.gamma))
        kin, pot = self.model.energy(q, qd, self.p)
        return e1, e2, e3, kin + pot

    def pose(self, q):
        return q[POSE]

    def legs(self, q):
        return q[LEGS]


def task_inverse_system(model: Model, projection: Projection, inverse_kinematics=inverse_kinematics):
    """The symbolic inverse dynamics H f = r of the ECS mapped to task space (:mod:`pmdyn.symbolic.inverse`):
    (prologue, H, r, dets, tau, xd symbols, xdd symbols), from the model's derivation and the closed-form IK
    (``inverse_kinematics()`` returns (values, guards); the SRSPM's by default)."""
    mech = model.mechanism
    B = sp.Matrix(mech.forces).jacobian(sp.Matrix(mech.inputs))
    if B.free_symbols:
        raise ValueError("the inverse dynamics needs forces linear in the inputs with constant coefficients")
    values, _ = inverse_kinematics()
    qdd = [sp.Symbol(f"{c.name}_dd", real=True) for c in mech.coordinates]
    solver = projection.solver
    block_cols = projection.dep[solver.block_cols]
    blocks = [(list(map(int, r)), list(map(int, c))) for r, c in zip(solver.block_rows, block_cols)]
    indep = list(map(int, projection.indep))
    prologue, H, r, dets, tau = inverse_dynamics_system(model.dynamics, values, indep, blocks, B, qdd)
    speeds = mech.speeds()
    return prologue, H, r, dets, tau, [speeds[i] for i in indep], [qdd[i] for i in indep]


def reduced_task_kernel(model: Model, projection: Projection, cond_limit=COND_LIMIT,
                        inverse_kinematics=inverse_kinematics, limits=None):
    """The compiled ECS -> task-space right-hand side (:mod:`pmdyn.codegen.reduced`) of the model: the
    symbolic closed-form IK, the model's constraint Jacobian and dynamics and the per-leg block reduction in
    one C function, with the inverse dynamics of :func:`task_inverse_system`. None without a C backend.

    ``inverse_kinematics`` and ``limits`` (the run-time symbols of its guards; the SRSPM's stroke by default)
    let other mechanisms with a closed-form IK use the same path (e.g. :mod:`pmdyn.formulations.six_rss`)."""
    limits = stroke_symbols() if limits is None else tuple(limits)
    key = (model.key, model.kernel.kind, cond_limit)
    if key not in _REDUCED:
        mech = model.mechanism
        values, guards = inverse_kinematics()
        index = {c: i for i, c in enumerate(mech.coordinates)}
        mapping = [(index[c], e) for c, e in values.items()]
        solver = projection.solver

        def inverse():
            prologue, H, r, dets, _, xd, xdd = task_inverse_system(model, projection, inverse_kinematics)
            return prologue, H, r, dets, xd, xdd

        _REDUCED[key] = generate_reduced(
            f"{mech.name}-task-rhs", model.key, mapping, [(f"leg {i} {why}", e) for i, why, e in guards],
            mech.coordinates[:6], mech.parameters, limits, q_symbols=mech.coordinates,
            qd_symbols=mech.speeds(), u_symbols=mech.inputs, jacobian=lambda: model.dynamics.J,
            dynamics=model._dynamics_outputs, n=mech.n, indep=list(map(int, projection.indep)),
            backend=model.kernel.kind, block_rows=solver.block_rows,
            block_cols=projection.dep[solver.block_cols], inverse=inverse, inverse_version=INVERSE_VERSION,
            cond_limit=cond_limit)
    kern = _REDUCED[key]
    # each caller gets its own buffers (parameters, inputs) on the one loaded library
    return None if kern is None else ReducedKernel(kern.entry, kern.meta)


class ExtendedTask(_Extended):
    """ECS mapped to task space: the state is (x, xdot), x = (x, y, z, c1, c2, c3).

    With the C backend, :meth:`rhs` and :meth:`inverse_dynamics` run as one compiled call each (the
    generated IK, kernels and block reduction, :func:`reduced_task_kernel`); :meth:`accelerations` is the
    numpy path, which the tests compare with it and which words the errors.
    """

    name = "ecs-task"
    indep = list(range(6))

    def __init__(self, params=None, backend=None, cond_limit=COND_LIMIT, fast=True):
        super().__init__(params, backend, cond_limit)
        self.fast = reduced_task_kernel(self.model, self.projection, cond_limit) if fast else None
        if self.fast is not None:
            stroke = self.params.stroke if self.params.stroke is not None else (-np.inf, np.inf)
            self.fast.set_parameters(self.p, stroke)
            self.fast.u[:] = self._forces
            self._forces = self.fast.u

    def _fail(self, code, t, y):
        """Word the failure of the compiled path: the numpy path raises the precise error at the same state."""
        self._accelerations(t, y)
        what = {GUARD: "closed-form IK guard", BLOCK_SINGULAR: "J_y block singular", NOT_SPD: "M_x not SPD",
                FORCE_MAP_SINGULAR: "actuator map singular"}.get(code, f"code {code}")
        err = KinematicsError if code == GUARD else SingularityError
        raise err(f"compiled ECS->task right-hand side failed ({what}){_Where(t, y[:6])}, but the numpy path "
                  f"did not: info = {self.fast.info.tolist()}")

    def rhs_unchecked(self, t, y):
        fast = self.fast
        if fast is None:
            return super().rhs_unchecked(t, y)
        fast.y[:] = y                     # inlined ReducedKernel.rhs: this is the integrator's inner loop
        code = fast._call_rhs(*fast._a_rhs)
        if code:
            self._fail(code, t, y)
        return fast.out.copy()

    def inverse_dynamics(self, x, xdot, xddot, t=None):
        """Actuator forces (N) that give the pose accelerations xddot at (x, xdot): the computed-torque
        control law's model term. Returns (f, Q_x) with Q_x = S^T (M qdd + h + G) the task-space force."""
        y, xddot, t = self._inverse_arguments(x, xdot, xddot, t)
        return self._inverse_result(*self.inverse_unchecked(y, xddot, t), t)

    def inverse_unchecked(self, y, xddot, t=None):
        """:meth:`inverse_dynamics` at the state y = (x, xdot) without the argument and result checks (the
        controller's inner loop, :class:`pmdyn.control.tracking.ComputedTorque`)."""
        if self.fast is not None and self.fast.has_inverse:
            code, out = self.fast.inverse(y, xddot)
            if code == 0:
                return out[6:].copy(), out[:6].copy()
            self._fail(code, t, y)
        return self._inverse_numpy(y, xddot, t)

    def inverse_dynamics_reference(self, x, xdot, xddot, t=None):
        """The numpy path of :meth:`inverse_dynamics`."""
        y, xddot, t = self._inverse_arguments(x, xdot, xddot, t)
        return self._inverse_result(*self._inverse_numpy(y, xddot, t), t)

    @staticmethod
    def _inverse_arguments(x, xdot, xddot, t):
        x, xdot, xddot = check.pose(x, "x"), check.pose(xdot, "xdot", 1), check.pose(xddot, "xddot", 2)
        t = None if t is None else check.number(t, "t", unit="s")
        return np.concatenate([x, xdot]), xddot, t

    @staticmethod
    def _inverse_result(u, Qx, t):
        return check.finite(u, "inverse dynamics (inputs)", t), check.finite(Qx, "inverse dynamics (Q_x)", t)

    def _inverse_numpy(self, y, xddot, t):
        q, qd, factored = self.expand(y, t)
        T = self.model.evaluate(q, qd, self.p)
        Qx = self.projection.inverse(T.M, T.h, T.G, T.J, T.gamma, xddot, _Where(t, q), self.cond_limit, factored)
        A = factored[0].T @ self._input_matrix()
        return np.linalg.solve(A, Qx), Qx

    def _input_matrix(self):
        # B with Q = B u (the forces act on the leg lengths): constant for this model
        if not hasattr(self, "_B"):
            mech = self.model.mechanism
            self._B = np.array(sp.Matrix(mech.forces).jacobian(sp.Matrix(mech.inputs)), dtype=float)
        return self._B

    def configuration(self, x, t=None):
        theta, phi, psi = ik(self.params, x)
        return np.concatenate([x, phi, psi, theta])

    def initial_state(self, x0, xdot0=None):
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        return np.concatenate([x0, np.zeros(6) if xdot0 is None else xdot0])


class ExtendedActuator(_Extended):
    """ECS mapped to actuator space: the state is (l, ldot). The dependent coordinates (pose, U-joint
    angles) are tracked by Newton-Raphson from the last solution (thesis Method 3)."""

    name = "ecs-actuator"
    indep = list(range(18, 24))

    def __init__(self, params=None, backend=None, cond_limit=COND_LIMIT, tol=1e-13, max_iter=25):
        super().__init__(params, backend, cond_limit)
        self.tol, self.max_iter = tol, max_iter
        self._guess = None
        self.dep = self.projection.dep

    def initial_state(self, x0, xdot0=None):
        """Leg lengths and rates of the pose x0 (closed-form IK), and the tracker started at that branch."""
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        theta, phi, psi = ik(self.params, x0)
        self._guess = np.concatenate([x0, phi, psi])
        ldot = np.zeros(6)
        if xdot0 is not None:
            q = np.concatenate([x0, phi, psi, theta])
            _, J = self.model.constraints(q, self.p)
            task = Projection(24, list(range(6)), *self._pattern(), 18)
            S, _ = task.basis(J, np.zeros(18))
            ldot = (S @ xdot0)[LEGS]
        return np.concatenate([theta, ldot])

    def _pattern(self):
        b = self.model.constraint_kernel.block("J")
        return b.rows, b.cols

    def configuration(self, l, t=None):
        if self._guess is None:
            raise RuntimeError("call initial_state() first: the tracker needs the branch to follow")
        q = np.empty(24)
        q[LEGS] = l

        def residual(yd):
            q[self.dep] = yd
            eta, J = self.model.constraints(q, self.p)
            return eta, J[:, self.dep]

        ctx = f" at t = {t:.6g} s" if t is not None else ""
        yd, _, _ = newton(residual, self._guess, tol=self.tol, max_iter=self.max_iter,
                          cond_limit=self.cond_limit, context=ctx)
        self._guess = yd
        q[self.dep] = yd
        return q.copy()

    def jacobian_det(self, l, t=None):
        """det(J_eta,q_x) at leg lengths l: the quantity the thesis reports at the singular pose."""
        q = self.configuration(l, t)
        _, J = self.model.constraints(q, self.p)
        return float(np.linalg.det(J[:, self.dep]))


FORMULATIONS = {"ecs-task": ExtendedTask, "ecs-actuator": ExtendedActuator}
