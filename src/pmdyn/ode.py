"""ODE integrators: GSL-compatible RKF45, scipy's DOP853 and fixed-step RK4.

The thesis' C++ simulations integrated the equations of motion with GSL's
``gsl_odeiv2_driver`` (stepper ``gsl_odeiv2_step_rkf45``, control
``gsl_odeiv2_control_y_new``), calling ``gsl_odeiv2_driver_apply`` once for each
of 100 equally spaced output times.  :func:`rkf45` re-implements that stack
(stepper, standard control, ``gsl_odeiv2_evolve_apply`` and the driver) rule for
rule, so that it takes the same steps and produces the same outputs as GSL up to
floating-point rounding.  :func:`dop853` is the high-accuracy mode (scipy's
Dormand–Prince 8(5,3)), :func:`rk4` the classical fixed-step Runge–Kutta method
used for comparisons with other codes, and :func:`integrate` dispatches by name.

Conventions shared by all methods
---------------------------------
* ``f(t, y) -> ydot``: ``t`` is a float (s), ``y`` a 1-D float array of shape
  ``(n,)`` in the units of the state; ``ydot`` is array-like of shape ``(n,)`` in
  state units per second.  The arrays passed to ``f`` are fresh (or never
  modified afterwards), so ``f`` may keep references to them, but ``f`` must not
  modify them in place.
* Output times: with ``t_eval=None`` the outputs are the thesis' 100 equally
  spaced times ``t_k = t0 + k (t1 - t0)/100``, ``k = 1..100``.  The returned
  :class:`Solution` always starts with the initial point ``(t0, y0)`` as its first
  row, followed by one row per output time, so it holds the full trajectory
  (101 rows by default).  A user ``t_eval`` whose leading entries equal ``t0`` is
  not duplicated: those entries are represented by the initial row.
* Failures (``f`` raising, ``f`` returning NaN/inf, step-size underflow, step
  limits) raise :class:`pmdyn.errors.SimulationError` whose ``partial`` is a
  :class:`Solution` with every output row completed so far (``status ==
  "stopped"``) and whose ``cause`` is the original exception, if any.

This module sits below kinematics, formulations, simulation and control (its older path
``pmdyn.simulation.integrators`` is the same module).

Examples
--------
>>> import numpy as np
>>> from pmdyn.ode import integrate
>>> sol = integrate(lambda t, y: -y, (0.0, 1.0), [1.0], method="dop853", t_eval=[1.0], rtol=1e-10, atol=1e-12)
>>> bool(abs(sol.y[-1, 0] - np.exp(-1.0)) < 1e-9)
True
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from fractions import Fraction as _Fr
from typing import Callable

import numpy as np

from pmdyn.codegen.progress import ticker
from pmdyn.errors import IntegrationError, Interrupted, SimulationError
from pmdyn.validation import tolerances

__all__ = [
    "Solution",
    "rkf45",
    "dop853",
    "rk4",
    "rk4_step",
    "integrate",
    "METHODS",
    "RKF45_A",
    "RKF45_B4",
    "RKF45_B5",
    "RKF45_C",
    "RKF45_E",
    "RKF45_TABLEAU",
]

RHS = Callable[[float, np.ndarray], np.ndarray]

_DBL_MIN = sys.float_info.min


# --------------------------------------------------------------------------------------
# Result type
# --------------------------------------------------------------------------------------
@dataclass
class Solution:
    """Trajectory returned by the integrators.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Output times (s).  ``t[0]`` is the initial time ``t_span[0]``.
    y : ndarray, shape (K, n)
        States at the output times (units of the state vector); ``y[0]`` is ``y0``.
    nfev : int
        Number of calls of the right-hand side ``f``.
    nsteps : int
        Number of accepted steps.
    nrejected : int
        Number of rejected step attempts (always 0 for :func:`rk4`).
    status : str
        ``"ok"`` when every output time was reached, ``"stopped"`` for the partial
        solution attached to a :class:`~pmdyn.errors.SimulationError`.
    message : str
        Human-readable description of how the integration ended.
    method : str
        Name of the integrator that produced the solution.

    Examples
    --------
    >>> sol = rk4(lambda t, y: 0 * y + 1.0, (0.0, 1.0), [0.0], dt=0.5, t_eval=[0.0, 1.0])
    >>> sol.y[:, 0].tolist(), sol.success
    ([0.0, 1.0], True)
    """

    t: np.ndarray
    y: np.ndarray
    nfev: int = 0
    nsteps: int = 0
    nrejected: int = 0
    status: str = "ok"
    message: str = ""
    method: str = ""

    @property
    def success(self) -> bool:
        """True when the integration reached the last output time."""
        return self.status == "ok"


# --------------------------------------------------------------------------------------
# Runge–Kutta–Fehlberg 4(5) tableau, exactly as GSL's ode-initval2/rkf45.c uses it
# --------------------------------------------------------------------------------------
#: Exact Butcher tableau of RKF45 (fractions): ``c`` nodes, ``A`` stage matrix,
#: ``b5`` weights of the propagated fifth-order solution, ``b4`` weights of the
#: embedded fourth-order solution, ``e = b5 - b4`` (GSL's ``ec``, error estimate).
RKF45_TABLEAU = {
    "c": (_Fr(0), _Fr(1, 4), _Fr(3, 8), _Fr(12, 13), _Fr(1), _Fr(1, 2)),
    "A": (
        (),
        (_Fr(1, 4),),
        (_Fr(3, 32), _Fr(9, 32)),
        (_Fr(1932, 2197), _Fr(-7200, 2197), _Fr(7296, 2197)),
        (_Fr(439, 216), _Fr(-8), _Fr(3680, 513), _Fr(-845, 4104)),
        (_Fr(-8, 27), _Fr(2), _Fr(-3544, 2565), _Fr(1859, 4104), _Fr(-11, 40)),
    ),
    "b5": (_Fr(16, 135), _Fr(0), _Fr(6656, 12825), _Fr(28561, 56430), _Fr(-9, 50), _Fr(2, 55)),
    "b4": (_Fr(25, 216), _Fr(0), _Fr(1408, 2565), _Fr(2197, 4104), _Fr(-1, 5), _Fr(0)),
    "e": (_Fr(1, 360), _Fr(0), _Fr(-128, 4275), _Fr(-2197, 75240), _Fr(1, 50), _Fr(2, 55)),
}

#: Float versions (each entry is the correctly rounded double of the fraction, which is
#: what GSL's ``p.0 / q.0`` constant expressions evaluate to).
RKF45_C = np.array([float(x) for x in RKF45_TABLEAU["c"]])
RKF45_A = np.zeros((6, 6))
for _i, _row in enumerate(RKF45_TABLEAU["A"]):
    RKF45_A[_i, : len(_row)] = [float(x) for x in _row]
RKF45_B5 = np.array([float(x) for x in RKF45_TABLEAU["b5"]])
RKF45_B4 = np.array([float(x) for x in RKF45_TABLEAU["b4"]])
RKF45_E = np.array([float(x) for x in RKF45_TABLEAU["e"]])

#: Order passed by GSL's rkf45 stepper to the step-size control (``rkf45_order`` = 5).
_RKF45_ORDER = 5


# --------------------------------------------------------------------------------------
# Shared helpers
# --------------------------------------------------------------------------------------
def _initial_state(y0) -> np.ndarray:
    y = np.array(y0, dtype=float, copy=True)
    if y.ndim == 0:
        y = y.reshape(1)
    if y.ndim != 1 or y.size == 0:
        raise ValueError(f"y0 must be a non-empty 1-D array, got shape {np.shape(y0)}")
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        raise ValueError(f"y0 is not finite (component {bad} = {y[bad]})")
    return y


def _output_times(t_span, t_eval) -> tuple[float, float, np.ndarray]:
    """Return ``t0``, direction sign and the array of output times (initial time first)."""
    if len(t_span) != 2:
        raise ValueError(f"t_span must be (t0, t1), got {t_span!r}")
    t0, t1 = float(t_span[0]), float(t_span[1])
    if not (math.isfinite(t0) and math.isfinite(t1)) or t0 == t1:
        raise ValueError(f"t_span must be two distinct finite times, got ({t0}, {t1})")
    sign = 1.0 if t1 > t0 else -1.0
    if t_eval is None:
        dt = t1 - t0
        # Same expression as the thesis' t_k = k t_end / 100 (with t0 added, exact for t0 = 0).
        outs = [t0 + (k * dt) / 100.0 for k in range(1, 101)]
    else:
        te = np.asarray(t_eval, dtype=float)
        if te.ndim != 1:
            raise ValueError("t_eval must be a 1-D array of times")
        if not np.all(np.isfinite(te)):
            raise ValueError("t_eval contains non-finite times")
        if te.size and np.any(sign * np.diff(te) < 0):
            raise ValueError("t_eval must be monotonic in the direction of integration")
        lo, hi = min(t0, t1), max(t0, t1)
        if te.size and (te.min() < lo or te.max() > hi):
            raise ValueError(f"t_eval must lie within t_span = ({t0}, {t1})")
        start = 0
        while start < te.size and te[start] == t0:
            start += 1
        outs = te[start:].tolist()
    times = np.empty(len(outs) + 1)
    times[0] = t0
    times[1:] = outs
    return t0, sign, times


def _first_nonfinite(arr: np.ndarray) -> int | None:
    bad = np.flatnonzero(~np.isfinite(arr))
    return int(bad[0]) if bad.size else None


class _ShapeError(ValueError):
    """f returned an array of the wrong shape (a usage error, raised as is)."""


def _check_rhs_shape(k1, n: int, t: float) -> np.ndarray:
    k1 = np.asarray(k1, dtype=float)
    if k1.shape != (n,):
        raise _ShapeError(f"f(t, y) must return an array of shape ({n},), got shape {k1.shape} at t = {t!r}")
    return k1


class _NonFinite(Exception):
    """Internal: f returned a non-finite value."""

    def __init__(self, t: float, index: int, value: float):
        super().__init__(t, index, value)
        self.t, self.index, self.value = t, index, value


def _nonfinite_message(method: str, t: float, index: int, value: float) -> str:
    return (
        f"{method}: right-hand side returned a non-finite value ({float(value)!r}) in component {index} "
        f"at t = {float(t)!r}"
    )


def _raise_failure(message: str, method: str, T, Y, rows: int, nfev: int, nsteps: int, nrej: int,
                   cause: BaseException | None = None, kind=SimulationError, **context):
    partial = Solution(
        t=np.array(T[:rows], copy=True),
        y=np.array(Y[:rows], copy=True),
        nfev=nfev,
        nsteps=nsteps,
        nrejected=nrej,
        status="stopped",
        message=message,
        method=method,
    )
    err = kind(message, partial=partial, cause=cause, **context)
    if cause is not None:
        raise err from cause
    raise err from None  # hide the internal exception used to leave the stepping loop


def _interrupt_message(method: str, t: float) -> str:
    return f"{method}: interrupted at t = {float(t)!r}"


def _rhs_failure_message(method: str, exc: BaseException, t_call: float, t_last: float) -> str:
    return (
        f"{method}: right-hand side raised {type(exc).__name__} at t = {float(t_call)!r} "
        f"(last accepted state at t = {float(t_last)!r}): {exc}"
    )


def fail(method: str, T, Y, rows: int, counts, *, exc: BaseException | None = None, message: str | None = None,
         context: dict | None = None, t_call: float = math.nan, t_last: float = math.nan):
    """The one failure path of every integrator (:func:`rkf45`, :func:`dop853`, :func:`rk4`) and of GSL's
    driver (:mod:`pmdyn.simulation.compiled`): raise the named error with the rows done as ``partial``.

    ``exc`` -- what left the stepping loop: a right-hand side that returned a non-finite value
    (:class:`~pmdyn.errors.SimulationError`), Ctrl-C (:class:`~pmdyn.errors.Interrupted`, also a
    KeyboardInterrupt), any other exception of the right-hand side (SimulationError with it as the cause); a
    wrongly shaped result of ``f`` (a usage error) and other BaseExceptions are raised as they are.
    ``message`` -- an integrator-side failure: with ``context`` (time, step, tolerance) an
    :class:`~pmdyn.errors.IntegrationError`, else a SimulationError. ``counts`` is (nfev, nsteps, nrejected);
    ``t_call`` the time of the failing call of ``f``, ``t_last`` the last accepted time."""
    cause, kind = None, SimulationError
    if exc is not None:
        if isinstance(exc, _NonFinite):
            message = _nonfinite_message(method, exc.t, exc.index, exc.value)
        elif isinstance(exc, KeyboardInterrupt):
            message, cause, kind = _interrupt_message(method, t_last), exc, Interrupted
        elif isinstance(exc, Exception) and not isinstance(exc, _ShapeError):
            message, cause = _rhs_failure_message(method, exc, t_call, t_last), exc
        else:
            raise exc
    elif context is not None:
        kind = IntegrationError
    _raise_failure(message, method, T, Y, rows, *counts, cause, kind, **(context or {}))


#: The messages of the integrators' failures (:func:`fail`): a right-hand side that raised, and one that
#: returned a non-finite value.
rhs_failure_message = _rhs_failure_message
nonfinite_message = _nonfinite_message


def collapse_message(method, h, t, span, steps, rtol, atol) -> str:
    """A step size that stayed collapsed (:data:`COLLAPSE`) for ``steps`` steps (the :class:`_Watch`, in
    Python or C)."""
    return (f"{method}: no progress: the step size collapsed to h = {abs(h):.3g} s at t = {t!r} (below "
            f"{COLLAPSE:g} of the time span {span:g} s for {steps} steps); the tolerance "
            f"({_tolerance_text(rtol, atol)}) cannot be met there: the state may be at or near a singularity, or the tolerance may be too tight")


def budget_message(method, n, ta, t, h, tb, max_steps, rtol, atol) -> str:
    """``n`` steps that took the solution only from ``ta`` to ``t``: the projected count far over ``max_steps``."""
    done = abs(t - ta) / abs(tb - ta)
    need = n / done if done > 0 else math.inf
    return (f"{method}: no progress: {n} steps took the solution only from t = {ta!r} to t = {t!r} "
            f"(h = {abs(h):.3g} s), so reaching t = {tb!r} would take about {need:.3g} steps, far over max_steps = "
            f"{max_steps}; the tolerance ({_tolerance_text(rtol, atol)}) cannot be met at a reasonable cost from "
            "this state")


def underflow_message(method, t, h=None) -> str:
    """GSL evolve's GSL_FAILURE: a rejected step that cannot shrink further."""
    step = "" if h is None else f"h = {h!r}; "
    return (f"{method}: step size underflow at t = {t!r}: the error tolerance cannot be met ({step}GSL evolve "
            "returns GSL_FAILURE)")


