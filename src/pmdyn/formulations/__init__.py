"""pmdyn.formulations: constrained forward dynamics and mappings to independent coordinates.

* :mod:`pmdyn.formulations.constrained` -- multipliers, the projection onto independent coordinates
* :mod:`pmdyn.formulations.extended`    -- the extended-space formulations of any mechanism given by a
  :class:`Specification` (:class:`TaskSpace`, :class:`ActuatorSpace`, :class:`ActuatorKinematics`, :func:`models`)
* :mod:`pmdyn.formulations.srspm`, :mod:`pmdyn.formulations.six_rss` -- the SRSPM's and the 6-RSS's specifications
  (:class:`ExtendedTask`, :class:`ExtendedActuator`, :class:`SixRSSTask`, :class:`SixRSSActuator`)
* :mod:`pmdyn.formulations.srspm_classical` -- the SRSPM's configuration-, actuator- and task-space models
"""

from .constrained import COND_LIMIT, BlockSolver, Formulation, Projection, multipliers, solve_spd

_LAZY = {
    "Specification": "extended", "TaskSpace": "extended", "ActuatorSpace": "extended",
    "ActuatorKinematics": "extended", "models": "extended", "specification": "extended", "register": "extended",
    "extended_model": "extended", "ExtendedTask": "srspm", "ExtendedActuator": "srspm", "SixRSSTask": "six_rss",
    "SixRSSActuator": "six_rss",
}

__all__ = ["COND_LIMIT", "BlockSolver", "Formulation", "Projection", "multipliers", "solve_spd", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
