"""The ``simulate`` API: one call from an initial pose to a trajectory of any registered mechanism
(:func:`pmdyn.formulations.extended.models`: the SRSPM, the 6-RSS, ...) in any of its formulations.

Examples
--------
>>> from pmdyn.simulation import simulate
>>> traj = simulate([0, 0, 0.3, 0, 0, 0], model="six-rss", t_end=0.05, samples=5)
>>> traj.columns[:7], traj.legs.shape
(('x', 'y', 'z', 'c1', 'c2', 'c3', 'theta_1'), (6, 6))
>>> bool(traj.pose[-1, 2] < 0.3)
True
"""

from __future__ import annotations

import io
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .. import validation as check
from ..errors import Interrupted, ParameterError, SimulationError
from ..files import write_atomic, write_provenance, write_table
from .. import ode as _ode
from ..formulations.registry import specification
from ..ode import integrate
from .compiled import available as in_gsl
from .compiled import integrate as integrate_in_gsl

#: More output samples than this would take gigabytes (the state, pose, legs and energy of every one).
MAX_SAMPLES = 10**7
#: The integration methods, by name (the one list: :data:`pmdyn.ode.METHODS`).
METHODS = tuple(_ode.METHODS)
# every SRSPM formulation by name: the extended space mapped to task / actuator space (Ch. 5) and the
# classical configuration-, actuator- and task-space models (Ch. 2, 4); another model's are its
# specification's (:func:`formulations`)
def __getattr__(name):
    if name == "FORMULATIONS":          # the SRSPM's formulations, found through the registry
        return formulations()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def formulations(model=None) -> dict:
    """The formulations of a model by name (``{"ecs-task": class, ...}``; the SRSPM's: :data:`FORMULATIONS`).

    >>> sorted(formulations("six-rss"))
    ['ecs-actuator', 'ecs-task']

    Examples
    --------
    >>> sorted(formulations("3rpr"))
    ['ecs-actuator', 'ecs-task']
    """
    return {name: ctor for name, (ctor, _) in _constructors(specification(model)).items()}


def _constructors(spec) -> dict:
    """{name: (class, bound arguments)} of a specification's formulations: its own classes (bound to it
    already) or the generic ones (:data:`pmdyn.formulations.extended.FORMULATIONS`), which take it first."""
    if spec.formulations:
        return {name: (cls, ()) for name, cls in spec.formulations.items()}
    from ..formulations.extended import FORMULATIONS as generic
    return {name: (cls, (spec,)) for name, cls in generic.items()}