def maxiter_message(method, max_steps, ta, tb, t) -> str:
    """GSL's driver GSL_EMAXITER: more than ``max_steps`` steps in one output interval."""
    return (f"{method}: exceeded max_steps = {max_steps} steps between outputs t = {ta!r} and t = {tb!r} "
            f"(reached t = {t!r}; GSL_EMAXITER)")


def hmin_message(method, t, h=None, hmin=None) -> str:
    """GSL's driver GSL_ENOPROG: the step size fell below hmin."""
    size = "" if h is None else f" |h| = {abs(h)!r}"
    below = "hmin" if hmin is None else f"hmin = {hmin!r}"
    return f"{method}: step size{size} fell below {below} at t = {t!r} (GSL_ENOPROG)"


def _tolerance_text(rtol, atol):
    return f"rtol = {rtol:.3g}, atol = {atol:.3g}"


#: Accepted steps between two looks of the :class:`_Watch` (progress line, stall and budget checks).
WATCH_EVERY = 1000
#: A step size below this fraction of the time span counts as collapsed (checked every WATCH_EVERY steps) ...
COLLAPSE = 1e-12
#: ... and stops the run when it stays collapsed for this many steps. A run that approaches a singular pose
#: shrinks its steps to ~1e-15 s for some 10^4 steps before the right-hand side reports the singularity (the
#: SRSPM's actuator spaces with dop853 at 1e-12): that report, with the time and condition number, must win.
COLLAPSE_STEPS = 50_000
#: (steps, factor): after this many steps of one output interval (rkf45) or of the run (dop853), a projected
#: step count above factor * max_steps stops the run (no valid run comes near: they take thousands of steps).
BUDGETS = ((10_000, 100), (100_000, 10))


