"""The 6-RSS manipulator's extended-configuration-space (ECS) dynamics mapped to task space (thesis §6.3).

:class:`SixRSSTask` is the SRSPM's :class:`~pmdyn.mechanisms.srspm.specification.ExtendedTask` on the 6-RSS model
(:mod:`pmdyn.mechanisms.six_rss.description`): state (x, xdot), x the platform pose; the crank and coupler angles come
from the closed-form IK at every call, the velocities from qdot = S xdot (thesis Eq. 5.6), J_eta,q block
diagonal with one 3x3 block (phi_i, psi_i, theta_i) per leg. The inputs are the six motor torques, so
:meth:`inverse_dynamics` returns the actuator torques (N m) that give a pose acceleration.

With a C compiler, :meth:`rhs` and :meth:`inverse_dynamics` are one compiled call each
(:func:`pmdyn.codegen.reduced.generate_reduced` with the symbolic IK); :meth:`accelerations` and
:meth:`inverse_dynamics_reference` are the numpy path.
"""

from __future__ import annotations

import numpy as np

from ...codegen.model import Model
from . import description as six_rss
from .description import SixRSSParameters, extended_mechanism, parameter_values
from ...formulations import extended as _ext
from ...formulations.constrained import COND_LIMIT, Projection
from ...formulations.extended import ActuatorSpace, TaskSpace
from ...formulations.registry import Specification
from .viz import visuals

POSE = slice(0, 6)
PHI = slice(6, 12)
PSI = slice(12, 18)
THETA = slice(18, 24)


def _configuration(params, x):
    theta, phi, psi = six_rss.ik(params, x)
    return np.concatenate([x, phi, psi, theta])


#: The 6-RSS as a specification of the generic ECS formulations (:mod:`pmdyn.formulations.extended`); the
#: description option ``coupler`` ("free", the default: the coupler's spin free; "slaved", alias "consistent":
#: its spin tied to its two direction angles; "companion": the companion's coupler;
#: :func:`pmdyn.mechanisms.six_rss.description.extended_mechanism`).
SPEC = Specification(
    name="six-rss", title="6-RSS parallel manipulator (rotary cranks, spherical couplers)",
    mechanism=lambda coupler="free": extended_mechanism(coupler=coupler),
    task=("x", "y", "z", "c1", "c2", "c3"), actuated=tuple(f"theta_{i}" for i in range(1, 7)),
    inverse_kinematics=six_rss.inverse_kinematics, parameters=SixRSSParameters, parameter_values=parameter_values,
    configuration=_configuration, inputs="torques", input_unit="N m", home=(0.0, 0.0, 0.3, 0.0, 0.0, 0.0),
    visuals=visuals, inertial=six_rss.inertial_values)


def extended_model(backend=None, coupler="free") -> Model:
    """The generated 6-RSS ECS model (kernels loaded once per process, backend and coupler model)."""
    return _ext.extended_model(SPEC, backend, coupler=coupler)


def task_inverse_system(model: Model, projection: Projection):
    """The symbolic task-space inverse dynamics H tau = r of the 6-RSS
    (:func:`pmdyn.formulations.extended.task_inverse_system` with the 6-RSS IK)."""
    return _ext.task_inverse_system(model, projection, six_rss.inverse_kinematics)


def reduced_task_kernel(model: Model, projection: Projection, cond_limit=COND_LIMIT):
    """The compiled ECS -> task-space right-hand side of the 6-RSS (:func:`pmdyn.formulations.extended.task_kernel`
    with the 6-RSS IK, whose guards need no run-time limits). None without a C backend."""
    return _ext.task_kernel(model, projection, six_rss.inverse_kinematics, (), cond_limit)


class SixRSSTask(TaskSpace):
    """6-RSS ECS mapped to task space: the state is (x, xdot), x = (x, y, z, c1, c2, c3)
    (:class:`~pmdyn.formulations.extended.TaskSpace` on :data:`SPEC`).

    The inputs (:attr:`inputs`) are the six motor torques (N m) about the crank axes.
    :meth:`inverse_dynamics` returns (tau, Q_x); :meth:`legs` gives the crank angles theta.
    ``coupler`` selects the coupler model (:func:`pmdyn.mechanisms.six_rss.description.extended_mechanism`):
    ``"free"`` (default, the spin of each coupler about its own axis free, exact for axisymmetric couplers
    whose spin starts at rest), ``"slaved"`` or ``"companion"`` (for comparison only). ``compiled=False``
    selects the numpy path.

    Examples
    --------
    >>> from pmdyn.mechanisms.six_rss.specification import SixRSSTask
    >>> tau, _ = SixRSSTask().inverse_dynamics(0.0, [0, 0, 0.3, 0, 0, 0], [0] * 6, [0] * 6)
    >>> tau.shape
    (6,)
    """

    name = "six-rss-task"

    def __init__(self, params: SixRSSParameters | None = None, backend=None, cond_limit=COND_LIMIT,
                 coupler="free", compiled=True):
        super().__init__(SPEC, params, backend, cond_limit, compiled=compiled, coupler=coupler)

    def crank_rates(self, x, xdot):
        """(theta, thetadot) at the task state (x, xdot)."""
        return self.actuator_rates(x, xdot)


class SixRSSActuator(ActuatorSpace):
    """6-RSS ECS mapped to actuator space: the state is (theta, thetadot), the crank angles
    (:class:`~pmdyn.formulations.extended.ActuatorSpace` on :data:`SPEC`).

    Examples
    --------
    >>> act = SixRSSActuator()
    >>> y0 = act.initial_state([0, 0, 0.3, 0, 0, 0])           # the crank angles and their rates
    >>> y0.shape, act.n_inputs
    ((12,), 6)
    """

    name = "six-rss-actuator"

    def __init__(self, params: SixRSSParameters | None = None, backend=None, cond_limit=COND_LIMIT, tol=1e-13,
                 max_iter=25, coupler="free"):
        super().__init__(SPEC, params, backend, cond_limit, tol=tol, max_iter=max_iter, coupler=coupler)


FORMULATIONS = {"ecs-task": SixRSSTask, "ecs-actuator": SixRSSActuator}
SPEC.formulations.update(FORMULATIONS)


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
    return np.array([form.inverse_dynamics(None, x, xd, xdd)[0] for x, xd, xdd in zip(X, Xd, Xdd)])
