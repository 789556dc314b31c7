"""The 6-RSS parallel manipulator (rotary cranks, spherical couplers; thesis §6.3): everything of its own.

* :mod:`.description` -- the extended description, :class:`SixRSSParameters` (with its JSON form), the
  numeric and symbolic closed-form IK
* :mod:`.specification` -- its :class:`~pmdyn.formulations.registry.Specification` (``"six-rss"``),
  :class:`SixRSSTask`, :class:`SixRSSActuator`, the heave profile of the companion
* :mod:`.viz` -- its scene, frames and home pose; :mod:`.pinocchio` -- its peer-engine model

Importing this package is cheap (no sympy): it declares its model for the registry
(:mod:`pmdyn.formulations.registry`) and loads the rest on first use.
"""

from ...lazy import exports as _exports

#: the models of this package for :mod:`pmdyn.formulations.registry` (name -> module whose SPEC it is)
MODELS = {"six-rss": ".specification"}

_LAZY = {"SixRSSParameters": ".description", "SPEC": ".specification", "SixRSSTask": ".specification",
         "SixRSSActuator": ".specification"}
__all__ = ["MODELS", *_LAZY]
__getattr__ = _exports(__name__, _LAZY, globals())
