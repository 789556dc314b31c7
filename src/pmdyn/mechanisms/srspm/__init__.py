"""The semi-regular Stewart platform manipulator (SRSPM, 6-UPS) of the thesis: everything of its own.

* :mod:`.description` -- the extended description (24 coordinates), its symbolic closed-form IK with guards
* :mod:`.parameters` -- :class:`SRSPMParameters` (Table A.1, its readings, the JSON form)
* :mod:`.configuration` -- the configuration-space description (the classical formulations')
* :mod:`.kinematics`, :mod:`.fk`, :mod:`.tracking` -- numeric closed-form IK and its rates, the forward
  kinematics (homotopy continuation), root tracking along a trajectory
* :mod:`.specification` -- its :class:`~pmdyn.formulations.registry.Specification` (``"srspm"``) and
  :class:`ExtendedTask`, :class:`ExtendedActuator`
* :mod:`.classical`, :mod:`.inverse_ne` -- the configuration-, actuator- and task-space formulations, the
  Newton-Euler inverse dynamics
* :mod:`.control` -- the thesis's closed-loop settings: its leg-force limit and the ideal and realistic
  conditions of the tracking experiments
* :mod:`.viz` -- its scene, frames and home pose; :mod:`.pinocchio`, :mod:`.mujoco` -- its peer-engine models

Importing this package is cheap (no sympy): it declares its model for the registry
(:mod:`pmdyn.formulations.registry`) and loads the rest on first use.
"""

from ...lazy import exports as _exports

#: the models of this package for :mod:`pmdyn.formulations.registry` (name -> module whose SPEC it is)
MODELS = {"srspm": ".specification"}
#: the model used where none is named: the thesis's mechanism
DEFAULT_MODEL = "srspm"

_LAZY = {"SRSPMParameters": ".parameters", "SPEC": ".specification", "ExtendedTask": ".specification",
         "ExtendedActuator": ".specification", "forward_kinematics": ".fk", "NOMINAL_PEAK": ".control",
         "FORCE_LIMIT": ".control", "CONDITIONS": ".control"}
__all__ = ["MODELS", "DEFAULT_MODEL", *_LAZY]
__getattr__ = _exports(__name__, _LAZY, globals())