class _Watch:
    """Looks at a running integration every :data:`WATCH_EVERY` accepted steps: draws the progress line on a
    terminal, and stops a run that makes no progress -- a step size that stays below ``COLLAPSE`` times the
    time span for ``COLLAPSE_STEPS`` steps, or a projected step count far over ``max_steps`` (:data:`BUDGETS`).

    ``check`` returns (message, context) of a failure or None. Valid runs never reach the budget (they
    finish in far fewer steps), so their steps and outputs are unchanged."""

    def __init__(self, method, t0, t1, rtol, atol, max_steps):
        self.method, self.t0, self.t1 = method, t0, t1
        self.span = abs(t1 - t0)
        self.rtol, self.atol, self.max_steps = rtol, atol, max_steps
        self.tick = ticker(f"{method}: integrating")
        self.collapsed_at = None      # the step count at the first check that saw the step size collapsed

    def check(self, t, h, nsteps, ta, tb, n_interval):
        t, h = float(t), float(h)
        self.tick(f"{nsteps} steps, t = {t:.6g} of {self.t1:g} s, h = {abs(h):.3g} s")
        ctx = dict(time=float(t), step=float(abs(h)), tolerance=(self.rtol, self.atol))
        if abs(h) >= COLLAPSE * self.span:
            self.collapsed_at = None
        elif self.collapsed_at is None:
            self.collapsed_at = nsteps
        elif nsteps - self.collapsed_at >= COLLAPSE_STEPS:
            return collapse_message(self.method, h, t, self.span, nsteps - self.collapsed_at, self.rtol,
                                    self.atol), ctx
        factor = next((f for after, f in reversed(BUDGETS) if n_interval >= after), None)
        if self.max_steps and factor is not None:
            done = abs(t - ta) / abs(tb - ta)
            if done * factor * self.max_steps < n_interval:
                return budget_message(self.method, n_interval, ta, t, h, tb, self.max_steps, self.rtol,
                                      self.atol), ctx
        return None

    def close(self):
        self.tick.close()


