"""The 6-RSS manipulator's extended-configuration-space (ECS) dynamics mapped to task space (thesis §6.3).

:class:`SixRSSTask` is the SRSPM's :class:`~pmdyn.formulations.srspm.ExtendedTask` on the 6-RSS model
(:mod:`pmdyn.mechanisms.six_rss`): state (x, xdot), x the platform pose; the crank and coupler angles come
from the closed-form IK at every call, the velocities from qdot = S xdot (thesis Eq. 5.6), J_eta,q block
diagonal with one 3x3 block (phi_i, psi_i, theta_i) per leg. The inputs are the six motor torques, so
:meth:`inverse_dynamics` returns the actuator torques (N m) that give a pose acceleration.

With a C compiler, :meth:`rhs` and :meth:`inverse_dynamics` are one compiled call each
(:func:`pmdyn.codegen.reduced.generate_reduced` with the symbolic IK); :meth:`accelerations` and
:meth:`inverse_dynamics_reference` are the numpy path.
"""

from __future__ import annotations

import numpy as np

from ..codegen.model import Model
from ..errors import ParameterError
from ..mechanisms import six_rss
from ..mechanisms.six_rss import SixRSSParameters, extended_mechanism, parameter_values
from . import srspm as _srspm
from .constrained import COND_LIMIT, Projection
from .srspm import ExtendedTask

POSE = slice(0, 6)
PHI = slice(6, 12)
PSI = slice(12, 18)
THETA = slice(18, 24)

_MODELS = {}


def extended_model(backend=None, coupler="consistent") -> Model:
    """The generated 6-RSS ECS model (kernels loaded once per process, backend and coupler model)."""
    key = (backend or "default", coupler)
    if key not in _MODELS:
        _MODELS[key] = Model(extended_mechanism(coupler=coupler), backend=backend)
    return _MODELS[key]


def task_inverse_system(model: Model, projection: Projection):
    """The symbolic task-space inverse dynamics H tau = r of the 6-RSS
    (:func:`pmdyn.formulations.srspm.task_inverse_system` with the 6-RSS IK)."""
    return _srspm.task_inverse_system(model, projection, six_rss.inverse_kinematics)


def reduced_task_kernel(model: Model, projection: Projection, cond_limit=COND_LIMIT):
    """The compiled ECS -> task-space right-hand side of the 6-RSS (:func:`pmdyn.formulations.srspm.reduced_task_kernel`
    with the 6-RSS IK, whose guards need no run-time limits). None without a C backend."""
    return _srspm.reduced_task_kernel(model, projection, cond_limit, six_rss.inverse_kinematics, limits=())


class SixRSSTask(ExtendedTask):
    """6-RSS ECS mapped to task space: the state is (x, xdot), x = (x, y, z, c1, c2, c3).

    The inputs (:attr:`torques`, alias :attr:`forces`) are the six motor torques (N m) about the crank axes.
    :meth:`inverse_dynamics` returns (tau, Q_x); :meth:`legs` gives the crank angles theta.
    ``coupler="companion"`` selects the companion's inconsistent coupler angular velocity (for comparison only,
    :func:`pmdyn.mechanisms.six_rss.extended_mechanism`)."""

    name = "six-rss-task"
    indep = list(range(6))

    def __init__(self, params: SixRSSParameters | None = None, backend=None, cond_limit=COND_LIMIT, fast=True,
                 coupler="consistent"):
        # the generic body of ExtendedTask.__init__ on the 6-RSS model (the SRSPM one builds the SRSPM)
        self.params = params if params is not None else SixRSSParameters.thesis()
        self.model = extended_model(backend, coupler)
        self.p = self.model.parameters(parameter_values(self.params))
        bJ = self.model.constraint_kernel.block("J")
        self.projection = Projection(24, self.indep, bJ.rows, bJ.cols, 18)
        self.cond_limit = cond_limit
        self._forces = np.zeros(6)
        self.fast = reduced_task_kernel(self.model, self.projection, cond_limit) if fast else None
        if self.fast is not None:
            self.fast.set_parameters(self.p, np.zeros(0))
            self.fast.u[:] = self._forces
            self._forces = self.fast.u

    @property
    def torques(self):
        """The six motor torques (N m) applied by :meth:`rhs`."""
        return self._forces

    @torques.setter
    def torques(self, value):
        value = np.asarray(value, dtype=float)
        if value.shape != (6,) or not np.isfinite(value).all():
            raise ParameterError(f"torques must be 6 finite motor torques (N m), got {value!r}")
        self._forces[:] = value

    def configuration(self, x, t=None):
        theta, phi, psi = six_rss.ik(self.params, x)
        return np.concatenate([x, phi, psi, theta])

    def legs(self, q):
        """The crank angles theta_1..6 (rad)."""
        return q[THETA]

    def crank_rates(self, x, xdot):
        """(theta, thetadot) at the task state (x, xdot)."""
        y = self._inverse_arguments(x, xdot, np.zeros(6), None)[0]
        q, qd, _ = self.expand(y)
        return q[THETA], qd[THETA]


def heave_profile(t, z_i=0.3, z_f=0.4, t_f=None, a_max=0.8 * 9.8):
    """Rest-to-rest cubic heave z = z_i + (z_f - z_i)(3 s^2 - 2 s^3), s = t / t_f (conventions §6).

    Its peak acceleration 6 (z_f - z_i) / t_f^2 (at t = 0 and t_f) is set to ``a_max`` unless ``t_f`` is given.
    Returns (x, xdot, xddot), each (len(t), 6), with x = y = 0, c = 0."""
    dz = z_f - z_i
    if t_f is None:
        t_f = np.sqrt(6 * abs(dz) / a_max)
    s = np.clip(np.asarray(t, float) / t_f, 0.0, 1.0)
    inside = (np.asarray(t, float) >= 0) & (np.asarray(t, float) <= t_f)
    X, Xd, Xdd = (np.zeros((s.size, 6)) for _ in range(3))
    X[:, 2] = z_i + dz * (3 * s ** 2 - 2 * s ** 3)
    Xd[:, 2] = np.where(inside, dz * (6 * s - 6 * s ** 2) / t_f, 0.0)
    Xdd[:, 2] = np.where(inside, dz * (6 - 12 * s) / t_f ** 2, 0.0)
    return X, Xd, Xdd


def heave_torques(form: SixRSSTask, t, **profile):
    """Motor torques (N m), shape (len(t), 6), along :func:`heave_profile` (exact velocities and
    accelerations; the companion's J xdd + Jdot xdd slip, conventions §8 item 16, is not reproduced)."""
    X, Xd, Xdd = heave_profile(t, **profile)
    return np.array([form.inverse_dynamics(x, xd, xdd)[0] for x, xd, xdd in zip(X, Xd, Xdd)])
