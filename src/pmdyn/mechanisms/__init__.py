"""pmdyn.mechanisms: concrete mechanisms written in the description language.

* :mod:`pmdyn.mechanisms.chains` -- small checks of the engine (double pendulum, four-bar, spatial chain)
* :mod:`pmdyn.mechanisms.srspm`, :mod:`pmdyn.mechanisms.srspm_parameters` -- the SRSPM (:class:`SRSPMParameters`)
* :mod:`pmdyn.mechanisms.six_rss` -- the 6-RSS (:class:`SixRSSParameters`)
"""

from ..lazy import exports as _exports

_LAZY = {"SRSPMParameters": ".srspm_parameters", "SixRSSParameters": ".six_rss"}
__all__ = list(_LAZY)
__getattr__ = _exports(__name__, _LAZY, globals())