# --------------------------------------------------------------------------------------
# RKF45 with GSL driver semantics
# --------------------------------------------------------------------------------------
def rkf45(
    f: RHS,
    t_span,
    y0,
    t_eval=None,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    h0: float = 1e-6,
    max_steps: int | None = 10**6,
    hmin: float = 0.0,
    hmax: float = math.inf,
    a_y: float = 1.0,
    a_dydt: float = 0.0,
    exact_rounding: bool = False,
) -> Solution:
    """Integrate ``y' = f(t, y)`` with Runge–Kutta–Fehlberg 4(5) exactly as GSL's driver does.

    Equivalent to ``d = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rkf45, h0,
    atol, rtol)`` followed by one ``gsl_odeiv2_driver_apply(d, &t, t_k, y)`` per output
    time ``t_k`` (GSL 2.x, ``ode-initval2``):

    * Stepper: six-stage Fehlberg tableau (:data:`RKF45_TABLEAU`); the **fifth-order**
      solution is propagated, the error estimate is ``h * sum(e_i k_i)`` with
      ``e = b5 - b4``.  Every attempt calls ``f`` six times: five stages and
      ``dydt_out = f(t + h, y_new)``; as in GSL 2.x's evolve, ``dydt_out`` of the accepted
      attempt is reused as ``k1`` of the next step (also across output times), and ``f`` is
      evaluated at ``(t0, y0)`` only once, so ``nfev = 1 + 6 (nsteps + nrejected)``.
    * Control (``gsl_odeiv2_control_standard``): ``D_i = atol + rtol (a_y |y_i| +
      a_dydt h |y'_i|)`` at the new point, ``r = max_i |err_i| / D_i`` (at least
      ``DBL_MIN``; NaN ratios are ignored as in ``GSL_MAX_DBL``).  If ``r > 1.1`` the step
      is rejected and ``h <- h max(0.9 r^(-1/5), 0.2)``; if ``r < 0.5`` the next step is
      ``h min(max(0.9 r^(-1/6), 1), 5)``; otherwise ``h`` is kept (order 5 as GSL's rkf45
      reports it).
    * Evolve: a rejected step is retried from the same point with the reduced ``h``; if the
      reduction does not shrink ``h`` or ``t + h`` equals ``t`` in floating point, the
      integration fails (step-size underflow).  A step that would pass ``t_k`` is clipped to
      land exactly on it, and the step size suggested after such a final (clipped) step is
      discarded: the ``h`` from before the clipped step is carried over to the next output
      interval.
    * Driver: after each accepted step ``|h|`` is capped at ``hmax``; if ``|h| < hmin`` the
      integration fails (GSL_ENOPROG); the step counter is reset for every output interval and
      GSL_EMAXITER is raised when it exceeds ``max_steps`` (GSL's ``n > nmax`` test, which
      fires on the ``max_steps + 2``-th accepted step of one interval).

    Parameters
    ----------
    f : callable
        ``f(t, y) -> ydot``; ``t`` in s, ``y`` shape ``(n,)``, ``ydot`` shape ``(n,)``
        in state units per second.
    t_span : (float, float)
        Initial and final time (s); ``t1 < t0`` integrates backwards.
    y0 : array_like, shape (n,)
        Initial state.
    t_eval : array_like, optional
        Output times (s), monotonic and inside ``t_span``.  Default: the thesis' 100
        equally spaced times ``t0 + k (t1 - t0)/100``, ``k = 1..100``.  The result always
        starts with the initial point (see module docstring).
    rtol, atol : float
        GSL's ``epsrel`` and ``epsabs`` (dimensionless and state units).
    h0 : float
        Initial step size ``hstart`` (s, > 0; the sign follows the direction of
        integration).
    max_steps : int or None
        GSL's ``nmax`` (per output interval); ``None`` or 0 means unlimited (GSL's default).
    hmin, hmax : float
        GSL's driver limits on ``|h|`` (s); defaults 0 and infinity as in GSL.
    a_y, a_dydt : float
        Weights of ``|y|`` and ``h|y'|`` in the tolerance (``y_new`` uses 1 and 0).
    exact_rounding : bool
        If True, form every stage input, ``y_new`` and the error estimate in the operation
        order of GSL's C code (separately rounded products, left-to-right sums, then
        ``h *`` and ``y +``), so that for a bitwise-identical ``f`` the whole run is
        bitwise identical to GSL's rkf45 as built for x86-64 (no FMA contraction).  This
        costs about 17 more numpy calls per attempt.  The default uses one BLAS dot product
        per stage; its ulp-level rounding differences shift the step sizes slightly (the
        error estimate is a cancellation-prone difference): for ``rtol = atol = 1e-6`` the
        step times agree with GSL to ~1e-11 relative, for 1e-10 to ~1e-8, while the
        accepted/rejected step counts and the outputs (to within the tolerance) agree.

    Returns
    -------
    Solution
        ``t`` shape ``(K,)`` (s), ``y`` shape ``(K, n)``, with the initial point first.

    Raises
    ------
    pmdyn.errors.SimulationError
        If ``f`` raises, returns NaN/inf, the step size underflows, ``|h|`` falls below
        ``hmin`` or ``max_steps`` is exceeded.  ``.partial`` holds the completed rows.
    ValueError
        For invalid arguments.

    Examples
    --------
    >>> import numpy as np
    >>> sol = rkf45(lambda t, y: -y, (0.0, 1.0), [1.0], t_eval=[0.0, 1.0], rtol=1e-10, atol=1e-12)
    >>> bool(abs(sol.y[-1, 0] - np.exp(-1.0)) < 1e-9), sol.status
    (True, 'ok')
    """
    method = "rkf45"
    t0, sign, T = _output_times(t_span, t_eval)
    y = _initial_state(y0)
    n = y.size
    rtol, atol = tolerances(rtol, atol, float(np.max(np.abs(y))))
    h0, hmin, hmax = float(h0), float(hmin), float(hmax)
    if a_y < 0 or a_dydt < 0:
        raise ValueError("a_y and a_dydt must be non-negative")
    if not (h0 > 0 and math.isfinite(h0)):
        raise ValueError(f"h0 must be a positive finite step size, got {h0}")
    hmin, hmax = abs(hmin), abs(hmax)
    if not (hmin <= h0 <= hmax):
        raise ValueError(f"hmin <= h0 <= hmax required, got hmin={hmin}, h0={h0}, hmax={hmax}")
    nmax = int(max_steps) if max_steps else 0
    if nmax < 0:
        raise ValueError("max_steps must be >= 0 (0 or None: unlimited)")
    plain_control = a_y == 1.0 and a_dydt == 0.0

    K = T.size
    Y = np.empty((K, n))
    Y[0] = y

    # Work array Z = [y, k1, ..., k6, dydt_out].  A stage input is one dot product
    # M[s] @ Z[:7] with M[s] = [1, h a_s1, ..., h a_s,s-1, 0, ...]; rows 5 and 6 of M give
    # y_new and err.  dydt_out = f(t + h, y_new) becomes k1 of the next step (GSL 2.x evolve
    # reuses it instead of re-evaluating f; only its very first step evaluates k1).
    Z = np.zeros((8, n))
    Z[0] = y
    Z7 = Z[:7]
    S = np.zeros((7, 7))
    S[:5, 1:] = RKF45_A[1:]
    S[5, 1:] = RKF45_B5
    S[6, 1:] = RKF45_E
    M = np.zeros((7, 7))
    M[:6, 0] = 1.0
    M_h, S_h = M[:, 1:], S[:, 1:]
    stage = (None, None, *(M[i].dot for i in range(5)))  # stage[s](Z7): the input of k_s, s = 2..6
    dYE = M[5:7].dot
    cs = (None, None, *(float(c) for c in RKF45_C[1:]))  # cs[s]: the time fraction of stage s
    mul, absolute, fmax_reduce = np.multiply, np.abs, np.fmax.reduce
    zflat = Z.reshape(-1)  # a view: summing it is the cheap non-finite test (NaN/inf propagate)
    add_reduce = np.add.reduce
    inv_ord, inv_ord1 = 1.0 / _RKF45_ORDER, 1.0 / (_RKF45_ORDER + 1.0)
    exact_rounding = bool(exact_rounding)
    if exact_rounding:
        # Bc[j] = column j of S (coefficient of k_{j+1} in every row), shaped for broadcasting.
        Bc = [np.ascontiguousarray(S[:, j + 1 : j + 2]) for j in range(6)]
        R = np.empty((7, n))
        Rt = np.empty((7, n))

    h_M = math.nan  # step size M was last scaled with
    h = sign * h0  # the driver's d->h, carried over between outputs
    t = t0
    nfev = nsteps = nrej = 0
    rows = 1
    tc = t0  # time of the current f call (for error messages)
    failed = None  # message of an integrator-side failure
    failed_ctx = {}  # its context (IntegrationError attributes)
    watch = _Watch(method, t0, float(T[-1]), rtol, atol, nmax)
    watch_next = WATCH_EVERY

    try:
        nfev += 1
        Z[1] = _check_rhs_shape(f(t, y), n, t)  # e->count == 0: evaluate dydt_in once
        for kout in range(1, K):
            t1 = float(T[kout])
            nint = 0  # the driver's d->n, reset at each gsl_odeiv2_driver_apply
            while sign * (t1 - t) > 0.0:
                # ---- gsl_odeiv2_evolve_apply (k1 = Z[1] is already known) --------------
                t_start = t
                dt = t1 - t_start
                hs = h
                while True:  # try_step
                    if (dt >= 0.0 and hs > dt) or (dt < 0.0 and hs < dt):
                        hs = dt
                        final = True
                    else:
                        final = False
                    # ---- rkf45_apply ------------------------------------------------------
                    if exact_rounding:
                        # GSL's operation order: R_s = ((b_s1 k1 + b_s2 k2) + ...), then
                        # y + h * R_s, each product and sum rounded separately.
                        yc = Z[0]
                        mul(Bc[0], Z[1], out=R)
                    elif hs != h_M:  # M = [1 | h S] for this step size
                        mul(S_h, hs, out=M_h)
                        h_M = hs
                    for s_ in range(2, 7):  # the stages k2..k6
                        tc = t_start + cs[s_] * hs
                        nfev += 1
                        if exact_rounding:
                            Z[s_] = f(tc, yc + hs * R[s_ - 2])
                            R += mul(Bc[s_ - 1], Z[s_], out=Rt)
                        else:
                            Z[s_] = f(tc, stage[s_](Z7))
                    if exact_rounding:
                        y_new = yc + hs * R[5]
                        err = hs * R[6]
                    else:
                        YE = dYE(Z7)
                        y_new, err = YE[0], YE[1]
                    tc = t_start + hs
                    nfev += 1
                    Z[7] = f(tc, y_new)  # dydt_out
                    if not math.isfinite(add_reduce(zflat)):
                        bad = _stage_nonfinite(Z, t_start, hs)
                        if bad is not None:
                            raise _NonFinite(*bad)
                    t_new = t1 if final else t_start + hs
                    # ---- std_control_hadjust ---------------------------------------------
                    if plain_control:
                        D = mul(absolute(y_new), rtol)
                    else:
                        D = a_y * absolute(y_new)
                        D += a_dydt * absolute(hs * Z[7])
                        D *= rtol
                    D += atol
                    ratio = absolute(err)
                    ratio /= D
                    rm = fmax_reduce(ratio).item()
                    rmax = rm if rm > _DBL_MIN else _DBL_MIN  # GSL_MAX_DBL ignores NaN
                    if rmax > 1.1:
                        r = 0.9 / rmax**inv_ord
                        if r < 0.2:
                            r = 0.2
                        h_new = r * hs
                        # evolve: retry only if h really decreased and t + h != t
                        if abs(h_new) < abs(hs) and (t_new + h_new) != t_new:
                            nrej += 1
                            hs = h_new
                            continue
                        nrej += 1  # rejected, and cannot be retried
                        failed = underflow_message(method, t_start, h_new)
                        break
                    elif rmax < 0.5:
                        r = 0.9 / rmax**inv_ord1
                        if r > 5.0:
                            r = 5.0
                        if r < 1.0:
                            r = 1.0
                        h_new = r * hs
                    else:
                        h_new = hs
                    break
                if failed is not None:
                    break
                # ---- accept ---------------------------------------------------------------
                y = y_new
                Z[0] = y_new
                Z[1] = Z[7]
                t = t_new
                nsteps += 1
                if not final:
                    h = h_new
                # ---- driver checks ------------------------------------------------------
                if nmax > 0 and nint > nmax:
                    failed = maxiter_message(method, nmax, float(T[kout - 1]), t1, t)
                    break
                if nsteps >= watch_next:
                    watch_next = nsteps + WATCH_EVERY
                    stall = watch.check(t, h, nsteps, float(T[kout - 1]), t1, nint)
                    if stall is not None:
                        failed, failed_ctx = stall
                        break
                if abs(h) > hmax:
                    h = sign * hmax
                if abs(h) < hmin:
                    failed = hmin_message(method, t, h, hmin)
                    break
                nint += 1
            if failed is not None:
                break
            Y[kout] = y
            rows = kout + 1
    except BaseException as exc:  # noqa: BLE001 - any failure of f stops the integration (fail() sorts it)
        fail(method, T, Y, rows, (nfev, nsteps, nrej), exc=exc, t_call=tc, t_last=t)
    finally:
        watch.close()
    if failed is not None:
        fail(method, T, Y, rows, (nfev, nsteps, nrej), message=failed, context=failed_ctx)
    return Solution(t=T, y=Y, nfev=nfev, nsteps=nsteps, nrejected=nrej, status="ok",
                    message="reached the last output time", method=method)