@dataclass
class Trajectory:
    """A simulated motion sampled at the output times.

    Attributes: ``t`` (K,) s; ``pose`` (K, n_x) the task coordinates (for a platform: its centre in m and
    Cayley parameters); ``legs`` (K, n_a) the actuated coordinates (the SRSPM's leg lengths in m, the 6-RSS's
    crank angles in rad; alias ``actuators``); ``energy`` (K,) total mechanical energy (J); ``state`` the
    integrated state of the formulation; ``checks`` (K, 3) the thesis's e1, e2, e3 (if requested); ``status``
    "ok", "stopped" (e.g. a singular configuration) or "interrupted" (Ctrl-C) with ``message``; integration
    statistics; ``model`` and ``columns``, the names of the task and actuated coordinates in the CSV.

    Examples
    --------
    >>> import pmdyn
    >>> traj = pmdyn.simulate([0.05, -0.05, 0.1], model="3rpr", t_end=0.02, samples=2)
    >>> type(traj).__name__, traj.t.tolist(), traj.pose.shape, traj.columns[:4]
    ('Trajectory', [0.0, 0.01, 0.02], (3, 3), ('x', 'y', 'alpha', 'rho_1'))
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
    model: str | None = None      # a registered model's name; None: the default model (its columns too)
    columns: tuple | None = None
    params: object = field(default=None, repr=False, compare=False)   # the parameter set (for the provenance)

    def __post_init__(self):
        if self.model is None:
            self.model = specification(None).name
        if self.columns is None:
            self.columns = tuple(csv_header(self.model)[1:-1])

    @property
    def header(self):
        """The CSV columns: ``["t", *columns, "energy"]``."""
        return ["t", *self.columns, "energy"]

    @property
    def actuators(self):
        """The actuated coordinates (K, n_a), same as ``legs``."""
        return self.legs

    @property
    def delta_energy_percent(self):
        """e4 of the thesis: 100 (E(t) - E(0)) / E(0)."""
        return 100.0 * (self.energy - self.energy[0]) / self.energy[0]

    def write_csv(self, fh):
        """Write the CSV to an open text file (see :meth:`to_csv`): plain CSV, header and numbers only."""
        write_table(fh, self.header, np.column_stack([self.t, self.pose, self.legs, self.energy]))

    def provenance(self, **extra) -> dict:
        """What describes the run, for its provenance file: model, formulation, parameter fingerprint,
        settings, status ("ok", "stopped", "interrupted"), stop reason, rows, timings, columns; ``extra``
        (e.g. the command line) added."""
        requested = self.settings.get("samples")
        record = {"kind": "simulation", "model": self.model, "formulation": self.formulation,
                  "method": self.method, "parameters": self._parameters(), "settings": dict(self.settings),
                  "status": self.status, "stop_reason": None if self.status == "ok" else " ".join(self.message.split()),
                  "rows": len(self.t), "rows_requested": None if requested is None else requested + 1,
                  "t_last": float(self.t[-1]) if len(self.t) else None,
                  "timings": {"integration_s": self.seconds, "nfev": self.nfev, "nsteps": self.nsteps,
                              "nrejected": self.nrejected},
                  "columns": self.header}
        record.update(extra)
        return record

    def _parameters(self):
        if self.params is None:
            return None
        from .parameters import fingerprint
        return {"class": type(self.params).__name__, "sha256": fingerprint(specification(self.model), self.params)}

    def to_csv(self, path, provenance=True, **extra):
        """Write the columns :attr:`header` to ``path`` atomically (a failed write keeps the previous file),
        complete or partial alike, and (``provenance``) :meth:`provenance` with ``extra`` to ``<path>.json``
        beside it, atomically too. Returns the provenance file's path (or None)."""
        write_atomic(path, self.write_csv, newline="")
        return write_provenance(path, self.provenance(**extra)) if provenance else None


