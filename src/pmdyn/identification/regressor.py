"""The actuator-space regressor of a mechanism: its inverse dynamics written as tau = Y(x, xdot, xddot) pi.

The description's dynamics are linear in the standard inertial parameters pi of its bodies,
M qdd + h + G = Phi(q, qd, qdd) pi (:func:`pmdyn.symbolic.regressor.regressor`). At a task state (x, xdot, xddot)
the closed-form IK gives every coordinate q, the constraint Jacobian's per-leg blocks give qdot = S xdot and
qddot = S xddot + c (thesis Eq. 5.6), and the inputs are the solution of (S^T B) tau = S^T (M qdd + h + G)
(the inverse dynamics of :class:`~pmdyn.formulations.extended.TaskSpace`), so

    Y = (S^T B)^-1 S^T Phi(q, S xdot, S xddot + c).

Phi is one generated kernel (compiled C where available; its parameters, the geometry and gravity, stay
symbols); ``reference=True`` evaluates the plain sympy expressions instead.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from ..codegen import keys
from ..codegen.kernel import generate
from ..errors import ParameterError
from ..formulations.extended import TaskSpace, parameter_vector
from ..formulations.registry import specification
from ..symbolic.regressor import PARAMETERS, accelerations, groups, regressor

__all__ = ["ActuatorRegressor", "standard_parameters", "parameter_names"]


def parameter_names(grps):
    """The names ``<group>.<parameter>`` of the standard parameters of some :func:`groups`, in order."""
    return [f"{g.name}.{p}" for g in grps for p in PARAMETERS]


def _inertial(grps):
    found = set()
    for g in grps:
        found |= sp.sympify(g.mass).free_symbols | sp.Matrix(g.inertia).free_symbols | set(g.offsets)
    return found


class ActuatorRegressor:
    """tau = Y(x, xdot, xddot) pi for one mechanism (module docstring).

    Parameters
    ----------
    model : str or Specification
    params : the parameter set whose geometry and gravity the regressor uses (default the model's default);
        its inertial parameters give :attr:`pi`, the standard parameters of the set
    shared : bodies with the same inertial parameters share one set of ten (default), else ten per body
    backend : kernel backend ("c", "python", default automatic)

    Examples
    --------
    >>> reg = ActuatorRegressor("3rpr")
    >>> Y = reg(reg.spec.home, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    >>> Y.shape, reg.names[:2]
    ((3, 30), ['platform.m', 'platform.mx'])
    """

    def __init__(self, model=None, params=None, shared=True, backend=None):
        self.spec = spec = specification(model)
        self.params = spec.check_parameters(params)
        self.form = TaskSpace(spec, self.params, backend=backend, compiled=False)
        self.mechanism = mech = self.form.model.mechanism
        self.shared = bool(shared)
        self.groups = groups(mech, self.shared)
        inertial = _inertial(self.groups)
        #: the parameters the regressor keeps as run-time symbols (geometry and gravity)
        self.symbols = tuple(p for p in mech.parameters if p not in inertial)
        #: the names of the standard parameters (``<group>.<parameter>``), the columns of Y
        self.names = parameter_names(self.groups)
        self.n_actuated, self.n_parameters = self.form.n_inputs, len(self.names)
        self.qdd = accelerations(mech)
        self.key = keys.key("regressor", [self.form.model.key, self.shared],
                            generators=("pmdyn.symbolic.regressor",))
        self._p = parameter_vector(self.form.model, spec, self.params)
        index = {s: i for i, s in enumerate(mech.parameters)}
        self._geometry = self._p[[index[s] for s in self.symbols]]
        self._B = self.form.input_matrix()

    @cached_property
    def derivation(self):
        """The symbolic regressor (:class:`~pmdyn.symbolic.regressor.Regressor`, derived on first use)."""
        reg = regressor(self.mechanism, self.shared)
        if tuple(reg.parameters) != self.symbols:       # pragma: no cover - the same rule on both sides
            raise AssertionError("regressor parameters differ from the description's")
        return reg

    @cached_property
    def kernel(self):
        """The generated kernel of Phi (inputs q, qd, qdd, p: the geometry and gravity)."""
        mech = self.mechanism
        return generate(self.key, f"{mech.name}-regressor",
                        [("q", mech.coordinates), ("qd", mech.speeds()), ("qdd", self.qdd), ("p", self.symbols)],
                        lambda: [("Phi", self.derivation.Phi, False)], self.form.model.kernel.kind)

    @cached_property
    def _reference(self):
        mech = self.mechanism
        return sp.lambdify([list(mech.coordinates), list(mech.speeds()), list(self.qdd), list(self.symbols)],
                           self.derivation.Phi, modules="numpy", cse=False)

    @property
    def pi(self):
        """The standard parameters of :attr:`params` (the vector Y multiplies to give its inverse dynamics)."""
        return standard_parameters(self, self.params)

    def state(self, x, xdot, xddot):
        """(q, qd, qdd, S) at a task state: every coordinate, its rates and the velocity map qdot = S xdot."""
        form = self.form
        x, xd = form.check_task(x, "x"), form.check_task(xdot, "xdot", 1)
        xdd = form.check_task(xddot, "xddot", 2)
        q, qd, (S, solve) = form.expand(np.concatenate([x, xd]))
        T = form.model.evaluate(q, qd, None, self._p)
        return q, qd, S @ xdd + form.projection.bias(solve, T.gamma), S

    def phi(self, q, qd, qdd, reference=False):
        """Phi (n x parameters) at (q, qd, qdd): the generated kernel, or the plain sympy expressions."""
        if reference:
            return np.array(self._reference(list(q), list(qd), list(qdd), list(self._geometry)), dtype=float)
        return self.kernel.dense("Phi", self.kernel(q, qd, qdd, self._geometry))

    def __call__(self, x, xdot, xddot, reference=False):
        """Y (actuated x parameters) at one task state."""
        q, qd, qdd, S = self.state(x, xdot, xddot)
        A = S.T @ self._B
        return np.linalg.solve(A, S.T @ self.phi(q, qd, qdd, reference))

    def stack(self, X, Xd, Xdd, reference=False):
        """Y of every row of the task states X, Xd, Xdd (N x task): shape (N, actuated, parameters)."""
        X, Xd, Xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, Xd, Xdd))
        if not X.shape == Xd.shape == Xdd.shape:
            raise ParameterError(f"the states, rates and accelerations must have the same shape, got {X.shape}, "
                                 f"{Xd.shape}, {Xdd.shape}")
        return np.stack([self(x, xd, xdd, reference) for x, xd, xdd in zip(X, Xd, Xdd)])


def standard_parameters(reg: ActuatorRegressor, params):
    """The standard parameters (:attr:`ActuatorRegressor.names` order) of a parameter set of the model."""
    params = reg.spec.check_parameters(params)
    mech = reg.mechanism
    values = reg.spec.parameter_values(params)
    sub = {p: float(values[p.name]) for p in mech.parameters}
    return np.array([float(sp.sympify(v).xreplace(sub)) for g in reg.groups for v in g.values])