def _stage_nonfinite(Z: np.ndarray, t: float, h: float):
    """Locate the first non-finite derivative in Z = [y, k1..k6, dydt_out] (None if none).

    ``k1`` is reported at ``t`` (it is the previous step's ``dydt_out`` or the initial
    evaluation), ``k_s`` at its stage time and ``dydt_out`` at ``t + h``.
    """
    times = [t + float(c) * h for c in RKF45_C] + [t + h]
    for s in range(1, 8):
        bad = _first_nonfinite(Z[s])
        if bad is not None:
            return (times[s - 1], bad, float(Z[s, bad]))
    return None


# --------------------------------------------------------------------------------------
# DOP853 (scipy)
# --------------------------------------------------------------------------------------
def dop853(f: RHS, t_span, y0, t_eval=None, *, rtol: float = 1e-12, atol: float = 1e-12,
           first_step: float | None = None, max_step: float = math.inf,
           max_steps: int | None = 10**6) -> Solution:
    """High-accuracy integration with scipy's Dormand–Prince 8(5,3) (``method="DOP853"``).

    Uses :class:`scipy.integrate.DOP853` step by step (the same solver and dense output
    that ``solve_ivp(method="DOP853", t_eval=...)`` uses) so that the rows completed before
    a failure can be returned.  Output times that are not step end points are evaluated
    with the method's 7th-order dense output; the last output time is a step end point.

    Parameters
    ----------
    f, t_span, y0
        The right-hand side ``f(t, y) -> ydot``, the initial and final time (s) and the initial state, as
        :func:`rkf45` takes them.
    t_eval : array_like, optional
        Output times (s); default and initial-row convention as :func:`rkf45`.
    rtol, atol : float
        Relative (dimensionless) and absolute (state units) tolerances of scipy's
        mixed error norm.
    first_step, max_step : float, optional
        Initial and maximum step size (s), passed to scipy.
    max_steps : int or None
        Step budget: a run that after 100000 steps projects to more than ten times this many stops
        early with :class:`~pmdyn.errors.IntegrationError` (None: no budget).

    Returns
    -------
    Solution
        ``nrejected`` is derived from the count of ``f`` calls made while stepping
        (scipy's DOP853 makes ``n_stages = 12`` calls per attempt).

    Raises
    ------
    pmdyn.errors.SimulationError
        If ``f`` raises or returns NaN/inf, or scipy's solver fails (step size too small).

    Examples
    --------
    >>> import numpy as np
    >>> sol = dop853(lambda t, y: np.array([y[1], -y[0]]), (0.0, np.pi), [0.0, 1.0], rtol=1e-11, atol=1e-12)
    >>> bool(np.allclose(sol.y[-1], [0.0, -1.0], atol=1e-9))
    True
    """
    from scipy.integrate import DOP853

    method = "dop853"
    t0, sign, T = _output_times(t_span, t_eval)
    y = _initial_state(y0)
    rtol, atol = tolerances(rtol, atol, float(np.max(np.abs(y))))
    n = y.size
    K = T.size
    Y = np.empty((K, n))
    Y[0] = y
    calls = [0, t0]  # number of f calls, time of the last call

    def fun(t, yy):
        calls[0] += 1
        calls[1] = t
        v = np.array(f(t, yy), dtype=float)  # copy: f may reuse an output buffer
        if v.shape != (n,):
            raise _ShapeError(f"f(t, y) must return an array of shape ({n},), got shape {v.shape} at t = {float(t)!r}")
        if not math.isfinite(v.sum()):
            bad = _first_nonfinite(v)
            if bad is not None:
                raise _NonFinite(t, bad, float(v[bad]))
        return v

    rows = 1
    nsteps = nrej = 0
    t_last = t0
    failed = None
    failed_ctx = {}
    watch = _Watch(method, t0, float(T[-1]), rtol, atol, int(max_steps) if max_steps else 0)
    try:
        if K > 1:
            solver = DOP853(fun, t0, y, float(T[-1]), rtol=rtol, atol=atol,
                            first_step=first_step, max_step=max_step)
            stages = int(solver.n_stages)  # f calls per step attempt
            k = 1
            while k < K:
                before = calls[0]
                msg = solver.step()
                if solver.status == "failed":
                    failed = f"{method}: solver failed at t = {float(solver.t)!r}: {msg}"
                    break
                nsteps += 1
                nrej += max(0, round((calls[0] - before) / stages) - 1)
                t_last = t_new = solver.t
                if nsteps % WATCH_EVERY == 0:
                    stall = watch.check(t_new, solver.step_size or 0.0, nsteps, t0, float(T[-1]), nsteps)
                    if stall is not None:
                        failed, failed_ctx = stall
                        rows = k
                        break
                dense = None
                while k < K and sign * (T[k] - t_new) <= 0:
                    if T[k] == t_new:
                        Y[k] = solver.y
                    else:
                        if dense is None:
                            dense = solver.dense_output()
                        Y[k] = dense(T[k])
                    k += 1
                    rows = k
                if solver.status == "finished":
                    break
            if failed is None and rows < K:  # pragma: no cover - the solver ends exactly on T[-1]
                failed = f"{method}: solver stopped at t = {float(solver.t)!r} before the last output"
    except BaseException as exc:  # noqa: BLE001 - fail() sorts it
        fail(method, T, Y, rows, (calls[0], nsteps, nrej), exc=exc, t_call=calls[1], t_last=t_last)
    finally:
        watch.close()
    if failed is not None:
        fail(method, T, Y, rows, (calls[0], nsteps, nrej), message=failed, context=failed_ctx)
    return Solution(t=T, y=Y, nfev=calls[0], nsteps=nsteps, nrejected=nrej, status="ok",
                    message="reached the last output time", method=method)


