"""pmdyn.formulations: constrained forward dynamics and mappings to independent coordinates.

* :mod:`pmdyn.formulations.constrained` -- multipliers, the projection onto independent coordinates
* :mod:`pmdyn.formulations.extended`    -- the extended-space formulations of any mechanism given by a
  :class:`Specification` (:class:`TaskSpace`, :class:`ActuatorSpace`, :class:`ActuatorKinematics`, :func:`models`)
* :mod:`pmdyn.formulations.registry`    -- the models found in the mechanism packages (:func:`models`,
  :func:`specification`, :func:`register`); the mechanisms themselves live in :mod:`pmdyn.mechanisms`
"""

from .constrained import COND_LIMIT, BlockSolver, Formulation, Projection, multipliers, solve_spd

from ..lazy import exports as _exports

_LAZY = {name: f".{module}" for name, module in {
    "Specification": "registry", "TaskSpace": "extended", "ActuatorSpace": "extended",
    "ActuatorKinematics": "extended", "models": "registry", "specification": "registry", "register": "registry",
    "extended_model": "extended",
}.items()}

__all__ = ["COND_LIMIT", "BlockSolver", "Formulation", "Projection", "multipliers", "solve_spd", *_LAZY]
__getattr__ = _exports(__name__, _LAZY, globals())
