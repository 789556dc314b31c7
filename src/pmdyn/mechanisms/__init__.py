"""pmdyn.mechanisms: the mechanisms, one package each, written in the description language.

* :mod:`pmdyn.mechanisms.chains` -- small checks of the engine (double pendulum, four-bar, spatial chain)
* one package per mechanism, ``pmdyn.mechanisms.<name>`` (the SRSPM, the 6-RSS, the planar 3-RPR, ...), each
  holding everything of its own

Each package declares its models (``MODELS``); :mod:`pmdyn.formulations.registry` finds them, and those of
the entry-point group ``pmdyn.mechanisms``. The mechanism packages sit above the generic layers: they import
description, symbolic, codegen, kinematics, formulations, viz and peers; no generic module imports them.
"""

from pkgutil import extend_path

__path__ = extend_path(__path__, __name__)      # a pmdyn/mechanisms/<name>/ elsewhere on sys.path is found too

__all__: list = []       # nothing of a mechanism is named here: each package exports its own
