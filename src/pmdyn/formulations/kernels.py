"""Kernel generation of the extended-space formulations: every generated kernel of a
:class:`~pmdyn.formulations.registry.Specification`, built from its description and closed-form IK.

* :func:`extended_model` -- the generated model of the description (dynamics, constraints, energy)
* :func:`task_inverse_system`, :func:`task_kernel` -- the symbolic task-space inverse dynamics and the
  compiled ECS -> task-space right-hand side (:mod:`pmdyn.codegen.reduced`)
* :func:`task_sampler` -- the per-output samples of the C driver (:mod:`pmdyn.codegen.driver`)
* :class:`ActuatorKinematicsKernels` -- the actuated coordinates and their rates and Jacobian at a task state
  (forward-mode jets of the closed form, :func:`pmdyn.symbolic.inverse.jets_and_jacobian`), and the closed form
  of every coordinate
* :func:`task_projection` -- the projection onto the task coordinates that these kernels are generated for

Each is generated on first use and memoised per process; the runtime classes
(:mod:`pmdyn.formulations.extended`) call them.
"""

from __future__ import annotations

import os

from ..lazy import sympy as sp
from ..codegen import cache, keys
from ..codegen.driver import Sampler, sample_kernel
from ..codegen.kernel import Kernel, generate
from ..codegen.model import Model
from ..codegen.reduced import ReducedKernel, generate_reduced, load_reduced, provide_inverse
from ..symbolic.inverse import closed_form_rates, inverse_dynamics_system, jets_and_jacobian
from . import manifest
from .constrained import COND_LIMIT, Projection
from .registry import specification

__all__ = ["extended_model", "task_inverse_system", "task_kernel", "task_sampler", "compiled_task_kernel",
           "compiled_task_sampler", "task_projection", "ActuatorKinematicsKernels"]

_MODELS = {}      # (the description's fingerprint, backend) -> its Model


def extended_model(spec, backend=None, **options) -> Model:
    """The generated model of a specification's description (kernels loaded once per process, backend and
    description ``options``, e.g. the 6-RSS's ``coupler``). A declared model whose kernels are cached loads
    from its manifest record (:mod:`pmdyn.formulations.manifest`) without building its description.

    Examples
    --------
    >>> model = extended_model("3rpr")
    >>> model.n, model.k
    (9, 6)
    """
    spec = specification(spec)
    slot = ["model", _requested(backend), keys.text(sorted(options.items()))]
    warm = (id(spec), tuple(slot))
    found = _WARM.get(warm)
    if found is not None and found[0] is spec:
        return found[1]
    rec = manifest.lookup(spec, slot)
    model = None if rec is None else Model.load(rec, lambda: spec.mechanism(**options))
    if model is None:
        model = _extended_model(spec, backend, options)
        manifest.record(spec, slot, model.record())
    _WARM[warm] = (spec, model)
    return model


#: (id(specification), slot) -> (the specification, what it loaded: its Model, its compiled right-hand side, its
#: sampler), per process; the specification is held, so its id is not reused while the entry lives
_WARM = {}


def _requested(backend):
    return backend or os.environ.get("PMDYN_BACKEND") or "auto"


def _extended_model(spec, backend, options) -> Model:
    built = []

    def fingerprint():
        built.append(spec.mechanism(**options))
        return built[0].fingerprint()
    # the description's content, not the model's name (fingerprinted once per builder and options)
    key = (keys.once_per_callable(spec.mechanism, sorted(options.items()), fingerprint), backend or "default")
    if key not in _MODELS:
        _MODELS[key] = Model(built[0] if built else spec.mechanism(**options), backend=backend)
    return _MODELS[key]