def read_csv(path):
    """Read a trajectory CSV written by :meth:`Trajectory.to_csv` (or by ``pmdyn track``): returns a dict of
    column arrays. Lines starting with ``#`` (the marks of files written by older versions) are skipped.

    Examples
    --------
    >>> import io, os, tempfile, pmdyn
    >>> traj = pmdyn.simulate([0.05, -0.05, 0.1], model="3rpr", t_end=0.02, samples=2)
    >>> path = os.path.join(tempfile.mkdtemp(), "run.csv")
    >>> _ = traj.to_csv(path)
    >>> columns = read_csv(path)
    >>> columns["t"].tolist(), bool((columns["x"] == traj.pose[:, 0]).all())
    ([0.0, 0.01, 0.02], True)
    """
    with open(path, newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    names = lines[0].strip().split(",") if lines else csv_header()
    data = np.loadtxt(io.StringIO("".join(lines[1:])), delimiter=",", ndmin=2).reshape(-1, len(names))
    return {name: data[:, i] for i, name in enumerate(names)}


def csv_header(model=None) -> list:
    """The CSV columns of a model's trajectories: ``["t", task coordinates, actuated coordinates, "energy"]``
    (the default model's for None).

    Examples
    --------
    >>> csv_header("3rpr")
    ['t', 'x', 'y', 'alpha', 'rho_1', 'rho_2', 'rho_3', 'energy']
    """
    spec = specification(model)
    return ["t", *spec.task_columns, *spec.actuator_columns, "energy"]


def make_formulation(name="ecs-task", params=None, backend=None, compiled=True, model=None):
    """The formulation object (its right-hand side, initial state, checks) of the given name and model.

    ``compiled=False`` selects the numpy path of a formulation that also has a compiled right-hand side
    (``ecs-task``); the others have only one path.

    >>> from pmdyn.simulation import make_formulation
    >>> make_formulation("ecs-task", model="six-rss").n_indep
    6

    Examples
    --------
    >>> form = make_formulation("ecs-task", model="3rpr")
    >>> type(form).__name__, form.n_indep
    ('TaskSpace', 3)
    """
    spec = specification(model)
    table = _constructors(spec)
    check.choice(name, "formulation", table)
    return _build(table[name], spec.check_parameters(params), backend, compiled)


def _build(constructor, params, backend, compiled):
    """A formulation from its (class, bound arguments) and checked parameters."""
    cls, bound = constructor
    if getattr(cls, "compiled", None) is not None:          # a TaskSpace: it has a compiled path
        return cls(*bound, params, backend=backend, compiled=compiled)
    return cls(*bound, params, backend=backend)


#: Formulations that :func:`simulate` built, kept for its next call with the same model, formulation, parameter
#: set, backend and path: building one takes about a quarter of a millisecond, a tenth of a short compiled run.
#: Only immutable parameter sets are keys. A call takes its formulation out while it runs, so nested and concurrent calls never share one; the last
#: KEPT keys are kept, at most two formulations each.
_BUILT: OrderedDict = OrderedDict()
_BUILT_LOCK = threading.Lock()
KEPT = 8


def _kept_key(spec, name, params, backend, compiled):
    """The key under which a formulation is kept, or None for a parameter set that could change under it (only
    a frozen dataclass with a hash is a key: pmdyn's parameter sets are, and their arrays are read-only)."""
    if not getattr(getattr(type(params), "__dataclass_params__", None), "frozen", False):
        return None
    key = (spec, name, params, backend, compiled)
    try:
        hash(key)
    except TypeError:
        return None
    return key


def _take(spec, name, constructor, params, backend, compiled):
    """(key, formulation): a kept one, reset (no warm start, no inputs), or a new one."""
    key = _kept_key(spec, name, params, backend, compiled)
    if key is None:
        return None, _build(constructor, params, backend, compiled)
    with _BUILT_LOCK:
        kept = _BUILT.get(key)
        form = kept.pop() if kept else None
    if form is None:
        return key, _build(constructor, params, backend, compiled)
    form.reset()
    if hasattr(form, "inputs"):
        form.inputs = np.zeros(form.n_inputs)
    return key, form


def _give_back(key, form):
    if key is None:
        return
    with _BUILT_LOCK:
        kept = _BUILT.setdefault(key, [])
        _BUILT.move_to_end(key)
        if len(kept) < 2:
            kept.append(form)
        while len(_BUILT) > KEPT:
            _BUILT.popitem(last=False)


def _sizes(form):
    """(number of task coordinates, number of actuated coordinates) of a formulation's outputs."""
    return form.n_task, form.n_actuated


def sample_outputs(form, t, Y, x0, checks=False):
    """The outputs of each row of an integrated state: ``(rows, pose, legs, energy, checks)`` with ``pose``
    (rows, n_x) the task coordinates, ``legs`` (rows, n_a) the actuated ones, ``energy`` (rows,) J and
    ``checks`` (rows, 3) the thesis's e1, e2, e3 (None unless ``checks``). The formulation is restarted at
    ``x0`` first (a tracker on its initial branch). ``rows < len(t)`` after a Ctrl-C while sampling (the rows
    done are kept)."""
    K = len(t)
    n_x, n_a = _sizes(form)
    pose, legs, energy = np.zeros((K, n_x)), np.zeros((K, n_a)), np.zeros(K)
    chk = np.zeros((K, 3)) if checks else None
    form.reset(x0)                                    # restart a tracker on the initial branch
    k = 0
    try:
        for k in range(K):
            q, qd, _ = form.expand(Y[k], t[k])
            pose[k], legs[k] = form.pose(q), form.legs(q)
            kin, pot = form.model.energy(q, qd, form.p)
            energy[k] = kin + pot
            if checks:
                chk[k] = form.checks(t[k], Y[k])[:3]
    except KeyboardInterrupt:                         # keep the rows done: the caller reports the interrupt
        return k, pose[:k], legs[:k], energy[:k], None if chk is None else chk[:k]
    return K, pose, legs, energy, chk


def simulate(x0, xdot0=None, *, model=None, formulation="ecs-task", t_end=1.0, samples=100, method="rkf45",
             rtol=1e-6, atol=1e-6, h0=None, params=None, checks=False, backend=None, dt=None,
             compiled=True, inputs=None) -> Trajectory:
    """Simulate a mechanism (free, or with constant ``inputs``) from task coordinates x0 (for a platform: its centre in m and
    Cayley parameters) with rates xdot0.

    Parameters
    ----------
    x0, xdot0 : the initial task coordinates and their rates (default at rest)
    model : a registered model name ("srspm", "six-rss", ..., :func:`pmdyn.formulations.extended.models`) or a
        :class:`~pmdyn.formulations.extended.Specification`; default
        :func:`~pmdyn.formulations.registry.default_model` (the thesis's SRSPM)
    formulation : "ecs-task" (extended space mapped to task space), "ecs-actuator" and, for the SRSPM,
        "configuration", "actuator" or "task" (see :func:`formulations`)
    t_end : float, s; samples : number of output intervals (outputs at k t_end / samples, plus t = 0)
    method : "rkf45" (GSL semantics, the thesis's C++ solver), "dop853" (high accuracy) or "rk4" (needs dt)
    rtol, atol : tolerances of the adaptive methods; h0 : initial step of rkf45 (s)
    params : the model's parameter set (default: its thesis values)
    checks : also compute e1, e2, e3 at every output
    inputs : constant actuator inputs applied during the run (the model's ``inputs``: the SRSPM's leg forces in
        N, the 6-RSS's motor torques in N m); default none (a free motion). Formulations with inputs only
        (the extended-space ones).
    compiled : use the compiled right-hand side where the formulation has one (``ecs-task`` with a C
        compiler); False selects its numpy path (same results to rounding, for comparisons). With GSL's
        headers and libraries, ``method="rkf45"`` runs every formulation's right-hand side in C under GSL's own
        driver, with the outputs sampled in C too (:mod:`pmdyn.simulation.compiled`); without them, the Python
        port :func:`pmdyn.ode.rkf45`. A Ctrl-C during a run in C takes effect when it returns (no partial rows)

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> import pmdyn
    >>> traj = pmdyn.simulate([0, 0, 1.1, 0, 0, 0], t_end=0.1, samples=10)
    >>> traj.pose.shape, traj.header[7]
    ((11, 6), 'l1')

    Raises
    ------
    InputError (a ParameterError)
        For an invalid argument, named in the message (``xdot0[2] must be finite``), before any work.
    SimulationError
        When the run stops early (e.g. a singular configuration); ``.partial`` is the Trajectory so far.
        :class:`~pmdyn.errors.IntegrationError` when the integration makes no progress (collapsing step
        size, step budget); :class:`~pmdyn.errors.Interrupted` (also a KeyboardInterrupt) on Ctrl-C.
    """
    check.choice(method, "method", METHODS)
    spec = specification(model)                      # looked up once; the parameters checked once
    table = _constructors(spec)
    check.choice(formulation, "formulation", table)
    params = spec.check_parameters(params)
    t_end = check.number(t_end, "t_end", low=0.0, low_open=True, unit="s")
    samples = check.count(samples, "samples", maximum=MAX_SAMPLES)
    x0 = check.task(x0, "x0", spec.task_columns)
    if xdot0 is not None:
        xdot0 = check.task(xdot0, "xdot0", spec.task_columns, 1)
    checks, compiled = check.flag(checks, "checks"), check.flag(compiled, "compiled")
    if method == "rk4":
        if dt is None:
            raise ParameterError("method 'rk4' needs a fixed step dt (s)")
        dt = check.number(dt, "dt", low=0.0, low_open=True, unit="s")
        if h0 is not None:
            raise check.InputError("h0 applies only to method 'rkf45' (rk4 steps with dt)", argument="h0")
    else:
        if dt is not None:
            raise check.InputError(f"dt applies only to method 'rk4'; {method} chooses its own steps from rtol and "
                                   "atol", argument="dt")
        if h0 is not None and method != "rkf45":
            raise check.InputError(f"h0 applies only to method 'rkf45'; {method} chooses its first step itself",
                                   argument="h0")
        if h0 is not None:
            h0 = check.number(h0, "h0", low=0.0, low_open=True, unit="s")
        rtol, atol = check.tolerances(rtol, atol, float(np.max(np.abs(x0))))   # the state's scale: the pose's
    key, form = _take(spec, formulation, table[formulation], params, backend, compiled)
    try:
        return _run(spec, form, formulation, params, x0, xdot0, t_end, samples, method, rtol, atol, h0, dt, checks,
                    compiled, inputs)
    finally:
        _give_back(key, form)


def _run(spec, form, formulation, params, x0, xdot0, t_end, samples, method, rtol, atol, h0, dt, checks, compiled,
         inputs):
    """The run of :func:`simulate` on its checked arguments and formulation."""
    if inputs is not None:
        if not hasattr(form, "inputs"):
            raise check.InputError(f"formulation {formulation!r} takes no inputs", argument="inputs")
        form.inputs = check.vector(inputs, "inputs", form.n_inputs)
    y0 = form.initial_state(x0, xdot0)
    t_eval = np.linspace(0.0, t_end, samples + 1)
    opts = {}
    if method == "rkf45":
        opts = dict(rtol=rtol, atol=atol, h0=h0 if h0 is not None else 1e-6)
    elif method == "dop853":
        opts = dict(rtol=rtol, atol=atol)
    else:
        opts = dict(dt=dt)
    settings = dict(x0=x0.tolist(), xdot0=None if xdot0 is None else xdot0.tolist(), t_end=t_end,
                    **({} if inputs is None else {"inputs": form.inputs.tolist()}),
                    samples=samples, method=method, **{k: v for k, v in opts.items()})
    in_c = method == "rkf45" and compiled and in_gsl(form)   # GSL's driver with the outputs generated in C
    samples_c = None
    t0 = time.perf_counter()
    try:
        if in_c:
            sol, samples_c = integrate_in_gsl(form, y0, t_eval, samples=not checks, **opts)
        else:
            sol = integrate(form.rhs_unchecked, (0.0, t_end), y0, method=method, t_eval=t_eval, **opts)
        status, message = "ok", sol.message
    except Interrupted as exc:
        sol, status, message, failure = exc.partial, "interrupted", str(exc), exc
    except SimulationError as exc:
        sol, status, message, failure = exc.partial, "stopped", str(exc), exc
        samples_c = getattr(sol, "samples", None)
    except KeyboardInterrupt as exc:                 # outside the stepping loop: nothing integrated yet
        raise Interrupted("interrupted before the integration started", partial=None) from exc
    else:
        failure = None
    seconds = time.perf_counter() - t0
    if samples_c is not None:
        n_x, n_a = _sizes(form)
        rows, chk = len(sol.t), None
        pose, legs, energy = samples_c[:, :n_x], samples_c[:, n_x:n_x + n_a], samples_c[:, n_x + n_a]
    else:
        rows, pose, legs, energy, chk = sample_outputs(form, sol.t, sol.y, x0, checks)
    if rows < len(sol.t):                            # Ctrl-C while sampling: keep the rows done
        status, message = "interrupted", f"interrupted while sampling the outputs, after t = {sol.t[rows - 1]:.6g} s" \
            if rows else "interrupted while sampling the outputs"
        failure = Interrupted(message)
    traj = Trajectory(sol.t[:rows], pose, legs, energy, sol.y[:rows], formulation, method, status, message,
                      sol.nfev, sol.nsteps, sol.nrejected, seconds, chk, settings, spec.name,
                      spec.task_columns + spec.actuator_columns, params)
    if failure is not None:
        kind = Interrupted if status == "interrupted" else type(failure) if isinstance(failure, SimulationError) \
            else SimulationError
        err = kind(message, partial=traj, cause=failure.cause)
        for attr in ("time", "step", "tolerance"):   # IntegrationError's context
            if hasattr(failure, attr):
                setattr(err, attr, getattr(failure, attr))
        raise err from failure
    return traj
