"""The planar 3-RPR parallel manipulator, written only with the public API: everything of its own.

* :mod:`.description` -- the description, :class:`ThreeRPRParameters`, the numeric and symbolic closed-form
  IK and the complete forward kinematics
* :mod:`.specification` -- its :class:`~pmdyn.formulations.registry.Specification` (``"3rpr"``)
* :mod:`.viz` -- what its bodies look like; :mod:`.pinocchio` -- its peer-engine model

Importing this package is cheap (no sympy): it declares its model for the registry
(:mod:`pmdyn.formulations.registry`) and loads the rest on first use.
"""

from ...lazy import exports as _exports

#: the models of this package for :mod:`pmdyn.formulations.registry` (name -> module whose SPEC it is)
MODELS = {"3rpr": ".specification"}

_LAZY = {"ThreeRPRParameters": ".description", "SPEC": ".specification"}
__all__ = ["MODELS", *_LAZY]
__getattr__ = _exports(__name__, _LAZY, globals())