# --------------------------------------------------------------------------------------
# Classical fixed-step RK4
# --------------------------------------------------------------------------------------
def rk4(f: RHS, t_span, y0, dt: float, t_eval=None) -> Solution:
    """Classical fourth-order Runge–Kutta method with a fixed step ``dt``.

    Each output interval ``[t_a, t_b]`` is divided into ``m = ceil(|t_b - t_a| / dt)``
    equal steps (``m`` is not increased by a rounding excess below ``1e-9 m``), so the
    steps never exceed ``dt`` (up to that relative ``1e-9``), equal ``dt`` when the
    interval is a multiple of it, and the last one lands exactly on ``t_b``.  Stage times
    inside an interval are ``t_a + i h`` (no accumulated round-off).

    Parameters
    ----------
    f, t_span, y0
        The right-hand side ``f(t, y) -> ydot``, the initial and final time (s) and the initial state, as
        :func:`rkf45` takes them.
    dt : float
        Step size (s, > 0; the sign follows the direction of integration).
    t_eval : array_like, optional
        Output times (s); default and initial-row convention as :func:`rkf45`.

    Returns
    -------
    Solution
        ``nfev = 4 nsteps``, ``nrejected = 0``.

    Raises
    ------
    pmdyn.errors.SimulationError
        If ``f`` raises or returns NaN/inf.

    Examples
    --------
    >>> import numpy as np
    >>> sol = rk4(lambda t, y: -y, (0.0, 1.0), [1.0], dt=0.01, t_eval=[0.0, 0.5, 1.0])
    >>> sol.nsteps, sol.nfev, bool(abs(sol.y[-1, 0] - np.exp(-1.0)) < 1e-9)
    (100, 400, True)
    """
    method = "rk4"
    t0, sign, T = _output_times(t_span, t_eval)
    y = _initial_state(y0)
    n = y.size
    dt = float(dt)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive finite step size, got {dt}")
    K = T.size
    Y = np.empty((K, n))
    Y[0] = y
    Kst = np.zeros((4, n))
    w = np.array([1.0, 2.0, 2.0, 1.0])
    wdot = w.dot
    nfev = nsteps = 0
    rows = 1
    t = tc = t0
    tick = ticker(f"{method}: integrating")
    try:
        for kout in range(1, K):
            tick(f"{nsteps} steps, t = {t:.6g} of {float(T[-1]):g} s")
            tb = float(T[kout])
            ta = t
            span = tb - ta
            ratio = abs(span) / dt
            m = max(1, math.ceil(ratio - 1e-9 * ratio)) if span != 0.0 else 0
            hh = span / m if m else 0.0
            half = 0.5 * hh
            sixth = hh / 6.0
            for i in range(m):
                ts = ta + i * hh
                tc = ts
                nfev += 1
                v = f(ts, y)
                Kst[0] = _check_rhs_shape(v, n, ts) if nsteps == 0 else v
                tc = ts + half
                nfev += 1
                Kst[1] = f(tc, y + half * Kst[0])
                nfev += 1
                Kst[2] = f(tc, y + half * Kst[1])
                tc = ta + (i + 1) * hh if i + 1 < m else tb
                nfev += 1
                Kst[3] = f(tc, y + hh * Kst[2])
                y_new = y + sixth * wdot(Kst)
                if not math.isfinite(y_new.sum()):
                    for s, ct in enumerate((ts, ts + half, ts + half, tc)):
                        bad = _first_nonfinite(Kst[s])
                        if bad is not None:
                            raise _NonFinite(ct, bad, float(Kst[s, bad]))
                    bad = _first_nonfinite(y_new)
                    if bad is not None:  # overflow of y itself
                        raise _NonFinite(tc, bad, float(y_new[bad]))
                y = y_new
                t = tc
                nsteps += 1
            t = tb
            Y[kout] = y
            rows = kout + 1
    except BaseException as exc:  # noqa: BLE001 - fail() sorts it
        fail(method, T, Y, rows, (nfev, nsteps, 0), exc=exc, t_call=tc, t_last=t)
    finally:
        tick.close()
    return Solution(t=T, y=Y, nfev=nfev, nsteps=nsteps, nrejected=0, status="ok",
                    message="reached the last output time", method=method)


