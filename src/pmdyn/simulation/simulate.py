"""The ``simulate`` API: one call from an initial pose to a trajectory of the SRSPM in any formulation."""

from __future__ import annotations

import csv
import inspect
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, SimulationError
from ..formulations import srspm as _extended
from ..formulations.srspm_classical import CLASSICAL
from ..mechanisms.srspm_parameters import SRSPMParameters
from .integrators import integrate

CSV_HEADER = ["t", "x", "y", "z", "c1", "c2", "c3", "l1", "l2", "l3", "l4", "l5", "l6", "energy"]
METHODS = ("rkf45", "dop853", "rk4")
# every SRSPM formulation by name: the extended space mapped to task / actuator space (Ch. 5) and the
# classical configuration-, actuator- and task-space models (Ch. 2, 4)
FORMULATIONS = {**_extended.FORMULATIONS, **CLASSICAL}


@dataclass
class Trajectory:
    """A simulated motion sampled at the output times.

    Attributes: ``t`` (K,) s; ``pose`` (K, 6) platform centre (m) and Cayley parameters; ``legs`` (K, 6)
    leg lengths (m); ``energy`` (K,) total mechanical energy (J); ``state`` (K, 12) the integrated state
    of the formulation; ``checks`` (K, 3) the thesis's e1, e2, e3 (if requested); ``status`` "ok" or
    "stopped" with ``message``; integration statistics.
    """

    t: np.ndarray
    pose: np.ndarray
    legs: np.ndarray
    energy: np.ndarray
    state: np.ndarray
    formulation: str
    method: str
    status: str = "ok"
    message: str = ""
    nfev: int = 0
    nsteps: int = 0
    nrejected: int = 0
    seconds: float = 0.0
    checks: np.ndarray | None = None
    settings: dict = field(default_factory=dict)

    @property
    def delta_energy_percent(self):
        """e4 of the thesis: 100 (E(t) - E(0)) / E(0)."""
        return 100.0 * (self.energy - self.energy[0]) / self.energy[0]

    def to_csv(self, path):
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_HEADER)
            for row in np.column_stack([self.t, self.pose, self.legs, self.energy]):
                w.writerow([repr(float(v)) for v in row])


def read_csv(path):
    """Read a trajectory CSV written by :meth:`Trajectory.to_csv`: returns a dict of column arrays."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(CSV_HEADER)}


def make_formulation(name="ecs-task", params=None, backend=None, compiled=True):
    """The formulation object (its right-hand side, initial state, checks) of the given name.

    ``compiled=False`` selects the numpy path of a formulation that also has a compiled right-hand side
    (``ecs-task``); the others have only one path."""
    if name not in FORMULATIONS:
        raise ParameterError(f"unknown formulation {name!r}; choose one of {sorted(FORMULATIONS)}")
    cls = FORMULATIONS[name]
    if "fast" in inspect.signature(cls.__init__).parameters:
        return cls(params, backend=backend, fast=compiled)
    return cls(params, backend=backend)


def _sample(form, t, Y, x0, checks):
    """Pose, legs, energy (and checks) at each output row."""
    K = len(t)
    pose, legs, energy = np.zeros((K, 6)), np.zeros((K, 6)), np.zeros(K)
    chk = np.zeros((K, 3)) if checks else None
    if hasattr(form, "_guess"):
        form.initial_state(x0)                        # restart the tracker on the initial branch
    for k in range(K):
        q, qd, _ = form.expand(Y[k], t[k])
        pose[k], legs[k] = form.pose(q), form.legs(q)
        kin, pot = form.model.energy(q, qd, form.p)
        energy[k] = kin + pot
        if checks:
            chk[k] = form.checks(t[k], Y[k])[:3]
    return pose, legs, energy, chk


def simulate(x0, xdot0=None, *, formulation="ecs-task", t_end=1.0, samples=100, method="rkf45",
             rtol=1e-6, atol=1e-6, h0=None, params: SRSPMParameters | None = None, checks=False,
             backend=None, dt=None, compiled=True) -> Trajectory:
    """Simulate the unforced SRSPM from pose x0 (m, Cayley parameters) with rates xdot0.

    Parameters
    ----------
    formulation : "ecs-task" (extended space mapped to task space), "ecs-actuator", "configuration",
        "actuator" or "task" (see :data:`FORMULATIONS`)
    t_end : float, s; samples : number of output intervals (outputs at k t_end / samples, plus t = 0)
    method : "rkf45" (GSL semantics, the thesis's C++ solver), "dop853" (high accuracy) or "rk4" (needs dt)
    rtol, atol : tolerances of the adaptive methods; h0 : initial step of rkf45 (s)
    checks : also compute e1, e2, e3 at every output
    compiled : use the compiled right-hand side where the formulation has one (``ecs-task`` with a C
        compiler); False selects its numpy path (same results to rounding, for comparisons)

    Raises
    ------
    SimulationError
        When the run stops early (e.g. a singular configuration); ``.partial`` is the Trajectory so far.
    """
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {METHODS}")
    if not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end must be a positive number of seconds, got {t_end}")
    if int(samples) < 1:
        raise ParameterError(f"samples must be >= 1, got {samples}")
    form = make_formulation(formulation, params, backend, compiled)
    x0 = np.asarray(x0, dtype=float)
    y0 = form.initial_state(x0, xdot0)
    t_eval = np.linspace(0.0, t_end, int(samples) + 1)
    opts = {}
    if method == "rkf45":
        opts = dict(rtol=rtol, atol=atol, h0=h0 if h0 is not None else 1e-6)
    elif method == "dop853":
        opts = dict(rtol=rtol, atol=atol)
    else:
        if dt is None:
            raise ParameterError("method 'rk4' needs a fixed step dt (s)")
        opts = dict(dt=dt)
    settings = dict(x0=x0.tolist(), xdot0=None if xdot0 is None else list(map(float, xdot0)), t_end=t_end,
                    samples=int(samples), method=method, **{k: v for k, v in opts.items()})
    t0 = time.perf_counter()
    try:
        sol = integrate(form.rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, **opts)
        status, message = "ok", sol.message
    except SimulationError as exc:
        sol, status, message = exc.partial, "stopped", str(exc)
        failure = exc
    else:
        failure = None
    seconds = time.perf_counter() - t0
    pose, legs, energy, chk = _sample(form, sol.t, sol.y, x0, checks)
    traj = Trajectory(sol.t, pose, legs, energy, sol.y, formulation, method, status, message, sol.nfev,
                      sol.nsteps, sol.nrejected, seconds, chk, settings)
    if failure is not None:
        raise SimulationError(message, partial=traj, cause=failure.cause) from failure
    return traj
