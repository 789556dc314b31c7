"""pmdyn.simulation: integrators, the ``simulate`` API and trajectories."""

from . import integrators  # noqa: F401  (the older path of pmdyn.ode)
from ..ode import Solution, dop853, integrate, rk4, rkf45
from .simulate import CSV_HEADER, Trajectory, make_formulation, read_csv, simulate

__all__ = ["CSV_HEADER", "Solution", "Trajectory", "dop853", "integrate", "make_formulation", "read_csv", "rk4",
           "rkf45", "simulate"]