def rk4_step(f: RHS, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of size ``h`` from ``(t, y)``, unchecked: the stepping primitive of the
    fixed-step loops that do something between steps (a held input, a renormalised quaternion, a
    projection, an output), where :func:`rk4` cannot be used.

    Parameters
    ----------
    f : callable
        ``f(t, y) -> ydot``.
    t : float
        Time at the start of the step (s).
    y : ndarray, shape (n,)
        State at ``t``.
    h : float
        Step size (s).

    Returns
    -------
    ndarray, shape (n,)
        The state at ``t + h``: ``y + h/6 (k1 + 2 k2 + 2 k3 + k4)``. Unlike :func:`rk4`, no check of
        finiteness or shape (the caller's loop owns them).

    Examples
    --------
    >>> import numpy as np
    >>> y = rk4_step(lambda t, y: -y, 0.0, np.array([1.0]), 0.1)
    >>> bool(abs(y[0] - np.exp(-0.1)) < 1e-6)
    True
    """
    k1 = f(t, y)
    k2 = f(t + h / 2, y + h / 2 * k1)
    k3 = f(t + h / 2, y + h / 2 * k2)
    k4 = f(t + h, y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


# --------------------------------------------------------------------------------------
# Dispatcher
# --------------------------------------------------------------------------------------
METHODS = {"rkf45": rkf45, "dop853": dop853, "rk4": rk4}


def integrate(f: RHS, t_span, y0, method: str = "rkf45", **options) -> Solution:
    """Integrate ``y' = f(t, y)`` with the named method.

    Parameters
    ----------
    f : callable
        ``f(t, y) -> ydot`` (``t`` in s, arrays of shape ``(n,)``).
    t_span : (float, float)
        Initial and final time (s).
    y0 : array_like, shape (n,)
        Initial state.
    method : {"rkf45", "dop853", "rk4"}
        Integrator; ``"rk4"`` requires the option ``dt`` (s).
    **options
        Keyword arguments of the chosen integrator (e.g. ``t_eval``, ``rtol``, ``atol``).

    Returns
    -------
    Solution

    Examples
    --------
    >>> sol = integrate(lambda t, y: -y, (0.0, 1.0), [1.0], method="rk4", dt=0.1, t_eval=[0.0, 1.0])
    >>> sol.method, sol.t.tolist(), sol.nsteps
    ('rk4', [0.0, 1.0], 10)
    """
    try:
        fn = METHODS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose one of {sorted(METHODS)}") from None
    if method == "rk4" and "dt" not in options:
        raise ValueError("method 'rk4' needs the fixed step size option dt (s)")
    return fn(f, t_span, y0, **options)
