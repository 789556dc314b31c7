"""pmdyn: Lagrangian dynamics of parallel manipulators (the executable edition of Sathuluri, 2019).

Layers (imports flow one way: each layer imports only those listed before it):

* ``pmdyn.description``   -- how a mechanism is described (bodies, coordinates, constraints, parameters)
* ``pmdyn.symbolic``      -- the Lagrangian engine: M(q), h(q, qdot), G(q), constraint Jacobian and bias
* ``pmdyn.codegen``       -- one jointly CSE'd kernel per model, compiled C or a pure-numpy fallback, cached on disk
* ``pmdyn.ode``           -- the integrators (GSL-compatible rkf45, dop853, rk4); ``pmdyn.numerics`` the
  condition-number helper (both usable from every layer above)
* ``pmdyn.kinematics``    -- closed-form and iterative kinematics (IK, FK, root tracking)
* ``pmdyn.formulations``  -- constrained forward dynamics and the mappings to independent coordinates; the
  extended-space formulations of any mechanism given by a ``Specification`` (``pmdyn.formulations.extended``)
  and the registry of mechanisms
* ``pmdyn.simulation``    -- the ``simulate`` API of any registered mechanism and its trajectories
* ``pmdyn.control``       -- computed-torque tracking of any mechanism's task-space model
* ``pmdyn.viz``           -- meshcat scenes (one per mechanism from its description) and static HTML export
* ``pmdyn.cli``           -- the ``pmdyn`` command
* ``pmdyn.mechanisms``    -- one package per mechanism (SRSPM, 6-RSS, 3-RPR; small chains), above every generic
  layer: its description, parameters, kinematics, specification, visuals and peer models. The registry
  (``pmdyn.formulations.registry``) finds them; no generic module imports one

The user-facing names are exported here (``pmdyn.simulate``, ``pmdyn.ExtendedTask``, ``pmdyn.models()``, ...)
and loaded on first use.

Examples
--------
>>> import pmdyn
>>> pmdyn.SRSPMParameters.__name__, {"3rpr", "six-rss", "srspm"} <= set(pmdyn.models())
('SRSPMParameters', True)

Argument order (one rule for every public entry): **time, state, inputs, parameters**. The entries of the
dynamics take time ``t`` (s) first, as scipy's and :mod:`pmdyn.ode`'s ``f(t, y)``: ``Formulation.rhs(t, y)``,
``Formulation.accelerations(t, y, forces)``, ``TaskSpace.inverse_dynamics(t, x, xdot, xddot)`` and
``inverse_dynamics_reference``, ``TaskSpace.inverse_unchecked(t, y, xddot)``, ``ComputedTorque.forces(t, x,
xdot)``; ``t`` may be None where it only locates a failure in an error message. The state follows, coordinates
before their rates and accelerations; then the inputs (actuator forces or torques); then the run-time
parameters: ``Model.evaluate(q, qd, u, p)`` and ``Model.reference(q, qd, u, p)``, the generated kernel's own
order (``u=None`` is zero input), ``Model.energy(q, qd, p)``, ``Model.constraints(q, p)``. Maps of the state
alone (``configuration``, ``expand``, the kinematics, ``control.input_map``/``task_model``) take no time, or
only an optional trailing ``t=`` keyword that words an error.
Counts of outputs are intervals: ``samples=N`` gives N + 1 output times, t = 0 included, in
:func:`pmdyn.simulate`, :func:`pmdyn.simulate_tracking` and the peers' ``simulate_rk4``.

Citations of the form "conventions §x" or "conventions §x item y" in the docstrings and tests refer to the
book's Appendix D (book/d-conventions.md), which restates the conventions of the thesis's companion code and
its differences from the thesis text.
"""

__version__ = "0.1.0"

from .lazy import exports as _exports  # noqa: E402 - after the version, before the exports

# The user-facing names, loaded on first use (``import pmdyn`` stays light): ``pmdyn.simulate``,
# ``pmdyn.ExtendedTask``, ``pmdyn.models()``, ...
_EXPORTS = {
    "simulate": "pmdyn.simulation.simulate", "Trajectory": "pmdyn.simulation.simulate",
    "read_csv": "pmdyn.simulation.simulate", "make_formulation": "pmdyn.simulation.simulate",
    "Specification": "pmdyn.formulations.registry", "TaskSpace": "pmdyn.formulations.extended",
    "ActuatorSpace": "pmdyn.formulations.extended", "ActuatorKinematics": "pmdyn.formulations.extended",
    "models": "pmdyn.formulations.registry", "specification": "pmdyn.formulations.registry",
    "register": "pmdyn.formulations.registry",
    "ExtendedTask": "pmdyn.mechanisms.srspm.specification", "ExtendedActuator": "pmdyn.mechanisms.srspm.specification",
    "SixRSSTask": "pmdyn.mechanisms.six_rss.specification", "SixRSSActuator": "pmdyn.mechanisms.six_rss.specification",
    "SRSPMParameters": "pmdyn.mechanisms.srspm.parameters", "SixRSSParameters": "pmdyn.mechanisms.six_rss.description",
    "ComputedTorque": "pmdyn.control.tracking", "simulate_tracking": "pmdyn.control.tracking",
    "forward_kinematics": "pmdyn.mechanisms.srspm.fk",
}
__all__ = ["__version__", *_EXPORTS]


__getattr__ = _exports(__name__, _EXPORTS, globals())      # the names of __all__, imported on first use


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
