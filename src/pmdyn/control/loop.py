"""A realistic, sampled closed loop for any controller of :mod:`pmdyn.control` (beyond the thesis).

The thesis's Chapter 7 runs the controller continuously on a plant that *is* its model. :func:`run_loop`
closes the loop the way a controller board does:

* **sampling with zero-order hold** at ``rate`` Hz (default 1 kHz): at ``t_k = k / rate`` the controller reads a
  measurement and computes the inputs, which the plant receives unchanged until ``t_{k+1}``;
* an optional **measurement delay** of ``delay`` samples (the controller at ``t_k`` sees the measurement of
  ``t_{k-delay}``; before that, the first one);
* **Gaussian noise** of standard deviation ``noise`` (in the actuated coordinates' unit: m for leg lengths, rad
  for crank angles) on the measured actuated coordinates; the controller recovers the pose from them by
  Newton's forward kinematics on its model, warm-started
  at its previous estimate, and the pose rate from the actuated rates (exact: a tachometer) through ``J^-1``;
* **input saturation** at ``force_limit`` (each input, symmetric, in the model's input unit: N or N m): the
  plant receives ``clip(u, -F, F)``;
* a **plant whose parameters differ** from the controller's model (:func:`perturb`: platform mass scale, a
  payload at the platform centre, another reading of the parameter table where the class has readings).

The plant is integrated over each hold interval by the classical fixed-step RK4 (``substeps`` per sample, one by
default: the closed loop's fastest designed mode, ``sqrt(Kp) = 45 rad/s``, gives ``omega dt = 0.045`` at 1 kHz) on
its generated ECS->task right-hand side. Every row of the result is one control step: the state and reference at
``t_k`` and the inputs held from ``t_k`` to ``t_{k+1}``.

Example
-------
>>> from pmdyn.control import OperationalSpace, circle, run_loop
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> res = run_loop(OperationalSpace(ExtendedTask(), circle()), t_end=0.05)
>>> res.t.shape, res.forces.shape
((50,), (50, 6))
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from .. import validation as check
from ..errors import ParameterError
from ..formulations.extended import TaskSpace
from ..ode import rk4_step
from .tracking import ComputedTorque, position_error

__all__ = ["perturb", "run_loop", "LoopResult", "SETTLE", "summary", "nominal_peak", "default_force_limit",
           "input_limit"]

#: s, the settling time after which the tracking errors are reported (about 9 time constants 1/sqrt(Kp))
SETTLE = 0.2



def nominal_peak(task, reference=None):
    """The peak |input| (the model's input unit) of nominal computed torque on ``reference`` (default the
    4 s square placed in the model's workspace, :func:`pmdyn.control.study.reference`)."""
    from .study import reference as named
    ref = named("square4", task) if reference is None else reference
    res = run_loop(ComputedTorque(task, ref))
    return float(np.abs(res.forces).max())


def default_force_limit(task):
    """1.2 x :func:`nominal_peak` rounded to 0.01: an input limit at which the 2 s square saturates (the rule of
    the thesis's leg-force limit, :data:`pmdyn.mechanisms.srspm.control.FORCE_LIMIT`, for any model)."""
    return 1.2 * round(nominal_peak(task), 2)


def input_limit(task):
    """The default input limit of a closed loop on ``task``'s model: its specification's ``input_limit``, else
    :func:`default_force_limit`.

    Examples
    --------
    >>> from pmdyn.control import input_limit
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> round(input_limit(ExtendedTask()), 1)        # the thesis's leg-force limit, N
    5583.6
    """
    spec = task.spec
    return spec.input_limit if spec.input_limit is not None else default_force_limit(task)


def perturb(params, platform_mass_scale=1.0, payload=0.0, reading=None, **fields):
    """Plant parameters that differ from the controller's ``params``.

    Parameters
    ----------
    params : parameters object (e.g. :class:`~pmdyn.mechanisms.srspm.parameters.SRSPMParameters`)
    platform_mass_scale : float
        Factor on the platform mass (e.g. 0.8 or 1.2 for -20 % / +20 %).
    payload : float
        A point mass (kg) added at the platform centre (the platform COM): added to the platform mass, inertia
        unchanged.
    reading : str or None
        Start from another reading of the parameter table instead of ``params``, for parameter classes whose
        ``thesis(reading, gravity=...)`` has readings (the SRSPM's Table A.1: e.g. ``"table-labels"``, which swaps
        the two leg bodies' masses).
    **fields
        Any other field of the parameters object, replaced as given.

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> p = SRSPMParameters.thesis()
    >>> q = perturb(p, platform_mass_scale=1.2, payload=2.0)
    >>> round(q.platform_mass - 1.2 * p.platform_mass, 12)
    2.0
    """
    if reading is not None:
        try:
            params = type(params).thesis(reading, gravity=params.gravity)
        except (AttributeError, TypeError):
            raise ParameterError(f"reading: {type(params).__name__} has no readings to choose from") from None
    scale, payload = float(platform_mass_scale), float(payload)
    if not (scale > 0 and math.isfinite(scale)):
        raise ParameterError(f"platform_mass_scale must be a positive number, got {platform_mass_scale!r}")
    if not (payload >= 0 and math.isfinite(payload)):
        raise ParameterError(f"payload must be a non-negative mass in kg, got {payload!r}")
    if scale != 1.0 or payload != 0.0:
        fields["platform_mass"] = params.platform_mass * scale + payload
    if not fields:
        return params
    try:
        return params.replace(**fields) if hasattr(params, "replace") else dataclasses.replace(params, **fields)
    except TypeError as exc:                  # an unknown field
        raise ParameterError(f"{type(params).__name__}: {exc}") from None


@dataclass
class LoopResult:
    """One sampled closed-loop run: one row per control step k at ``t[k] = k / rate``.

    Examples
    --------
    >>> from pmdyn.control import OperationalSpace, circle, run_loop
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> res = run_loop(OperationalSpace(ExtendedTask(), circle()), t_end=0.01, force_limit=100.0)
    >>> res.pose.shape, res.forces.shape, bool(res.saturated.any()), float(abs(res.forces).max())
    ((10, 6), (10, 6), True, 100.0)"""

    t: np.ndarray            # (K,) s
    pose: np.ndarray         # (K, n) actual pose at t_k
    velocity: np.ndarray     # (K, n)
    desired: np.ndarray      # (K, n) reference pose at t_k
    demand: np.ndarray       # (K, m) the controller's output before saturation
    forces: np.ndarray       # (K, m) the inputs the plant receives from t_k to t_{k+1} (saturated)
    error: np.ndarray        # (K,) |p_d - p| over the task coordinates that are lengths (the position), m
    solve_s: np.ndarray      # (K,) controller compute time of the step (wall clock), s
    cpu_s: np.ndarray        # (K,) the same in the thread's CPU time (preemption by other processes excluded), s;
    #                          NaN in the compiled loop (reading the thread's CPU clock costs as much as the step)
    force_limit: float | None
    rate: float
    controller: str
    trajectory: str
    wall_time: float         # s, the whole run

    @property
    def saturated(self):
        """(K,) bool: some input was clipped at this step."""
        if self.force_limit is None:
            return np.zeros(len(self.t), bool)
        return (np.abs(self.demand) > self.force_limit * (1 + 1e-12)).any(axis=1)

    def after(self, t0=SETTLE):
        return self.t >= t0 - 1e-12

    @property
    def errors(self):
        """(K, n) ``desired - pose``, per task coordinate in its own unit."""
        return self.desired - self.pose


def _rk4(f, t, y, h, n):
    """n RK4 steps of size h under the held input (the step is :func:`pmdyn.ode.rk4_step`)."""
    for _ in range(n):
        y = rk4_step(f, t, y, h)
        t += h
    return y


def _forward(kin, l_meas, guess, iterations=2):
    """Newton forward kinematics on the model: the pose whose actuated coordinates are l_meas."""
    x = guess.copy()
    zero = np.zeros_like(x)
    for _ in range(iterations):
        l, _, _, J = kin(x, zero)
        x = x + np.linalg.solve(J, l_meas - l)
    return x


def run_loop(controller, plant=None, rate=1000.0, delay=0, noise=0.0, seed=None, force_limit=None, t_end=None,
             x0=None, substeps=1, compiled=None):
    """Run ``controller`` in a sampled closed loop on ``plant`` (see the module docstring).

    Parameters
    ----------
    controller : ComputedTorque, OperationalSpace or ModelPredictive
        Anything with ``task`` (its model), ``trajectory`` and ``forces_unchecked(t, x, xdot)``.
    plant : TaskSpace or None
        The plant; None: the controller's own model (exact plant).
    rate : float
        Control rate, Hz.
    delay : int
        Measurement delay, samples.
    noise : float
        Standard deviation of the Gaussian noise on the measured actuated coordinates (their unit: m or rad).
    seed : int or None
        Seed of the noise generator (numpy's default_rng).
    force_limit : float or None
        Input saturation (the model's input unit, N or N m), None for none.
    t_end : float or None
        Run time (s), default the reference's duration.
    x0 : array or None
        Initial pose, at rest (default: the reference's pose at t = 0).
    substeps : int
        RK4 steps per control period.
    compiled : bool or None
        Run the whole loop in compiled code (:func:`pmdyn.control.compiled.run_compiled`: computed torque and
        operational-space control on models with compiled kernels). None (default): where it applies, else the
        Python loop; True: require it (:class:`~pmdyn.errors.ParameterError` where it does not apply); False: the
        Python loop (the reference). Both give the same results (to rounding) from the same seed: the noise is
        drawn beforehand, one row of the actuated coordinates per step.

    Examples
    --------
    >>> from pmdyn.control import ComputedTorque, circle, run_loop
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> res = run_loop(ComputedTorque(ExtendedTask(), circle()), t_end=0.02, delay=1, noise=1e-5, seed=7)
    >>> res.t[:3].tolist(), res.controller, bool(res.error.max() < 0.02)   # starts at rest, the reference does not
    ([0.0, 0.001, 0.002], 'ComputedTorque', True)
    """
    task = controller.task
    plant = task if plant is None else plant
    if not isinstance(plant, TaskSpace):
        raise ParameterError(f"plant must be a TaskSpace, got {type(plant).__name__}")
    ref = controller.trajectory
    rate = check.number(rate, "rate", low=0.0, low_open=True, unit="Hz")
    delay = check.count(delay, "delay", minimum=0)
    noise = check.number(noise, "noise", low=0.0)
    substeps = check.count(substeps, "substeps", minimum=1)
    if force_limit is not None:
        force_limit = check.number(force_limit, "force_limit", low=0.0, low_open=True, unit=task.spec.input_unit)
    t_end = check.number(ref.duration if t_end is None else t_end, "t_end", low=0.0, low_open=True, unit="s")
    dt = 1.0 / rate
    steps = max(1, int(math.floor(t_end * rate + 1e-9)))
    n, m = plant.n_indep, plant.n_inputs
    x_start = ref(0.0)[0] if x0 is None else task.check_task(x0, "x0")
    y = plant.initial_state(x_start)
    rng = np.random.default_rng(seed)
    T = np.arange(steps) * dt
    compiled = None if compiled is None else check.flag(compiled, "compiled")
    if compiled is not False:
        from .compiled import compile_law, model_side, run_compiled
        law = compile_law(controller)
        side = None if law is None else model_side(plant)
        if side is None and compiled:
            raise ParameterError(f"compiled=True: no compiled closed loop for {type(controller).__name__} on "
                                 f"{type(plant).__name__} (computed torque and operational-space control on models "
                                 "with compiled kernels only)")
        if side is not None:
            start = time.perf_counter()
            X, Xd, Xdd = ref.samples(T)
            draws = rng.normal(0.0, noise, (steps, side.struct.na)) if noise > 0 else None
            Y, D, U, S, C = run_compiled(law, side, np.hstack([X, Xd, Xdd]), y, steps, dt, delay, draws,
                                         force_limit, substeps)
            wall = time.perf_counter() - start
            return LoopResult(t=T, pose=Y[:, :n], velocity=Y[:, n:], desired=X, demand=D, forces=U,
                              error=position_error(task, X, Y[:, :n]), solve_s=S, cpu_s=C,
                              force_limit=force_limit, rate=rate, controller=type(controller).__name__,
                              trajectory=ref.name, wall_time=wall)
    kin_p, kin_c = plant.kinematics, task.kinematics
    draws = None
    Y = np.empty((steps, 2 * n))
    D = np.empty((steps, m))
    U = np.empty((steps, m))
    S = np.empty(steps)
    C = np.empty(steps)
    meas = []                          # measured (x, xdot) per step
    estimate = x_start.copy()
    f = plant.rhs_unchecked
    start = time.perf_counter()
    for k in range(steps):
        t = T[k]
        Y[k] = y
        x, xd = y[:n], y[n:]
        if noise > 0:
            l, ld, _, _ = kin_p(x, xd)
            if draws is None:                 # drawn beforehand, as the compiled loop does (same numbers)
                draws = rng.normal(0.0, noise, (steps, len(l)))
            estimate = _forward(kin_c, l + draws[k], estimate)
            J = kin_c(estimate, np.zeros(n))[3]
            meas.append((estimate, np.linalg.solve(J, ld)))
        else:
            meas.append((x.copy(), xd.copy()))
        xm, xdm = meas[max(0, k - delay)]
        t0, c0 = time.perf_counter(), time.thread_time()
        u = controller.forces_unchecked(t, xm, xdm)
        S[k], C[k] = time.perf_counter() - t0, time.thread_time() - c0
        D[k] = u
        if force_limit is not None:
            u = np.clip(u, -force_limit, force_limit)
        U[k] = u
        plant.inputs = u
        y = _rk4(f, t, y, dt / substeps, substeps)
    wall = time.perf_counter() - start
    desired = ref.path(T)
    return LoopResult(t=T, pose=Y[:, :n], velocity=Y[:, n:], desired=desired, demand=D, forces=U,
                      error=position_error(task, desired, Y[:, :n]), solve_s=S, cpu_s=C,
                      force_limit=force_limit,
                      rate=rate, controller=type(controller).__name__, trajectory=ref.name, wall_time=wall)


def summary(res: LoopResult, settle=SETTLE):
    """The table row of a run: RMS and max position error after ``settle`` (m, over the task coordinates that
    are lengths), peak |input| (the model's input unit), time in saturation (s), median and p99 compute time per
    step (s).

    Examples
    --------
    >>> from pmdyn.control import OperationalSpace, circle, run_loop
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> row = summary(run_loop(OperationalSpace(ExtendedTask(), circle()), t_end=0.05), settle=0.0)
    >>> sorted(row)[:4], row["saturated_s"]
    (['cpu_median', 'cpu_p99', 'max_error', 'peak_demand'], 0.0)"""
    mask = res.after(settle)
    e = res.error[mask]
    cpu = res.cpu_s[np.isfinite(res.cpu_s)]     # the compiled loop does not measure each step's CPU time
    return {"rms_error": float(np.sqrt(np.mean(e ** 2))), "max_error": float(e.max()),
            "peak_force": float(np.abs(res.forces).max()), "peak_demand": float(np.abs(res.demand).max()),
            "saturated_s": float(res.saturated.sum() / res.rate),
            "solve_median": float(np.median(res.solve_s)), "solve_p99": float(np.percentile(res.solve_s, 99)),
            "cpu_median": float(np.median(cpu)) if len(cpu) else math.nan,
            "cpu_p99": float(np.percentile(cpu, 99)) if len(cpu) else math.nan}
