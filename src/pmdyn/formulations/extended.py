"""The extended-configuration-space (ECS) dynamics of any parallel manipulator, mapped to independent coordinates.

A mechanism enters through a :class:`Specification`: its extended description (coordinates, bodies,
constraints, inputs), which of its coordinates are the task coordinates and which are actuated, the symbolic
closed-form inverse kinematics of the other coordinates with its guards, and its parameter values and run-time
limits. Every size (coordinates, constraints, task and actuator dimensions, inputs) comes from the description.

* :class:`TaskSpace` (thesis Sec. 5.2): state (x, xdot), x the task coordinates. The other coordinates come
  from the closed-form IK at every call, the velocities from qdot = S xdot with S = [I; -J_eta,y^-1 J_eta,x]
  (Eq. 5.6), J_eta,y block diagonal when the legs decouple (:class:`~pmdyn.formulations.constrained.BlockSolver`).
  With a C compiler its right-hand side and inverse dynamics are one generated C function each
  (:func:`task_kernel`, :mod:`pmdyn.codegen.reduced`); its numpy path is the reference the tests compare with.
* :class:`ActuatorSpace` (thesis Sec. 5.3): state (theta, thetadot), the actuated coordinates. The others come
  from Newton-Raphson root tracking on the constraints, warm-started from the last call.
* :class:`ActuatorKinematics`: the actuated coordinates, their first and second time derivatives and
  J = d theta / dx at a task state, generated from the closed-form IK by forward-mode jets
  (:func:`pmdyn.symbolic.inverse.jets`): the actuator-space kinematics of the controllers.

The specifications of the shipped mechanisms are registered by name (:func:`models`, :func:`specification`);
:func:`register` adds another.

Examples
--------
>>> from pmdyn.formulations.extended import models, specification
>>> {"six-rss", "srspm"} <= set(models())
True
>>> spec = specification("six-rss")
>>> spec.task, spec.actuated[:2]
(('x', 'y', 'z', 'c1', 'c2', 'c3'), ('theta_1', 'theta_2'))
"""

from __future__ import annotations

import ctypes
import importlib
import weakref
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import sympy as sp

from .. import validation as check
from ..codegen import keys
from ..codegen.driver import actuated, sample_kernel, tracked
from ..codegen.kernel import generate
from ..codegen.model import Model
from ..codegen.reduced import BLOCK_SINGULAR, FORCE_MAP_SINGULAR, GUARD, NOT_SPD, ReducedKernel, generate_reduced
from ..description.mechanism import Mechanism
from ..errors import KinematicsError, ParameterError, SingularityError
from ..kinematics.tracking import newton
from ..symbolic.inverse import inverse_dynamics_system, jets
from .constrained import COND_LIMIT, Formulation, Projection, consistency, solve_spd

__all__ = ["Specification", "register", "specification", "models", "extended_model", "task_inverse_system",
           "task_kernel", "TaskSpace", "ActuatorSpace", "ActuatorKinematics", "FORMULATIONS"]

def _no_limits():
    return ()


def _no_limit_values(params):
    return np.zeros(0)


_DEFAULTS: dict = {}       # id(specification) -> (specification, its default parameter set)
_VECTORS = weakref.WeakKeyDictionary()    # parameter set -> {model key: its run-time parameter vector}


@dataclass(frozen=True, eq=False)
class Specification:
    """What the generic extended-space formulations need of one mechanism.

    Parameters
    ----------
    name : str
        The model's name (``pmdyn simulate --model NAME``), e.g. ``"srspm"``.
    title : str
        One line for listings, e.g. ``"semi-regular Stewart platform (6-UPS)"``.
    mechanism : callable
        ``mechanism(**options) -> Mechanism``: the extended description (all coordinates, the constraints,
        the inputs and the generalised forces they apply).
    task, actuated : tuple of str
        Names of the task coordinates (the independent coordinates of :class:`TaskSpace`) and of the actuated
        coordinates (those of :class:`ActuatorSpace`), as in the description.
    inverse_kinematics : callable
        ``inverse_kinematics() -> (values, guards)``: every coordinate that is not a task coordinate as a
        sympy expression in the task coordinates and the parameters, and a list of ``(leg, reason,
        expression)`` positive exactly where the map is valid.
    parameters : type
        The parameter class (``params`` arguments are checked against it).
    parameter_values : callable
        ``parameter_values(params) -> {symbol name: value}`` for every parameter symbol of the description.
    limits, limit_values : callable
        The run-time limit symbols of the guards (``limits() -> tuple of Symbols``) and their values
        (``limit_values(params) -> array``); default none.
    configuration : callable, optional
        ``configuration(params, x) -> q``: a numeric closed-form IK of all coordinates (to word its errors
        in the mechanism's terms); default: the generated closed form of ``inverse_kinematics``.
    columns : tuple of str, optional
        Output column names of (task coordinates..., actuated coordinates...); default their names.
    inputs, input_unit : str
        What the inputs are called and their unit, e.g. ``"forces"``, ``"N"`` or ``"torques"``, ``"N m"``.
    defaults : callable, optional
        ``defaults() -> params``, the default parameter set; default ``parameters.thesis()``.
    formulations : dict
        Extra formulations by name (e.g. the SRSPM's classical ones); default the generic ``ecs-task`` and
        ``ecs-actuator`` (:data:`FORMULATIONS`).
    home : tuple, optional
        A valid pose of the task coordinates, away from singularities (where scenes are drawn and the
        references of :func:`pmdyn.control.study.reference` are centred); default zeros.
    workspace : tuple, optional
        ``(centre, half-widths)`` of the task-coordinate box that those references fill; default derived from
        ``home`` and the reach of the inverse kinematics (:func:`pmdyn.control.workspace.workspace`).
    units : tuple of str, optional
        The unit of each task and actuated coordinate (``"m"``, ``"rad"``, ``"1"``); default derived from the
        description (:func:`pmdyn.control.workspace.units`).

    Task coordinates named ``x, y, z, c1, c2, c3`` are checked as a platform pose; any others by their names.
    To add a mechanism, build its ``Specification`` and :func:`register` it: ``simulate(model=name)``, the
    ``pmdyn`` command, :class:`~pmdyn.control.tracking.ComputedTorque` and
    :func:`~pmdyn.viz.mechanism.mechanism_scene` then accept it.

    Examples
    --------
    >>> from pmdyn.formulations.extended import specification
    >>> spec = specification("3rpr")
    >>> spec.task_columns, spec.actuator_columns, spec.inputs
    (('x', 'y', 'alpha'), ('rho_1', 'rho_2', 'rho_3'), 'forces')
    """

    name: str
    title: str
    mechanism: Callable[..., Mechanism]
    task: tuple
    actuated: tuple
    inverse_kinematics: Callable[[], tuple]
    parameters: type
    parameter_values: Callable[[object], dict]
    limits: Callable[[], tuple] = _no_limits
    limit_values: Callable[[object], np.ndarray] = _no_limit_values
    configuration: Callable | None = None
    columns: tuple | None = None
    inputs: str = "forces"
    input_unit: str = "N"
    defaults: Callable | None = None
    formulations: dict = field(default_factory=dict)
    home: tuple | None = None
    workspace: tuple | None = None
    units: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "task", tuple(self.task))
        object.__setattr__(self, "actuated", tuple(self.actuated))
        if self.columns is not None and len(self.columns) != len(self.task) + len(self.actuated):
            raise ParameterError(f"model {self.name!r}: {len(self.columns)} column names for "
                                 f"{len(self.task)} task and {len(self.actuated)} actuated coordinates")

    @property
    def task_columns(self):
        """Output names of the task coordinates."""
        return tuple(self.columns[:len(self.task)]) if self.columns else self.task

    @property
    def actuator_columns(self):
        """Output names of the actuated coordinates."""
        return tuple(self.columns[len(self.task):]) if self.columns else self.actuated

    def default_parameters(self):
        """The mechanism's default parameter set (``defaults()``, else ``parameters.thesis()``), built once per
        specification (the parameter sets are immutable)."""
        memo = _DEFAULTS.get(id(self))
        if memo is None or memo[0] is not self:
            memo = (self, self.defaults() if self.defaults is not None else self.parameters.thesis())
            _DEFAULTS[id(self)] = memo
        return memo[1]

    def check_parameters(self, params):
        """``params`` or the default set; raises :class:`~pmdyn.errors.ParameterError` for a wrong type."""
        if params is None:
            return self.default_parameters()
        if not isinstance(params, self.parameters):
            raise ParameterError(f"params must be {self.parameters.__name__} (the parameters of model {self.name!r}, "
                                 f"or None for its default), got {type(params).__name__}")
        return params

    def indices(self, mechanism: Mechanism):
        """(task indices, actuated indices) of the coordinates in ``mechanism``."""
        names = [c.name for c in mechanism.coordinates]
        missing = [c for c in self.task + self.actuated if c not in names]
        if missing:
            raise ParameterError(f"model {self.name!r}: no coordinate(s) {missing} in {mechanism.name!r}")
        return [names.index(c) for c in self.task], [names.index(c) for c in self.actuated]


