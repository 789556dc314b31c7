"""pmdyn.control: trajectory-tracking control of any registered mechanism (thesis Chapter 7).

* :mod:`pmdyn.control.tracking` -- reference trajectories (:func:`circle`, :func:`lissajous`, :func:`rectangle`),
  the computed-torque controller :class:`ComputedTorque` and the closed-loop run :func:`simulate_tracking`.
"""

from .tracking import (KP, KV, ComputedTorque, ReferenceTrajectory, TrackingResult, circle, error_ode_solution,
                       leg_kinematics, lissajous, rectangle, simulate_tracking, task_trajectory)

__all__ = ["ReferenceTrajectory", "task_trajectory", "circle", "lissajous", "rectangle", "ComputedTorque", "TrackingResult",
           "simulate_tracking", "error_ode_solution", "leg_kinematics", "KP", "KV"]
