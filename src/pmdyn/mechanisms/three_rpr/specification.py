"""The planar 3-RPR's specification of the generic extended-space formulations.

Everything mechanism-specific lives in :mod:`pmdyn.mechanisms.three_rpr.description` (the description, the
parameters, the symbolic and numeric closed-form IK, the complete forward kinematics) and
:mod:`pmdyn.mechanisms.three_rpr.viz` (its looks); this module only says which coordinates are the task
coordinates (the platform pose ``x, y, alpha``) and which are actuated (the leg lengths ``rho_1..3``), with the
pose its scene is drawn at. The package declares it as ``"3rpr"`` (``MODELS`` in its ``__init__``), and
:class:`~pmdyn.formulations.extended.TaskSpace`, :class:`~pmdyn.formulations.extended.ActuatorSpace`,
:func:`pmdyn.simulate`, the ``pmdyn`` command, :class:`~pmdyn.control.tracking.ComputedTorque` and
:func:`~pmdyn.viz.mechanism.mechanism_scene` then accept it.

Examples
--------
>>> from pmdyn.formulations.extended import TaskSpace
>>> form = TaskSpace("3rpr")
>>> form.n_indep, form.n_inputs, form.spec.actuated
(3, 3, ('rho_1', 'rho_2', 'rho_3'))
>>> y0 = form.initial_state([0.05, -0.05, 0.1])
>>> bool(form.rhs(0.0, y0)[4] < 0)             # from rest the platform falls (along -y)
True
"""

from __future__ import annotations

from . import description as three_rpr
from .description import ThreeRPRParameters
from ...formulations.registry import Specification
from .viz import visuals

__all__ = ["SPEC"]

#: The 3-RPR as a specification of the generic ECS formulations (:mod:`pmdyn.formulations.extended`).
SPEC = Specification(
    name="3rpr", title="planar 3-RPR parallel manipulator (revolute-prismatic-revolute legs)",
    mechanism=three_rpr.mechanism, task=three_rpr.POSE, actuated=tuple(f"rho_{i}" for i in three_rpr.LEGS),
    inverse_kinematics=three_rpr.inverse_kinematics, parameters=ThreeRPRParameters,
    parameter_values=three_rpr.parameter_values, configuration=three_rpr.configuration,
    defaults=ThreeRPRParameters.example, inputs="forces", input_unit="N", home=(0.05, -0.05, 0.1), visuals=visuals,
    inertial=three_rpr.inertial_values)