# ---- registry -------------------------------------------------------------------------------------------
_BUILTIN = {"srspm": "pmdyn.formulations.srspm", "six-rss": "pmdyn.formulations.six_rss",
            "3rpr": "pmdyn.formulations.three_rpr"}
_REGISTRY: dict = {}


def parameter_vector(model: Model, spec: Specification, params):
    """The run-time parameter vector of ``params`` for ``model`` (a new array; computed once per parameter set)."""
    try:
        by_model = _VECTORS.setdefault(params, {})
    except TypeError:                      # a parameter set that cannot be weakly referenced: no memo
        return model.parameters(spec.parameter_values(params))
    if model.key not in by_model:
        by_model[model.key] = model.parameters(spec.parameter_values(params))
    return by_model[model.key].copy()


def register(spec: Specification, replace=False):
    """Add a mechanism's specification to the registry (:func:`models`); returns it.

    Examples
    --------
    >>> from pmdyn.formulations.extended import register, specification
    >>> register(specification("srspm")) is specification("srspm")
    True
    """
    if not isinstance(spec, Specification):
        raise ParameterError(f"register needs a Specification, got {type(spec).__name__}")
    known = _REGISTRY.get(spec.name)
    if known is not None and known is not spec and not replace:
        raise ParameterError(f"a model named {spec.name!r} is registered already (replace=True overrides it)")
    _REGISTRY[spec.name] = spec
    return spec


def specification(model) -> Specification:
    """The :class:`Specification` of a model name (see :func:`models`), or ``model`` itself if it is one.

    Examples
    --------
    >>> from pmdyn.formulations.extended import specification
    >>> specification("srspm").actuated
    ('l_1', 'l_2', 'l_3', 'l_4', 'l_5', 'l_6')
    """
    if isinstance(model, Specification):
        return model
    if model in _BUILTIN and model not in _REGISTRY:
        importlib.import_module(_BUILTIN[model])           # registers itself
    if model not in _REGISTRY:
        check.choice(model, "model", sorted(set(_BUILTIN) | set(_REGISTRY)))
    return _REGISTRY[model]


def models() -> dict:
    """Every registered model: {name: :class:`Specification`} (the shipped ones loaded on first call).

    Examples
    --------
    >>> from pmdyn.formulations.extended import models
    >>> models()["srspm"].title
    'semi-regular Stewart platform manipulator (6-UPS)'
    """
    for name in _BUILTIN:
        specification(name)
    return dict(sorted(_REGISTRY.items()))


_MODELS = {}      # (the description's fingerprint, backend) -> its Model


def extended_model(spec, backend=None, **options) -> Model:
    """The generated model of a specification's description (kernels loaded once per process, backend and
    description ``options``, e.g. the 6-RSS's ``coupler``).

    Examples
    --------
    >>> model = extended_model("3rpr")
    >>> model.n, model.k
    (9, 6)
    """
    spec = specification(spec)
    built = []

    def fingerprint():
        built.append(spec.mechanism(**options))
        return built[0].fingerprint()
    # the description's content, not the model's name (fingerprinted once per builder and options)
    key = (keys.once_per_callable(spec.mechanism, sorted(options.items()), fingerprint), backend or "default")
    if key not in _MODELS:
        _MODELS[key] = Model(built[0] if built else spec.mechanism(**options), backend=backend)
    return _MODELS[key]


# ---- the symbolic inverse dynamics and the compiled right-hand side -------------------------------------
def _blocks(projection: Projection):
    solver = projection.solver
    if not solver.batched:
        return [(list(map(int, r)), list(map(int, projection.dep[c]))) for r, c in solver.blocks]
    block_cols = projection.dep[solver.block_cols]
    return [(list(map(int, r)), list(map(int, c))) for r, c in zip(solver.block_rows, block_cols)]


