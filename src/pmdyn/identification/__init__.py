"""pmdyn.identification: the dynamic parameters of a mechanism from measured motion and inputs.

* :mod:`~pmdyn.identification.regressor` -- the actuator-space regressor tau = Y(x, xdot, xddot) pi
"""

from .regressor import ActuatorRegressor, parameter_names, standard_parameters

__all__ = ["ActuatorRegressor", "parameter_names", "standard_parameters"]
