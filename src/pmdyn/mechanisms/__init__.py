"""pmdyn.mechanisms: the mechanisms, one package each, written in the description language.

* :mod:`pmdyn.mechanisms.chains` -- small checks of the engine (double pendulum, four-bar, spatial chain)
* :mod:`pmdyn.mechanisms.srspm` -- the SRSPM (:class:`SRSPMParameters`)
* :mod:`pmdyn.mechanisms.six_rss` -- the 6-RSS (:class:`SixRSSParameters`)
* :mod:`pmdyn.mechanisms.three_rpr` -- the planar 3-RPR

Each package declares its models (``MODELS``); :mod:`pmdyn.formulations.registry` finds them, and those of
the entry-point group ``pmdyn.mechanisms``. The mechanism packages sit above the generic layers: they import
description, symbolic, codegen, kinematics, formulations, viz and peers; no generic module imports them.
"""

from pkgutil import extend_path

from ..lazy import exports as _exports

__path__ = extend_path(__path__, __name__)      # a pmdyn/mechanisms/<name>/ elsewhere on sys.path is found too

_LAZY = {"SRSPMParameters": ".srspm.parameters", "SixRSSParameters": ".six_rss.description"}
__all__ = list(_LAZY)
__getattr__ = _exports(__name__, _LAZY, globals())