def compiled_task_kernel(spec, model: Model, projection: Projection, cond_limit=COND_LIMIT):
    """:func:`task_kernel` of a specification's model with its closed-form IK and limits, loaded from the
    manifest record of a declared model whose library is cached (nothing derived), else by the full path
    (which writes the record)."""
    slot = ["task-kernel", model.key, model.kernel.kind, list(map(int, projection.indep)), float(cond_limit)]
    memo = (id(spec), keys.text(slot))
    found = _WARM.get(memo)
    if found is not None and found[0] is spec:              # this process has it: its own buffers on it
        return found[1] if found[1] is None else ReducedKernel(found[1].entry, found[1].meta)
    rec = manifest.lookup(spec, slot)
    kern = None if rec is None else load_reduced(rec["entry"])
    if kern is None:
        kern = task_kernel(model, projection, spec.inverse_kinematics, spec.limits(), cond_limit)
        if kern is not None:
            manifest.record(spec, slot, {"entry": kern.entry.name})
    else:       # its inverse dynamics, generated on first use, needs the full path's symbolic system
        provide_inverse(kern, lambda: task_kernel(model, projection, spec.inverse_kinematics, spec.limits(),
                                                  cond_limit))
    _WARM[memo] = (spec, kern)
    return kern


def compiled_task_sampler(spec, model: Model, projection: Projection, task_index, actuated_index):
    """:func:`task_sampler` of a specification's model, from its manifest record where there is one (as
    :func:`compiled_task_kernel`)."""
    indep, task_index, actuated_index = (list(map(int, a)) for a in (projection.indep, task_index, actuated_index))
    slot = ["task-sample", model.key, model.kernel.kind, indep, task_index, actuated_index]
    memo = (id(spec), keys.text(slot))
    found = _WARM.get(memo)
    if found is not None and found[0] is spec:
        return found[1]
    sampler = None
    rec = manifest.lookup(spec, slot)
    if rec is not None:
        kern = cache.load_cached(rec["entry"], Kernel)
        if kern is not None and kern.address is not None and model.energy_kernel.address is not None:
            sampler = Sampler.from_kernel(kern, model.energy_kernel, model.n, len(indep), task_index,
                                          actuated_index)
            sampler.kernel = kern
    if sampler is None:
        sampler = task_sampler(model, projection, spec.inverse_kinematics, task_index, actuated_index,
                               spec.limits())
        if sampler is not None:
            manifest.record(spec, slot, {"entry": sampler.kernel.entry.name})
    _WARM[memo] = (spec, sampler)
    return sampler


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
    (:mod:`pmdyn.codegen.reduced`): the symbolic closed-form IK, the model's constraint and dynamics kernels
    and the per-leg block reduction in one C function, with the inverse dynamics of
    :func:`task_inverse_system`. ``limits``: the run-time symbols of the IK's guards. None without a C backend.
    Each call returns its own buffers (parameters, inputs) on the one loaded library, which is kept per process
    under its content key (every IK value and guard, the projection, the limits, ``cond_limit``, the model:
    :func:`pmdyn.codegen.reduced.generate_reduced`)."""
    limits = tuple(limits)
    solver = projection.solver
    content = keys.key_of("task-kernel", [model.key, model.kernel.kind, keys.ik_fingerprint(inverse_kinematics),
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
        u_symbols=mech.inputs, dynamics_kernel=model.kernel, constraints_kernel=model.constraint_kernel,
        n=mech.n, indep=indep, backend=model.kernel.kind,
        block_rows=solver.block_rows, block_cols=projection.dep[solver.block_cols], inverse=inverse,
        inverse_key=keys.sources(__name__, "pmdyn.symbolic.inverse"), cond_limit=cond_limit)
    return kern


_SAMPLERS = {}     # content key of the sampler (keys.key) -> its Sampler


def task_sampler(model: Model, projection: Projection, inverse_kinematics, task_index, actuated_index, limits=()):
    """The outputs of the ECS -> task space at one output row in C (:class:`pmdyn.codegen.driver.Sampler`): every
    coordinate and its rate at (x, xdot) from the closed-form IK (:func:`closed_form_rates`), then the model's
    energy kernel; the task and actuated coordinates are picked from q. None without a C backend."""
    limits = tuple(limits)
    indep, task_index, actuated_index = (list(map(int, a)) for a in (projection.indep, task_index, actuated_index))
    content = keys.key_of("task-sample", [model.key, keys.ik_fingerprint(inverse_kinematics), indep, task_index,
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


class ActuatorKinematicsKernels:
    """The generated kernels of a mechanism's actuator kinematics at a task state (one derivation, done when a
    kernel is first generated): :meth:`kernel` (inputs x, xd, xdd, lim, p; outputs ``a``, ``ad``, ``add`` --
    the actuated coordinates and their rates --, ``J`` = d a / dx and ``guards``), :meth:`part` (some of those
    outputs only) and :meth:`closed_form` (every coordinate q at x, and the guards)."""

    def __init__(self, model: Model, spec, task_index, actuated_index):
        spec = specification(spec)
        self.spec, self.model = spec, model
        mech = model.mechanism
        self.q = q = mech.coordinates
        self.x = x = [q[i] for i in task_index]
        self.xd = xd = [sp.Symbol(f"{s.name}_d", real=True) for s in x]
        self.xdd = xdd = [sp.Symbol(f"{s.name}_dd", real=True) for s in x]
        self.lim = lim = tuple(spec.limits())
        self.actuated_index = list(actuated_index)
        self.inputs = [("x", x), ("xd", xd), ("xdd", xdd), ("lim", lim), ("p", mech.parameters)]
        #: the content key of the generated kinematics (:mod:`pmdyn.codegen.keys`): the model, the closed-form IK's
        #: values and guards, the task and actuated coordinates, the limit symbols, the generating source
        self.key = keys.key("actuator-kinematics", [
            model.key, keys.ik_fingerprint(spec.inverse_kinematics), list(map(int, task_index)),
            list(map(int, actuated_index)), list(lim)], generators=(__name__, "pmdyn.symbolic.inverse"))
        self._graph = None

    def derivation(self):
        """(prologue, outputs): the jets of the actuated coordinates' closed form along its CSE graph and its
        Jacobian (:func:`~pmdyn.symbolic.inverse.jets_and_jacobian`), with the IK's guards."""
        if self._graph is None:
            values, guards = self.spec.inverse_kinematics()
            exprs = [values.get(self.q[i], self.q[i]) for i in self.actuated_index]
            prologue, vals, firsts, seconds, J = jets_and_jacobian(exprs, self.x, self.xd, self.xdd)
            self._graph = (prologue, [("a", sp.Matrix(vals), False), ("ad", sp.Matrix(firsts), False),
                                      ("add", sp.Matrix(seconds), False), ("J", J, False),
                                      ("guards", sp.Matrix([e for _, _, e in guards]), False)])
        return self._graph

    def kernel(self):
        """The kernel of every output."""
        mech = self.model.mechanism
        return generate(self.key, f"{mech.name}-actuator-kinematics", self.inputs, lambda: self.derivation()[1],
                        self.model.kernel.kind, prologue=lambda: self.derivation()[0])

    def part(self, names):
        """The same derivation with some outputs only: the definitions they do not use are dropped."""
        key, mech = self.key, self.model.mechanism
        return generate(keys.fingerprint(key, list(names)),
                        f"{mech.name}-actuator-kinematics-{'-'.join(names)}", self.inputs,
                        lambda: [o for o in self.derivation()[1] if o[0] in names], self.model.kernel.kind,
                        prologue=lambda: self.derivation()[0])

    def closed_form(self):
        """The kernel of every coordinate q at the task coordinates x (inputs x, lim, p; outputs ``q``, ``guards``)."""
        key, mech, q, spec = self.key, self.model.mechanism, self.q, self.spec

        def outputs_coordinates():
            values, guards = spec.inverse_kinematics()
            full = sp.Matrix([values.get(c, c) for c in q])
            return [("q", full, False), ("guards", sp.Matrix([e for _, _, e in guards]), False)]

        return generate(key, f"{mech.name}-closed-form", [("x", self.x), ("lim", self.lim), ("p", mech.parameters)],
                        outputs_coordinates, self.model.kernel.kind)


_PROJECTIONS = {}


def task_projection(model: Model, task_index):
    """The projection of a model onto its task coordinates (its structure only: the block layout that
    :func:`task_kernel` and :func:`task_sampler` generate for; built once per process and model)."""
    key = (model.key, tuple(map(int, task_index)))
    if key not in _PROJECTIONS:
        mech = model.mechanism
        b = model.constraint_kernel.block("J")
        _PROJECTIONS[key] = Projection(mech.n, list(key[1]), b.rows, b.cols, mech.k)
    return _PROJECTIONS[key]
