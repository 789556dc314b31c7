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
from ..errors import SimulationError
from ..ode import (Solution, budget_message, collapse_message, fail, hmin_message, maxiter_message,
                   nonfinite_message, underflow_message)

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
    """Raise the error of a stopped C run through :func:`pmdyn.ode.fail`, worded as the Python integrator
    words it (the same message functions)."""
    code, status, t_last = r["code"], r["status"], r["t_last"]

    def failed(message, context=None):
        fail(METHOD, T, Y, rows, counts, message=message, context=context)
    if code == driver.NONFINITE:
        failed(nonfinite_message(METHOD, r["t_fail"], r["index"], r["value"]))
    if code > 0:                                  # the right-hand side's own code: its Python path words it
        try:
            form.rhs_unchecked(r["t_fail"], r["y_fail"])
        except Exception as exc:                  # noqa: BLE001 - the error the Python integrator would wrap
            fail(METHOD, T, Y, rows, counts, exc=exc, t_call=r["t_fail"], t_last=t_last)
        failed(f"{METHOD}: the compiled right-hand side failed (code {code}) at t = {r['t_fail']!r} but its Python "
               "path did not")
    if code == driver.SAMPLE_GUARD:               # an output row's closed form: the Python path words it too
        try:
            form.rhs_unchecked(r["t_fail"], Y[rows])
        except Exception as exc:                  # noqa: BLE001 - the error the Python integrator would wrap
            fail(METHOD, T, Y, rows, counts, exc=exc, t_call=r["t_fail"], t_last=t_last)
        failed(f"{METHOD}: the closed form of the outputs is not valid at t = {r['t_fail']!r} (guard {r['index']})")
    if code in (driver.NO_PROGRESS_COLLAPSE, driver.NO_PROGRESS_BUDGET):      # pmdyn.ode's watch, in C
        ta, t, h = r["t_fail"], t_last, abs(r["value"])
        context = dict(time=t, step=h, tolerance=(rtol, atol))
        if code == driver.NO_PROGRESS_COLLAPSE:
            failed(collapse_message(METHOD, h, t, abs(float(T[-1]) - float(T[0])), r["extra"], rtol, atol), context)
        tb = float(T[rows]) if rows < len(T) else float(T[-1])
        failed(budget_message(METHOD, r["index"], ta, t, h, tb, max_steps, rtol, atol), context)
    if status == driver.GSL_FAILURE:
        failed(underflow_message(METHOD, t_last), dict(time=t_last))
    if status == driver.GSL_EMAXITER:
        failed(maxiter_message(METHOD, max_steps, float(T[rows - 1]) if rows else float(T[0]),
                               float(T[min(rows, len(T) - 1)]), t_last), dict(time=t_last))
    if status == driver.GSL_ENOPROG:
        failed(hmin_message(METHOD, t_last), dict(time=t_last))
    failed(f"{METHOD}: GSL's driver stopped with status {status} at t = {t_last!r}")
