"""pmdyn.control: trajectory-tracking control of any registered mechanism (thesis Chapter 7).

* :mod:`pmdyn.control.tracking` -- reference trajectories (:func:`circle`, :func:`lissajous`, :func:`rectangle`),
  the computed-torque controller :class:`ComputedTorque` and the closed-loop run :func:`simulate_tracking`.

Beyond the thesis (issue 15):

* :mod:`pmdyn.control.operational` -- task-space (operational-space) computed torque :class:`OperationalSpace`.
* :mod:`pmdyn.control.mpc` -- model-predictive control with OSQP, force limits as hard constraints
  (:class:`ModelPredictive`).
* :mod:`pmdyn.control.loop` -- the sampled closed loop :func:`run_loop` (zero-order hold, delay, noise,
  saturation, a plant that differs from the model: :func:`perturb`).
* :mod:`pmdyn.control.wrench` -- the thesis's wrench-transformation matrix H and conditioning maps.
* :mod:`pmdyn.control.workspace` -- the units of each model's coordinates and the box its references fill
  (:func:`placed` puts a reference there, for any task dimension).
* :mod:`pmdyn.control.compiled` -- computed torque and operational-space control as one compiled step
  (:func:`~pmdyn.control.compiled.compile_law`) and the whole closed loop in C (used by :func:`run_loop`).
"""

from .tracking import (KP, KV, ComputedTorque, ReferenceTrajectory, TrackingResult, circle, error_ode_solution,
                       lissajous, placed, rectangle, simulate_tracking, task_trajectory)

__all__ = ["ReferenceTrajectory", "task_trajectory", "circle", "lissajous", "rectangle", "placed", "ComputedTorque",
           "TrackingResult", "simulate_tracking", "error_ode_solution", "KP", "KV"]

# ---- beyond the thesis ----
from .operational import OperationalSpace, input_map, task_model  # noqa: E402
from .loop import LoopResult, input_limit, perturb, run_loop, summary  # noqa: E402
from .mpc import ModelPredictive  # noqa: E402

__all__ += ["OperationalSpace", "input_map", "task_model", "input_limit", "LoopResult", "perturb", "run_loop",
            "summary", "ModelPredictive"]
