"""The SRSPM's extended-configuration-space (ECS) dynamics: its :class:`~pmdyn.formulations.extended.Specification`
and the generic formulations bound to it.

* :class:`ExtendedTask` (thesis Sec. 5.2): state (x, xdot), x the platform pose. The passive coordinates
  come from the closed-form IK at every call, the velocities from qdot = S xdot with
  S = [I; -J_eta,q^-1 J_eta,x] (Eq. 5.6); J_eta,q is block diagonal, one 3x3 block per leg.
* :class:`ExtendedActuator` (thesis Sec. 5.3): state (l, ldot), the leg lengths. The pose and the U-joint
  angles come from Newton-Raphson root tracking on the 18 constraints, warm-started from the last call.

Both are :mod:`pmdyn.formulations.extended`'s :class:`~pmdyn.formulations.extended.TaskSpace` and
:class:`~pmdyn.formulations.extended.ActuatorSpace` on :data:`SPEC`. With a C compiler, ExtendedTask's right-hand
side and inverse dynamics run as one generated C function each (:func:`reduced_task_kernel`,
:mod:`pmdyn.codegen.reduced`), which the tests compare with the numpy path.

Examples
--------
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> form = ExtendedTask()
>>> y0 = form.initial_state([0, 0, 1.1, 0, 0, 0])
>>> acc = form.rhs(0.0, y0)[6:]
>>> round(float(acc[2]), 1)             # free fall from rest: the platform accelerates down (m/s^2)
-10.0
"""
from __future__ import annotations

import numpy as np

from ...codegen.model import Model
from .kinematics import ik
from .description import extended_mechanism, inertial_values, inverse_kinematics, parameter_values, stroke_symbols
from .parameters import SRSPMParameters
from ...formulations.constrained import COND_LIMIT, Projection
from .classical import CLASSICAL
from ...formulations import extended as _ext
from ...formulations.extended import ActuatorSpace, TaskSpace
from ...formulations.registry import Specification
from .control import FORCE_LIMIT
from .viz import HOME_POSE, visuals

POSE = slice(0, 6)
PHI = slice(6, 12)
PSI = slice(12, 18)
LEGS = slice(18, 24)


def _stroke(params):
    return np.array(params.stroke if params.stroke is not None else (-np.inf, np.inf), dtype=float)


def _configuration(params, x):
    theta, phi, psi = ik(params, x)
    return np.concatenate([x, phi, psi, theta])


#: The SRSPM as a specification of the generic ECS formulations (:mod:`pmdyn.formulations.extended`).
SPEC = Specification(
    name="srspm", title="semi-regular Stewart platform manipulator (6-UPS)", mechanism=extended_mechanism,
    task=("x", "y", "z", "c1", "c2", "c3"), actuated=tuple(f"l_{i}" for i in range(1, 7)),
    inverse_kinematics=inverse_kinematics, parameters=SRSPMParameters, parameter_values=parameter_values,
    limits=stroke_symbols, limit_values=_stroke, configuration=_configuration,
    columns=("x", "y", "z", "c1", "c2", "c3", "l1", "l2", "l3", "l4", "l5", "l6"), inputs="forces",
    input_unit="N", home=HOME_POSE, visuals=visuals, input_limit=FORCE_LIMIT, inertial=inertial_values,
    # the companion code's references (thesis Ch. 7, Table A.2) fill the box |x|, |y|, |z - 1| <= 0.5 m
    workspace=((0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.5, 0.5, 0.5, 0.0, 0.0, 0.0)))


def extended_model(backend=None) -> Model:
    """The generated ECS model (kernels loaded once per process and backend)."""
    return _ext.extended_model(SPEC, backend)


def task_inverse_system(model: Model, projection: Projection, inverse_kinematics=inverse_kinematics):
    """The symbolic inverse dynamics H f = r of the ECS mapped to task space
    (:func:`pmdyn.formulations.extended.task_inverse_system`; the SRSPM's closed-form IK by default)."""
    return _ext.task_inverse_system(model, projection, inverse_kinematics)


def reduced_task_kernel(model: Model, projection: Projection, cond_limit=COND_LIMIT,
                        inverse_kinematics=inverse_kinematics, limits=None):
    """The compiled ECS -> task-space right-hand side of the model (:func:`pmdyn.formulations.extended.task_kernel`;
    the SRSPM's IK and stroke limits by default). None without a C backend."""
    limits = stroke_symbols() if limits is None else tuple(limits)
    return _ext.task_kernel(model, projection, inverse_kinematics, limits, cond_limit)


class ExtendedTask(TaskSpace):
    """The SRSPM's ECS mapped to task space: the state is (x, xdot), x = (x, y, z, c1, c2, c3)
    (:class:`~pmdyn.formulations.extended.TaskSpace` on :data:`SPEC`).

    ``compiled=False`` selects the numpy path. :meth:`inverse_dynamics`
    returns the leg forces (N) and the task-space force Q_x.

    Examples
    --------
    >>> task = ExtendedTask()
    >>> y0 = task.initial_state([0, 0, 1.1, 0, 0, 0])
    >>> bool(task.rhs(0.0, y0)[8] < 0)                          # from rest the platform falls
    True
    >>> forces, _ = task.inverse_dynamics(0.0, [0, 0, 1.1, 0, 0, 0], [0] * 6, [0] * 6)
    >>> bool((forces > 0).all())                               # holding it up takes pushing legs
    True
    """

    name = "ecs-task"

    def __init__(self, params=None, backend=None, cond_limit=COND_LIMIT, compiled=True):
        super().__init__(SPEC, params, backend, cond_limit, compiled=compiled)


class ExtendedActuator(ActuatorSpace):
    """The SRSPM's ECS mapped to actuator space: the state is (l, ldot), the leg lengths. The dependent
    coordinates (pose, U-joint angles) are tracked by Newton-Raphson from the last solution (thesis Method 3).

    Examples
    --------
    >>> act = ExtendedActuator()
    >>> y0 = act.initial_state([0, 0, 1.1, 0, 0, 0])           # the leg lengths and their rates
    >>> y0.shape, bool(abs(act.pose(act.configuration(y0[:6]))[2] - 1.1) < 1e-12)
    ((12,), True)
    """

    name = "ecs-actuator"

    def __init__(self, params=None, backend=None, cond_limit=COND_LIMIT, tol=1e-13, max_iter=25):
        super().__init__(SPEC, params, backend, cond_limit, tol=tol, max_iter=max_iter)


FORMULATIONS = {"ecs-task": ExtendedTask, "ecs-actuator": ExtendedActuator}
SPEC.formulations.update({**FORMULATIONS, **CLASSICAL})
