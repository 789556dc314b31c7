"""pmdyn.formulations: constrained forward dynamics and mappings to independent coordinates.

* :mod:`pmdyn.formulations.constrained` -- multipliers, the projection onto independent coordinates
* :mod:`pmdyn.formulations.extended`    -- the extended-space formulations of any mechanism given by a
  :class:`Specification` (:class:`TaskSpace`, :class:`ActuatorSpace`, :class:`ActuatorKinematics`, :func:`models`)
* :mod:`pmdyn.formulations.srspm`, :mod:`pmdyn.formulations.six_rss` -- the SRSPM's and the 6-RSS's specifications
  (:class:`ExtendedTask`, :class:`ExtendedActuator`, :class:`SixRSSTask`, :class:`SixRSSActuator`)
* :mod:`pmdyn.formulations.srspm_classical` -- the SRSPM's configuration-, actuator- and task-space models
"""

from .constrained import COND_LIMIT, BlockSolver, Formulation, Projection, multipliers, solve_spd

from ..lazy import exports as _exports

_LAZY = {name: f".{module}" for name, module in {
    "Specification": "extended", "TaskSpace": "extended", "ActuatorSpace": "extended",
    "ActuatorKinematics": "extended", "models": "extended", "specification": "extended", "register": "extended",
    "extended_model": "extended", "ExtendedTask": "srspm", "ExtendedActuator": "srspm", "SixRSSTask": "six_rss",
    "SixRSSActuator": "six_rss",
}.items()}

__all__ = ["COND_LIMIT", "BlockSolver", "Formulation", "Projection", "multipliers", "solve_spd", *_LAZY]
__getattr__ = _exports(__name__, _LAZY, globals())