def task_inverse_system(model: Model, projection: Projection, inverse_kinematics):
    """The symbolic inverse dynamics H u = r of the ECS mapped to task space (:mod:`pmdyn.symbolic.inverse`):
    (prologue, H, r, dets, tau, xd symbols, xdd symbols), from the model's derivation and the closed-form IK
    (``inverse_kinematics()`` returns (values, guards), :class:`Specification`)."""
    mech = model.mechanism
    B = sp.Matrix(mech.forces).jacobian(sp.Matrix(mech.inputs))
    if B.free_symbols:
        raise ValueError("the inverse dynamics needs forces linear in the inputs with constant coefficients")
    values, _ = inverse_kinematics()
    qdd = [sp.Symbol(f"{c.name}_dd", real=True) for c in mech.coordinates]
    indep = list(map(int, projection.indep))
    prologue, H, r, dets, tau = inverse_dynamics_system(model.dynamics, values, indep, _blocks(projection), B, qdd)
    speeds = mech.speeds()
    return prologue, H, r, dets, tau, [speeds[i] for i in indep], [qdd[i] for i in indep]


_REDUCED = {}      # content key of the inputs (keys.key) -> the loaded ReducedKernel (or None)


def task_kernel(model: Model, projection: Projection, inverse_kinematics, limits=(), cond_limit=COND_LIMIT):
    """The compiled ECS -> task-space right-hand side and inverse dynamics of the model
    (:mod:`pmdyn.codegen.reduced`): the symbolic closed-form IK, the model's constraint Jacobian and dynamics
    and the per-leg block reduction in one C function, with the inverse dynamics of
    :func:`task_inverse_system`. ``limits``: the run-time symbols of the IK's guards. None without a C backend.
    Each call returns its own buffers (parameters, inputs) on the one loaded library, which is kept per process
    under its content key (every IK value and guard, the projection, the limits, ``cond_limit``, the model:
    :func:`pmdyn.codegen.reduced.generate_reduced`)."""
    limits = tuple(limits)
    solver = projection.solver
    content = keys.key("task-kernel", [model.key, model.kernel.kind, keys.ik_fingerprint(inverse_kinematics),
                                       list(map(int, projection.indep)), list(map(int, projection.dep)),
                                       solver.block_rows.tolist() if solver.batched else None, list(limits),
                                       float(cond_limit)])
    if content in _REDUCED:
        kern = _REDUCED[content]
        return None if kern is None else ReducedKernel(kern.entry, kern.meta)
    mech = model.mechanism
    values, guards = inverse_kinematics()
    index = {c: i for i, c in enumerate(mech.coordinates)}
    mapping = [(index[c], e) for c, e in values.items()]
    solver = projection.solver
    indep = list(map(int, projection.indep))
    if not solver.batched:
        raise ValueError(f"{mech.name}: the compiled path needs equal square blocks of J_y (one per leg)")

    def inverse():
        prologue, H, r, dets, _, xd, xdd = task_inverse_system(model, projection, inverse_kinematics)
        return prologue, H, r, dets, xd, xdd

    kern = _REDUCED[content] = generate_reduced(
        f"{mech.name}-task-rhs", model.key, mapping, [(f"leg {i} {why}", e) for i, why, e in guards],
        [mech.coordinates[i] for i in indep], mech.parameters, limits, q_symbols=mech.coordinates,
        qd_symbols=mech.speeds(), u_symbols=mech.inputs, jacobian=lambda: model.dynamics.J,
        dynamics=model.dynamics_outputs, n=mech.n, indep=indep, backend=model.kernel.kind,
        block_rows=solver.block_rows, block_cols=projection.dep[solver.block_cols], inverse=inverse,
        inverse_key=keys.sources(__name__, "pmdyn.symbolic.inverse"), cond_limit=cond_limit)
    return kern


_SAMPLERS = {}     # content key of the sampler (keys.key) -> its Sampler


def closed_form_rates(values, x, xd, prefix="_cfr"):
    """Every coordinate's closed form and its rate along the closed form's expression graph (forward mode, first
    order): ``(definitions, {coordinate: value}, {coordinate: rate})`` for ``values`` {coordinate: expression in
    x}, x moving with the rates xd; each node w of the CSE graph gets w_1 = sum dw/da a_1."""
    coords = list(values)
    subs, reduced = sp.cse([values[c] for c in coords], symbols=sp.numbered_symbols(prefix), order="canonical")
    rate = dict(zip(x, xd))

    def first(f):
        args = sorted((a for a in f.free_symbols if a in rate), key=sp.default_sort_key)
        return sp.Add(*[sp.diff(f, a) * rate[a] for a in args])

    defs = []
    for w, f in subs:
        w1 = sp.Symbol(f"{w.name}_1", real=True)
        defs += [(w, f), (w1, first(f))]
        rate[w] = w1
    return defs, dict(zip(coords, reduced)), {c: first(e) for c, e in zip(coords, reduced)}


def task_sampler(model: Model, projection: Projection, inverse_kinematics, task_index, actuated_index, limits=()):
    """The outputs of the ECS -> task space at one output row in C (:class:`pmdyn.codegen.driver.Sampler`): every
    coordinate and its rate at (x, xdot) from the closed-form IK (:func:`closed_form_rates`), then the model's
    energy kernel; the task and actuated coordinates are picked from q. None without a C backend."""
    limits = tuple(limits)
    indep, task_index, actuated_index = (list(map(int, a)) for a in (projection.indep, task_index, actuated_index))
    content = keys.key("task-sample", [model.key, keys.ik_fingerprint(inverse_kinematics), indep, task_index,
                                       actuated_index, list(limits)], generators=(__name__, "pmdyn.codegen.driver"))
    key = (content, model.kernel.kind)
    if key not in _SAMPLERS:
        mech = model.mechanism
        q, qd = list(mech.coordinates), list(mech.speeds())
        x, xd = [q[i] for i in indep], [qd[i] for i in indep]
        memo = {}

        def outputs():
            values, guards = inverse_kinematics()
            memo["defs"], value, rate = closed_form_rates(values, x, xd)
            q_out = [value.get(c, c) for c in q]
            qd_out = [rate.get(c, s) for c, s in zip(q, qd)]
            return [("q", sp.Matrix(q_out), False), ("qd", sp.Matrix(qd_out), False),
                    ("guard", sp.Matrix([e for _, _, e in guards]), False)]

        _SAMPLERS[key] = sample_kernel(
            content, f"{mech.name}-task-sample", x, xd,
            mech.parameters, limits, outputs, lambda: memo["defs"], model.energy_kernel, mech.n, task_index,
            actuated_index,
            backend=model.kernel.kind)
    return _SAMPLERS[key]


