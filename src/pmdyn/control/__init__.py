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

from ..lazy import exports as _exports

# loaded on first use: the command line's parser needs only the names of the controllers and references
# (pmdyn.control.study), and a simulation none of it
_TABLE = {**dict.fromkeys(["KP", "KV", "ComputedTorque", "ReferenceTrajectory", "TrackingResult", "circle",
                           "error_ode_solution", "lissajous", "placed", "rectangle", "simulate_tracking",
                           "task_trajectory"], ".tracking"),
          **dict.fromkeys(["OperationalSpace", "input_map", "task_model"], ".operational"),
          **dict.fromkeys(["LoopResult", "input_limit", "perturb", "run_loop", "summary"], ".loop"),
          "ModelPredictive": ".mpc"}

__all__ = ["ReferenceTrajectory", "task_trajectory", "circle", "lissajous", "rectangle", "placed", "ComputedTorque",
           "TrackingResult", "simulate_tracking", "error_ode_solution", "KP", "KV",
           "OperationalSpace", "input_map", "task_model", "input_limit", "LoopResult", "perturb", "run_loop",
           "summary", "ModelPredictive"]

__getattr__ = _exports(__name__, _TABLE, globals())


def __dir__():
    return sorted(set(globals()) | set(_TABLE))
