"""pmdyn.mechanisms: concrete mechanisms written in the description language.

* :mod:`pmdyn.mechanisms.chains` -- small checks of the engine (double pendulum, four-bar, spatial chain)
* :mod:`pmdyn.mechanisms.srspm`, :mod:`pmdyn.mechanisms.srspm_parameters` -- the SRSPM (:class:`SRSPMParameters`)
* :mod:`pmdyn.mechanisms.six_rss` -- the 6-RSS (:class:`SixRSSParameters`)
"""

_LAZY = {"SRSPMParameters": "srspm_parameters", "SixRSSParameters": "six_rss"}
__all__ = list(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
