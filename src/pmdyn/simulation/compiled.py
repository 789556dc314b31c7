"""``simulate(method="rkf45")`` in C: GSL's driver around a formulation's compiled right-hand side, with its
per-output samples generated too (:mod:`pmdyn.codegen.driver`).

A formulation takes part by offering ``driver_rhs()`` -> (address, context) and ``driver_sampler()`` ->
(sampler, p, lim) (:class:`pmdyn.formulations.extended.TaskSpace`). The step sequence is GSL's, which
:func:`pmdyn.ode.rkf45` reproduces (the tests compare the two paths); a failure of the right-hand side is worded
by the formulation's own Python path at the state where the C one failed, so the same named
:mod:`pmdyn.errors` exception is raised at the same time and state, with the rows done as ``partial``.
"""

from __future__ import annotations

import numpy as np

from ..codegen import driver
from ..errors import IntegrationError, SimulationError
from ..ode import COLLAPSE, Solution, nonfinite_message, rhs_failure_message, stop

METHOD = "rkf45"
#: GSL's nmax per output interval, as :func:`pmdyn.ode.rkf45`'s default ``max_steps``
MAX_STEPS = 10**6


def available(form) -> bool:
    """Whether :func:`integrate` can run ``form`` (a compiled right-hand side and GSL's driver)."""
    getter = getattr(form, "driver_rhs", None)
    return getter is not None and getter() is not None and driver.library() is not None


def integrate(form, y0, t_eval, *, rtol, atol, h0, max_steps=MAX_STEPS, samples=True):
    """Integrate ``form`` from y0 through the output times t_eval with GSL's rkf45 driver.

    Returns the :class:`~pmdyn.ode.Solution` and the samples (K, n_pose + n_act + 1: pose, actuated
    coordinates, energy) of each output row, or None for the samples (``samples=False`` or no sample kernel).
    Raises like :func:`pmdyn.ode.rkf45`, with ``partial.samples`` the rows' samples."""
    lib = driver.library()
    address, ctx = form.driver_rhs()
    sampled = form.driver_sampler() if samples else None
    sampler, p, lim = sampled if sampled is not None else (None, None, None)
    T = np.asarray(t_eval, dtype=float)
    r = driver.run(lib, address, ctx, y0, T, h0, atol, rtol, max_steps, sampler, p, lim)
    sync = getattr(form, "driver_sync", None)
    if sync is not None:          # state the C side carried (e.g. a tracker's warm start) back to the form
        sync()
    rows, Y, out = r["rows"], r["y"], r["out"]
    convert = getattr(form, "driver_outputs", None)
    if out is not None and convert is not None:   # e.g. a pose that the formulation computes from q itself
        out = convert(out[:rows]) if rows else np.zeros((0, 0))
    counts = (r["nfev"], r["nsteps"], r["nrejected"])
    if r["status"] == driver.GSL_SUCCESS and rows == len(T):
        sol = Solution(t=T, y=Y, nfev=counts[0], nsteps=counts[1], nrejected=counts[2], status="ok",
                       message="reached the last output time", method=METHOD)
        return sol, out
    try:
        _fail(form, r, T, Y, rows, counts, max_steps, rtol, atol)
    except SimulationError as exc:
        if exc.partial is not None:
            exc.partial.samples = None if out is None else out[:rows].copy()
        raise


def _fail(form, r, T, Y, rows, counts, max_steps, rtol, atol):
    code, status, t_last = r["code"], r["status"], r["t_last"]
    if code == driver.NONFINITE:
        stop(nonfinite_message(METHOD, r["t_fail"], r["index"], r["value"]), METHOD, T, Y, rows, *counts)
    if code > 0:                                  # the right-hand side's own code: its Python path words it
        try:
            form.rhs_unchecked(r["t_fail"], r["y_fail"])
        except Exception as exc:                  # noqa: BLE001 - the error the Python integrator would wrap
            stop(rhs_failure_message(METHOD, exc, r["t_fail"], t_last), METHOD, T, Y, rows, *counts, exc)
        stop(f"{METHOD}: the compiled right-hand side failed (code {code}) at t = {r['t_fail']!r} but its Python "
             "path did not", METHOD, T, Y, rows, *counts)
    if code == driver.SAMPLE_GUARD:               # an output row's closed form: the Python path words it too
        try:
            form.rhs_unchecked(r["t_fail"], Y[rows])
        except Exception as exc:                  # noqa: BLE001 - the error the Python integrator would wrap
            stop(rhs_failure_message(METHOD, exc, r["t_fail"], t_last), METHOD, T, Y, rows, *counts, exc)
        stop(f"{METHOD}: the closed form of the outputs is not valid at t = {r['t_fail']!r} (guard {r['index']})",
             METHOD, T, Y, rows, *counts)
    if code in (driver.NO_PROGRESS_COLLAPSE, driver.NO_PROGRESS_BUDGET):      # pmdyn.ode's watch, in C
        ta, t, h = r["t_fail"], t_last, abs(r["value"])
        span = abs(float(T[-1]) - float(T[0]))
        tol = f"rtol = {rtol:.3g}, atol = {atol:.3g}"
        if code == driver.NO_PROGRESS_COLLAPSE:
            why = (f"{METHOD}: no progress: the step size collapsed to h = {h:.3g} s at t = {t!r} (below "
                   f"{COLLAPSE:g} of the time span {span:g} s for {r['extra']} steps); the tolerance ({tol}) cannot be "
                   "met there: the state may be at or near a singularity, or the tolerance may be too tight")
        else:
            tb = float(T[rows]) if rows < len(T) else float(T[-1])
            n_int = r["index"]
            done = abs(t - ta) / abs(tb - ta)
            need = n_int / done if done > 0 else float("inf")
            why = (f"{METHOD}: no progress: {n_int} steps took the solution only from t = {ta!r} to t = {t!r} "
                   f"(h = {h:.3g} s), so reaching t = {tb!r} would take about {need:.3g} steps, far over max_steps = "
                   f"{max_steps}; the tolerance ({tol}) cannot be met at a reasonable cost from this state")
        stop(why, METHOD, T, Y, rows, *counts, None, IntegrationError, time=t, step=h, tolerance=(rtol, atol))
    interval = (f"between outputs t = {float(T[rows - 1])!r} and t = {float(T[min(rows, len(T) - 1)])!r}"
                if rows else "")
    if status == driver.GSL_FAILURE:
        stop(f"{METHOD}: step size underflow at t = {t_last!r}: the error tolerance cannot be met (GSL evolve "
             "returns GSL_FAILURE)", METHOD, T, Y, rows, *counts, None, IntegrationError, time=t_last)
    if status == driver.GSL_EMAXITER:
        stop(f"{METHOD}: exceeded max_steps = {max_steps} steps {interval} (reached t = {t_last!r}; GSL_EMAXITER)",
             METHOD, T, Y, rows, *counts, None, IntegrationError, time=t_last)
    if status == driver.GSL_ENOPROG:
        stop(f"{METHOD}: the step size fell below hmin at t = {t_last!r} (GSL_ENOPROG)", METHOD, T, Y, rows,
             *counts, None, IntegrationError, time=t_last)
    stop(f"{METHOD}: GSL's driver stopped with status {status} at t = {t_last!r}", METHOD, T, Y, rows, *counts)
