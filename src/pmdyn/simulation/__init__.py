"""pmdyn.simulation: the ``simulate`` API and trajectories of any registered mechanism (the integrators are
:mod:`pmdyn.ode`, re-exported here)."""

from . import integrators  # noqa: F401  (the older path of pmdyn.ode)
from ..ode import Solution, dop853, integrate, rk4, rkf45
from .simulate import Trajectory, csv_header, formulations, make_formulation, read_csv, simulate

__all__ = ["csv_header", "Solution", "Trajectory", "dop853", "integrate", "formulations", "make_formulation", "read_csv", "rk4",
           "rkf45", "simulate"]