# ---- generated closed forms: the coordinates and the actuator kinematics at a task state -----------------
class ActuatorKinematics:
    """The actuated coordinates of a mechanism at a task state, generated from its closed-form IK.

    ``(theta, thetadot, thetaddot, J) = kin(x, xdot, xddot)`` with J = d theta / dx: the values, first and second
    time derivatives come from forward-mode jets along the closed form's expression graph
    (:func:`pmdyn.symbolic.inverse.jets`), J from its derivative; ``xddot=None`` gives thetaddot = Jdot xdot.
    Also :meth:`coordinates`: every coordinate q at the task coordinates x. One generated kernel each
    (compiled C where available), evaluated with the run-time parameters and limits.

    A guard of the IK that fails raises :class:`~pmdyn.errors.KinematicsError` naming the leg and the reason.

    Examples
    --------
    >>> from pmdyn.formulations.extended import ActuatorKinematics
    >>> kin = ActuatorKinematics("srspm")
    >>> th, thd, thdd, J = kin([0, 0, 1.1, 0, 0, 0], [0, 0, 0.1, 0, 0, 0])
    >>> th.shape, J.shape, bool((thd > 0).all())         # rising: every leg extends
    ((6,), (6, 6), True)
    """

    def __init__(self, spec, params=None, backend=None, model: Model | None = None, p=None):
        self.spec = spec = specification(spec)
        self.params = spec.check_parameters(params)
        self.model = model if model is not None else extended_model(spec, backend)
        mech = self.model.mechanism
        self.task_index, self.actuated_index = spec.indices(mech)
        self.p = self.model.parameters(spec.parameter_values(self.params)) if p is None else p
        self.lim = np.asarray(spec.limit_values(self.params), dtype=float)
        q = mech.coordinates
        x = [q[i] for i in self.task_index]
        xd = [sp.Symbol(f"{s.name}_d", real=True) for s in x]
        xdd = [sp.Symbol(f"{s.name}_dd", real=True) for s in x]
        lim = tuple(spec.limits())
        self._guards = None

        graph = {}

        def derivation():
            # the jets of the actuated coordinates' closed form along its CSE graph, and J = d theta / dx by the
            # same graph's first-order rules seeded with each unit rate (no expression is expanded)
            if not graph:
                values, guards = spec.inverse_kinematics()
                exprs = [values.get(q[i], q[i]) for i in self.actuated_index]
                defs, vals, firsts, seconds = jets(exprs, x, xd, xdd)
                first_defs = {w for w, _ in defs if w.name.endswith("_1")}
                prologue, columns = list(defs), []
                for j in range(len(x)):
                    seed = {r: sp.Integer(1 if k == j else 0) for k, r in enumerate(xd)}
                    for w, f in defs:
                        if w in first_defs:
                            wj = sp.Symbol(f"{w.name}_J{j}")
                            prologue.append((wj, f.xreplace(seed)))
                            seed[w] = wj
                    columns.append([e.xreplace(seed) for e in firsts])
                J = sp.Matrix(columns).T
                graph["prologue"] = prologue
                graph["outputs"] = [("a", sp.Matrix(vals), False), ("ad", sp.Matrix(firsts), False),
                                    ("add", sp.Matrix(seconds), False), ("J", J, False),
                                    ("guards", sp.Matrix([e for _, _, e in guards]), False)]
            return graph

        def outputs_coordinates():
            values, guards = spec.inverse_kinematics()
            full = sp.Matrix([values.get(c, c) for c in q])
            return [("q", full, False), ("guards", sp.Matrix([e for _, _, e in guards]), False)]

        #: the content key of the generated kinematics (:mod:`pmdyn.codegen.keys`): the model, the closed-form IK's
        #: values and guards, the task and actuated coordinates, the limit symbols, the generating source
        self.key = key = keys.key("actuator-kinematics", [
            self.model.key, keys.ik_fingerprint(spec.inverse_kinematics), list(map(int, self.task_index)),
            list(map(int, self.actuated_index)), list(lim)], generators=(__name__, "pmdyn.symbolic.inverse"))
        kind = self.model.kernel.kind
        inputs = [("x", x), ("xd", xd), ("xdd", xdd), ("lim", lim), ("p", mech.parameters)]
        self._kin = generate(key, f"{mech.name}-actuator-kinematics", inputs, lambda: derivation()["outputs"], kind,
                             prologue=lambda: derivation()["prologue"])
        self._parts = {}

        def part(names):
            # the same derivation with some outputs only: the definitions they do not use are dropped
            return generate(keys.fingerprint(key, list(names)),
                            f"{mech.name}-actuator-kinematics-{'-'.join(names)}", inputs,
                            lambda: [o for o in derivation()["outputs"] if o[0] in names], kind,
                            prologue=lambda: derivation()["prologue"])
        self._part = part
        b = self._kin.blocks
        self._b = [b[k] for k in ("a", "ad", "add", "J", "guards")]
        self._cf = None
        self._closed_form = lambda: generate(key, f"{mech.name}-closed-form",
                                             [("x", x), ("lim", lim), ("p", mech.parameters)], outputs_coordinates,
                                             kind)
        self.n_task, self.n_act = len(self.task_index), len(self.actuated_index)
        self._zero = np.zeros(self.n_task)

    @property
    def kernel(self):
        """The generated kernel (:class:`~pmdyn.codegen.kernel.Kernel`): inputs x, xd, xdd, lim, p; outputs
        ``a``, ``ad``, ``add`` (theta and its rates), ``J`` and ``guards`` (e.g. for a compiled controller)."""
        return self._kin

    def part(self, *names):
        """A kernel of some of :attr:`kernel`'s outputs only (same inputs, the same derivation; generated on first
        use), e.g. ``part("a", "J", "guards")`` for a Newton iteration on the pose, ``part("add")`` for the
        accelerations: the definitions that the chosen outputs do not use are dropped."""
        names = tuple(names)
        unknown = set(names) - set(self._kin.blocks)
        if unknown:
            raise ValueError(f"no output {sorted(unknown)} in the actuator kinematics (outputs: "
                             f"{list(self._kin.blocks)})")
        if names not in self._parts:
            self._parts[names] = self._part(names)
        return self._parts[names]

    def _guard_labels(self):
        if self._guards is None:
            self._guards = [(i, why) for i, why, _ in self.spec.inverse_kinematics()[1]]
        return self._guards

    def _check(self, g, x):
        if not (g > 0).all():
            raise self.guard_error(int(np.argmax(~(g > 0))), x)

    def guard_error(self, k, x, t=None):
        """The :func:`workspace_error` of guard ``k`` of the closed-form IK failing at x (and time t), with the
        mechanism's own words where its numeric IK (``Specification.configuration``) refuses x too."""
        leg, why = self._guard_labels()[k]
        detail = ""
        if self.spec.configuration is not None:
            try:
                self.spec.configuration(self.params, np.asarray(x, float))
            except KinematicsError as exc:
                detail = str(exc)
        return workspace_error(self.spec, leg, why, x, t, detail)

    def __call__(self, x, xdot, xddot=None):
        flat = self._kin(x, xdot, self._zero if xddot is None else xddot, self.lim, self.p)
        a, ad, add, J, g = (blk.dense(flat) for blk in self._b)
        self._check(g[:, 0], x)
        return a[:, 0], ad[:, 0], add[:, 0], J

    def coordinates(self, x):
        """Every coordinate q (the description's order) at the task coordinates x."""
        if self._cf is None:                          # generated on first use (a spec without a numeric IK)
            self._cf = self._closed_form()
            self._cb = [self._cf.blocks[k] for k in ("q", "guards")]
        flat = self._cf(x, self.lim, self.p)
        q, g = (blk.dense(flat) for blk in self._cb)
        self._check(g[:, 0], x)
        return q[:, 0]


