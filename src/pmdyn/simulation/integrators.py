"""The integrators, under their older path: this module *is* :mod:`pmdyn.ode` (same object, every name).

They live below the layers that use them (kinematics, formulations, simulation, control) so that imports flow
one way; see :mod:`pmdyn.ode`.
"""

import sys

from .. import ode as _ode

sys.modules[__name__] = _ode