def workspace_error(spec, leg, why, x, t=None, detail=""):
    """The error of a pose outside a model's workspace, worded the same on every path (the numeric IK, the
    generated closed form, the compiled right-hand side and inverse dynamics, GSL's driver): the model, the leg and
    the guard of the closed-form IK that fails (its label in ``Specification.inverse_kinematics``), the time
    and the pose; ``detail``: the mechanism's own words, if it has any.

    Examples
    --------
    >>> print(workspace_error(specification("3rpr"), 1, "length", [0.0, 0.0, 0.0]))
    3rpr: the pose is outside the workspace: leg 1 (length) fails at x = [0. 0. 0.]
    """
    at = f" at t = {t:.6g} s" if t is not None else ""
    pose = np.array2string(np.asarray(x, dtype=float), precision=6)
    return KinematicsError(f"{spec.name}: the pose is outside the workspace: leg {leg} ({why}) fails{at} at x = "
                           f"{pose}" + (f" ({detail})" if detail else ""))


def block_singular_error(where, block, cond, det, cond_limit):
    """The error of a singular block of J_y (one per leg), worded as the numpy path's
    (:class:`~pmdyn.formulations.constrained.BlockSolver`): which block, its condition number and determinant,
    the time and the pose (``where``)."""
    return SingularityError(f"J_y is singular{where}: block {block + 1} has condition number {cond:.3g} > "
                            f"{cond_limit:.1g}, det = {det:.3g}", matrix="J_y", cond=float(cond), det=float(det),
                            time=getattr(where, "t", None))


# ---- the formulations -----------------------------------------------------------------------------------
class _Where:
    """Where an evaluation happens, formatted only if an error message needs it."""

    __slots__ = ("t", "q", "index")

    def __init__(self, t, q, index=slice(0, 6)):
        self.t, self.q, self.index = t, q, index

    def __format__(self, spec):
        pose = np.array2string(np.asarray(self.q)[self.index], precision=5)
        return f" at t = {self.t:.6g} s (pose {pose})" if self.t is not None else f" at pose {pose}"

    def __str__(self):
        return format(self, "")


class _Derived:
    """A fallback for a subclass written against the SRSPM-only ExtendedTask of earlier versions, which set
    params, model, p, projection, cond_limit and _forces itself instead of calling :class:`Extended`'s
    constructor (the old SixRSSTask did): the value is derived from its model and projection. A non-data
    descriptor, so the instance attribute that the constructor sets wins and costs nothing (a ``__getattr__``
    would slow every attribute access of the integrator's inner loop)."""

    def __init__(self, derive):
        self.derive = derive

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return self.derive(obj)


class Extended(Formulation):
    """What the ECS formulations share: the model of a :class:`Specification`, its parameters, the projection
    onto the independent coordinates ``indep`` and the inputs applied by :meth:`rhs`."""

    #: "task" or "actuated": which coordinates are independent
    independent = "task"

    def __init__(self, spec, params=None, backend=None, cond_limit=COND_LIMIT, **options):
        self.spec = spec = specification(spec)
        self.params = spec.check_parameters(params)
        self.model = extended_model(spec, backend, **options)
        mech = self.model.mechanism
        self.task_index, self.actuated_index = spec.indices(mech)
        self.indep = self.task_index if self.independent == "task" else self.actuated_index
        self.n_indep, self.n_inputs = len(self.indep), len(mech.inputs)
        self.p = parameter_vector(self.model, spec, self.params)
        bJ = self.model.constraint_kernel.block("J")
        self.projection = Projection(mech.n, self.indep, bJ.rows, bJ.cols, mech.k)
        self.cond_limit = cond_limit
        self._forces = np.zeros(self.n_inputs)
        self._kinematics = None

    task_index = _Derived(lambda self: list(map(int, self.projection.indep)) if self.independent == "task"
                          else list(range(6)))
    actuated_index = _Derived(lambda self: list(range(self.model.n - len(self.model.mechanism.inputs), self.model.n)))
    _kinematics = _Derived(lambda self: None)

    def _where(self, t, q):
        return _Where(t, q, self.task_index)

    @property
    def inputs(self):
        """The inputs (actuator forces or torques, :attr:`Specification.inputs`) applied by :meth:`rhs`."""
        return self._forces

    @inputs.setter
    def inputs(self, value):
        value = np.asarray(value, dtype=float)
        if value.shape != (self.n_inputs,) or not np.isfinite(value).all():
            raise ParameterError(f"{self.spec.inputs} must be {self.n_inputs} finite actuator {self.spec.inputs} "
                                 f"({self.spec.input_unit}), got {value!r}")
        self._forces[:] = value        # in place: the compiled path reads this buffer directly

    forces = inputs

    @property
    def kinematics(self) -> ActuatorKinematics:
        """The generated actuator kinematics at a task state (:class:`ActuatorKinematics`)."""
        if self._kinematics is None:
            self._kinematics = ActuatorKinematics(self.spec, self.params, model=self.model, p=self.p)
        return self._kinematics

    def check_task(self, x, name, order=0):
        """A task-coordinate vector (order 0), its rate (1) or acceleration (2) as a float array."""
        spec = self.__dict__.get("spec")
        labels = spec.task_columns if spec is not None else tuple(
            self.model.mechanism.coordinates[i].name for i in self.task_index)
        return check.task(x, name, labels, order)

    def _initial_arguments(self, x0, xdot0):
        return self.check_task(x0, "x0"), None if xdot0 is None else self.check_task(xdot0, "xdot0", 1)

    # full extended state from the independent state ------------------------------------------------
    def configuration(self, y, t=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def expand(self, y, t=None):
        """(q_e, qd_e, (S, solve)) at the state y = (independent coordinates, their rates)."""
        n = self.n_indep
        q = self.configuration(y[:n], t)
        _, J = self.model.constraints(q, self.p)
        factored = self.projection.factor(J, self._where(t, q), self.cond_limit)
        return q, factored[0] @ y[n:], factored

    def _accelerations(self, t, y, forces=None):
        """Independent accelerations and the full (q, qd, qdd, terms) at state y (unchecked: see
        :meth:`accelerations`)."""
        q, qd, factored = self.expand(y, t)
        u = self._forces if forces is None else forces
        T = self.model.evaluate(q, qd, u, self.p)
        where = self._where(t, q)
        Mx, bx, S, c = self.projection.reduce(T.M, T.h, T.G, T.J, T.gamma, T.Q, where, self.cond_limit, factored)
        xdd = solve_spd(Mx, bx, where)
        return xdd, q, qd, S @ xdd + c, T

    def checks(self, t, y):
        """Thesis Sec. 4.2 checks at one state: (e1, e2, e3, E) = (max|eta|, max|J qd|, max|J qdd + gamma|, T + V)."""
        _, q, qd, qdd, T = self.accelerations(t, y)
        return consistency(self.model, self.p, q, qd, qdd, T)

    def pose(self, q):
        """The task coordinates of the full coordinates q."""
        return q[self.task_index]

    task = pose

    def legs(self, q):
        """The actuated coordinates of the full coordinates q."""
        return q[self.actuated_index]

    actuators = legs

    def _input_matrix(self):
        # B with Q = B u: constant for the models the inverse dynamics supports
        if not hasattr(self, "_B"):
            mech = self.model.mechanism
            self._B = np.array(sp.Matrix(mech.forces).jacobian(sp.Matrix(mech.inputs)), dtype=float)
        return self._B

    input_matrix = _input_matrix

    def _closed_form(self, x):
        """Every coordinate at the task coordinates x: the specification's numeric IK, else the generated one. A
        pose outside the workspace raises :func:`workspace_error` (the leg and the guard) on either."""
        if self.spec.configuration is not None:
            try:
                return self.spec.configuration(self.params, x)
            except KinematicsError:
                try:
                    self.kinematics.coordinates(x)        # the guards: the same words as every other path
                except KinematicsError as worded:
                    raise worded from None
                except Exception:                         # noqa: BLE001 - keep the numeric IK's own error
                    pass
                raise
        return self.kinematics.coordinates(x)


class TaskSpace(Extended):
    """ECS mapped to task space: the state is (x, xdot), x the task coordinates of the specification.

    With the C backend, :meth:`rhs` and :meth:`inverse_dynamics` run as one compiled call each (the generated
    IK, kernels and block reduction, :func:`task_kernel`); :meth:`accelerations` is the numpy path, which the
    tests compare with it and which words the errors. ``compiled=False`` selects the numpy path throughout.

    Examples
    --------
    >>> from pmdyn.formulations.extended import TaskSpace
    >>> form = TaskSpace("six-rss")
    >>> y0 = form.initial_state([0, 0, 0.3, 0, 0, 0])
    >>> form.rhs(0.0, y0).shape
    (12,)
    """

    name = "ecs-task"
    independent = "task"

    def __init__(self, spec, params=None, backend=None, cond_limit=COND_LIMIT, compiled=True, **options):
        super().__init__(spec, params, backend, cond_limit, **options)
        # the compiled right-hand side and inverse dynamics (a ReducedKernel), or None on the numpy path
        if check.flag(compiled, "compiled") and self.projection.solver.batched:
            self.reduced = task_kernel(self.model, self.projection, self.spec.inverse_kinematics, self.spec.limits(),
                                       cond_limit)
        else:
            self.reduced = None
        if self.reduced is not None:
            self.reduced.set_parameters(self.p, np.asarray(self.spec.limit_values(self.params), dtype=float))
            self.reduced.u[:] = self._forces
            self._forces = self.reduced.u

    @property
    def compiled(self):
        """Whether :meth:`rhs` and :meth:`inverse_dynamics` run the compiled kernel (:attr:`reduced`)."""
        return self.reduced is not None

    def _fail(self, code, t, y):
        """Word the failure of the compiled path: the numpy path raises the precise error at the same state; where
        it does not (round-off at the edge of a guard or of the condition limit), the compiled path's own finding
        is worded the same way (:func:`workspace_error`, :func:`block_singular_error`)."""
        self._accelerations(t, y)
        info = self.reduced.info
        where = _Where(t, y, slice(0, self.n_indep))
        if code == GUARD:
            raise self.kinematics.guard_error(int(info[0]), y[:self.n_indep], t)
        if code == BLOCK_SINGULAR:
            raise block_singular_error(where, int(info[0]), info[1], info[2], self.cond_limit)
        if code == NOT_SPD:
            raise SingularityError(f"reduced mass matrix is not positive definite{where} (pivot {int(info[0]) + 1} "
                                   f"of its Cholesky factor is {info[1]:.3g})", matrix="M_x", time=t)
        if code == FORCE_MAP_SINGULAR:
            raise SingularityError(f"the actuator force map of the inverse dynamics is singular{where}: condition "
                                   f"number {info[1]:.3g} > {self.cond_limit:.1g}, det = {info[2]:.3g}",
                                   matrix="H", cond=float(info[1]), det=float(info[2]), time=t)
        raise SingularityError(f"the compiled ECS->task right-hand side failed with code {code}{where}", time=t)

    def driver_rhs(self):
        """(address, context) of the compiled right-hand side for :mod:`pmdyn.codegen.driver`, or None: the C
        function ``int rhs(const double *y, double *dydt, double *ctx)`` and its context block (parameters,
        limits, inputs, info: the inputs set on this object are read from it)."""
        if self.reduced is None:
            return None
        return ctypes.cast(self.reduced.call_rhs, ctypes.c_void_p).value, self.reduced.ctx

    def driver_sampler(self):
        """(sampler, p, lim) of the generated per-output samples (pose, actuated coordinates, energy) for
        :mod:`pmdyn.codegen.driver`, or None (generated on first use)."""
        if self.reduced is None:
            return None
        s = task_sampler(self.model, self.projection, self.spec.inverse_kinematics, self.task_index,
                         self.actuated_index, self.spec.limits())
        if s is None:
            return None
        return s, self.reduced.p, self.reduced.lim

    def rhs_unchecked(self, t, y):
        fast = self.reduced
        if fast is None:
            return super().rhs_unchecked(t, y)
        fast.y[:] = y                     # inlined ReducedKernel.rhs: this is the integrator's inner loop
        code = fast.call_rhs(*fast.rhs_arguments)
        if code:
            self._fail(code, t, y)
        return fast.out.copy()

    def inverse_dynamics(self, t, x, xdot, xddot):
        """The inputs (actuator forces or torques) that give the task accelerations xddot at (x, xdot): the
        computed-torque control law's model term. Returns (u, Q_x) with Q_x = S^T (M qdd + h + G) the task-space
        generalised force. ``t`` (s, or None) only locates a failure in its message."""
        t, y, xddot = self._inverse_arguments(t, x, xdot, xddot)
        return self._inverse_result(*self.inverse_unchecked(t, y, xddot), t)

    def inverse_unchecked(self, t, y, xddot):
        """:meth:`inverse_dynamics` at the state y = (x, xdot) without the argument and result checks (the
        controller's inner loop, :class:`pmdyn.control.tracking.ComputedTorque`)."""
        if self.reduced is not None and self.reduced.has_inverse:
            code, out = self.reduced.inverse(y, xddot)
            if code == 0:
                n = self.n_indep
                return out[n:n + self.n_inputs].copy(), out[:n].copy()
            self._fail(code, t, y)
        return self._inverse_numpy(t, y, xddot)

    def inverse_dynamics_reference(self, t, x, xdot, xddot):
        """The numpy path of :meth:`inverse_dynamics`."""
        t, y, xddot = self._inverse_arguments(t, x, xdot, xddot)
        return self._inverse_result(*self._inverse_numpy(t, y, xddot), t)

    def _inverse_arguments(self, t, x, xdot, xddot):
        x, xdot, xddot = self.check_task(x, "x"), self.check_task(xdot, "xdot", 1), self.check_task(xddot, "xddot", 2)
        t = None if t is None else check.number(t, "t", unit="s")
        return t, np.concatenate([x, xdot]), xddot

    @staticmethod
    def _inverse_result(u, Qx, t):
        return check.finite(u, "inverse dynamics (inputs)", t), check.finite(Qx, "inverse dynamics (Q_x)", t)

    def _inverse_numpy(self, t, y, xddot):
        q, qd, factored = self.expand(y, t)
        T = self.model.evaluate(q, qd, None, self.p)
        Qx = self.projection.inverse(T.M, T.h, T.G, T.J, T.gamma, xddot, self._where(t, q), self.cond_limit,
                                     factored)
        A = factored[0].T @ self._input_matrix()
        return np.linalg.solve(A, Qx), Qx

    def configuration(self, x, t=None):
        return self._closed_form(x)

    def initial_state(self, x0, xdot0=None):
        """The state (x0, xdot0) (xdot0 = 0 by default), checked: a pose outside the workspace is refused here
        (:func:`workspace_error`)."""
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        self.configuration(x0)              # the closed-form IK's guards: refused where it is given
        return np.concatenate([x0, np.zeros(self.n_indep) if xdot0 is None else xdot0])

    def actuator_rates(self, x, xdot):
        """(theta, thetadot) of the actuated coordinates at the task state (x, xdot)."""
        y = self._inverse_arguments(None, x, xdot, np.zeros(self.n_indep))[1]
        q, qd, _ = self.expand(y)
        return q[self.actuated_index], qd[self.actuated_index]


class ActuatorSpace(Extended):
    """ECS mapped to actuator space: the state is (theta, thetadot), the actuated coordinates. The dependent
    coordinates are tracked by Newton-Raphson from the last solution (thesis Method 3); :meth:`initial_state`
    starts the tracker on the closed-form IK branch of a task pose. That is the numpy path; under GSL's driver
    the right-hand side runs in C by the per-leg block structure (:attr:`driver_path`): Newton on the pose with
    the generated actuator kinematics, then the compiled ECS -> task right-hand side.

    Examples
    --------
    >>> from pmdyn.formulations.extended import ActuatorSpace
    >>> form = ActuatorSpace("srspm")
    >>> y0 = form.initial_state([0, 0, 1.1, 0, 0, 0])
    >>> bool(abs(form.pose(form.configuration(y0[:6]))[2] - 1.1) < 1e-12)
    True
    """

    name = "ecs-actuator"
    independent = "actuated"

    def __init__(self, spec, params=None, backend=None, cond_limit=COND_LIMIT, tol=1e-13, max_iter=25, **options):
        super().__init__(spec, params, backend, cond_limit, **options)
        self.tol, self.max_iter = tol, max_iter
        self._guess = None
        self.dep = self.projection.dep

    def initial_state(self, x0, xdot0=None):
        """Actuated coordinates and rates at the task pose x0 (closed-form IK), and the tracker started at
        that branch."""
        x0, xdot0 = self._initial_arguments(x0, xdot0)
        q = np.asarray(self._closed_form(x0), dtype=float)
        self._guess, self._pose = q[self.dep], None
        ldot = np.zeros(self.n_indep)
        if xdot0 is not None:
            _, J = self.model.constraints(q, self.p)
            task = Projection(self.model.n, self.task_index, *self._pattern(), self.model.k)
            S, _ = task.basis(J, np.zeros(self.model.k))
            ldot = (S @ xdot0)[self.actuated_index]
        return np.concatenate([q[self.actuated_index], ldot])

    def _pattern(self):
        b = self.model.constraint_kernel.block("J")
        return b.rows, b.cols

    #: the pose a run in C ended at (:meth:`driver_sync`), or None: the tracked coordinates' warm start is its
    #: closed-form IK (the branch the run followed), taken when the Python path next needs it
    _pose = None

    def _take_pose(self):
        if self._pose is not None:
            q = np.asarray(self._closed_form(self._pose), dtype=float)
            self._guess, self._pose = q[self.dep], None

    def configuration(self, l, t=None):
        self._take_pose()
        if self._guess is None:
            raise RuntimeError("call initial_state() first: the tracker needs the branch to follow")
        q = np.empty(self.model.n)
        q[self.actuated_index] = l

        def residual(yd):
            q[self.dep] = yd
            eta, J = self.model.constraints(q, self.p)
            return eta, J[:, self.dep]

        ctx = f" at t = {t:.6g} s" if t is not None else ""
        yd, _, _ = newton(residual, self._guess, tol=self.tol, max_iter=self.max_iter,
                          cond_limit=self.cond_limit, context=ctx)
        self._guess = yd
        q[self.dep] = yd
        return q.copy()

    #: the right-hand side that :meth:`driver_rhs` offers GSL's driver: "blocks" (the pose by Newton on the task
    #: coordinates with the generated actuator kinematics, then the compiled ECS -> task right-hand side:
    #: :class:`pmdyn.codegen.driver.Actuated`) or "tracked" (Newton over every dependent coordinate with the
    #: dense constraint Jacobian: :class:`pmdyn.codegen.driver.Tracked`); "blocks" falls back to "tracked" for a
    #: specification without equal per-leg blocks
    driver_path = "blocks"

    def driver_rhs(self):
        """(address, context) of the right-hand side in C (see :attr:`driver_path`), or None; the warm start
        (the pose, or the tracked coordinates) and the inputs are copied into its context (call after
        :meth:`initial_state`)."""
        ac = self._actuated()
        if ac is not None:
            ac.u[:self.n_inputs] = self._forces
            if self._pose is not None:
                ac.start(self._pose)
            elif self._guess is not None:
                q = np.zeros(self.model.n)
                q[self.dep] = self._guess
                ac.start(q[self.task_index])
            return ac.rhs_address, ac.ctx
        tr = self._tracked()
        if tr is None:
            return None
        tr.u[:self.n_inputs] = self._forces
        self._take_pose()
        if self._guess is not None:
            tr.guess[:] = self._guess
        return tr.rhs_address, tr.ctx

    def driver_sampler(self):
        """(sampler, p, lim) of the per-output samples in C (the same pose or tracking, then the energy kernel),
        or None."""
        ac = self._actuated()
        if ac is not None:
            s = ac.sampler()
            return None if s is None else (s, self.p, np.zeros(1))
        tr = self._tracked()
        if tr is None:
            return None
        return tr.sampler(self.model.energy_kernel, self.task_index, self.actuated_index), self.p, np.zeros(1)

    def driver_sync(self):
        """Take the C side's warm start back (after a run in C: the Python path continues from it); the pose of
        the block path gives the tracked coordinates by the closed-form IK (the branch the run followed)."""
        if self._ac is not None and self.driver_path == "blocks":
            self._pose = self._ac.guess.copy()   # the tracked coordinates follow when the Python path needs them
        elif self._c is not None:
            self._guess, self._pose = self._c.guess.copy(), None

    _c = None
    _ac = None

    def _tracked(self):
        if self._c is None and self.model.kernel.kind == "c":
            self._c = tracked(self.model, self.indep, self.dep, self.p, self.tol, self.max_iter, self.cond_limit)
        return self._c

    def _actuated(self):
        if self.driver_path != "blocks" or self.model.kernel.kind != "c":
            return None
        if self._ac is None:
            task = task_projection(self.model, self.task_index)
            parts = actuator_parts(self)
            if not task.solver.batched or parts is None:
                return None
            lim = np.asarray(self.spec.limit_values(self.params), dtype=float)
            # one ReducedKernel per content key (its on-disk key, the entry's name); each right-hand side has its
            # own context block of it
            fast = task_kernel(self.model, task, self.spec.inverse_kinematics, self.spec.limits(), self.cond_limit)
            if fast is not None:
                fast = _TASK_RHS.setdefault(fast.entry.name, fast)
            if fast is None:
                return None
            samples = task_sampler(self.model, task, self.spec.inverse_kinematics, self.task_index,
                                   self.actuated_index, self.spec.limits())
            self._ac = actuated(parts, self.p, lim, fast, samples, self.actuated_index, self.model.n, self.tol,
                                self.max_iter, self.cond_limit)
        return self._ac

    def jacobian_det(self, l, t=None):
        """det(J_eta,y) at the actuated coordinates l: the quantity the thesis reports at the singular pose."""
        q = self.configuration(l, t)
        _, J = self.model.constraints(q, self.p)
        return float(np.linalg.det(J[:, self.dep]))


_PARTS, _PROJECTIONS, _TASK_RHS = {}, {}, {}


def task_projection(model: Model, task_index):
    """The projection of a model onto its task coordinates (its structure only: the block layout that
    :func:`task_kernel` and :func:`task_sampler` generate for; built once per process and model)."""
    key = (model.key, tuple(map(int, task_index)))
    if key not in _PROJECTIONS:
        mech = model.mechanism
        b = model.constraint_kernel.block("J")
        _PROJECTIONS[key] = Projection(mech.n, list(key[1]), b.rows, b.cols, mech.k)
    return _PROJECTIONS[key]



def actuator_parts(form: Extended):
    """The part (a, J, guards) of the generated actuator kinematics of a formulation's model, Newton's kernel on
    the pose (:meth:`ActuatorKinematics.part`; loaded once per process and model), or None without compiled C
    kernels or with unequal numbers of task and actuated coordinates."""
    kin = form.kinematics
    key = (kin.key, form.model.kernel.kind)            # the content key of the kinematics (ActuatorKinematics.key)
    if key not in _PARTS:
        newton = kin.part("a", "J", "guards")
        _PARTS[key] = newton if kin.n_task == kin.n_act and newton.address is not None else None
    return _PARTS[key]


#: the generic formulations by name
FORMULATIONS = {"ecs-task": TaskSpace, "ecs-actuator": ActuatorSpace}
