"""Runs of the three controllers under stated conditions, one at a time or as a sweep on any executor .

A *case* is a plain dict (picklable, so that it can be sent to another process or a cluster): ``model`` (a
registered model's name; default :func:`~pmdyn.formulations.registry.default_model`), ``reference`` (``circle``,
``lissajous``, ``square4``, ``square2``, placed in the model's workspace), ``controller`` (``ctc``, ``osc``,
``mpc``) and the
keywords of a condition (e.g. :data:`pmdyn.mechanisms.srspm.control.CONDITIONS`): ``rate`` (Hz), ``delay``
(samples), ``noise`` (the actuated coordinates' unit), ``seed``, ``force_limit`` (the input unit) and ``plant`` (the keywords of :func:`~pmdyn.control.loop.perturb`). :func:`run_case` runs
one and returns its :func:`~pmdyn.control.loop.summary` (and the arrays with ``arrays=True``); :func:`sweep`
maps it over many cases with a ``concurrent.futures`` executor (a process pool by default, or a
``dask.distributed`` client's executor), with a progress bar.

Example
-------
>>> from pmdyn.control.study import run_case
>>> row = run_case({"reference": "circle", "controller": "osc", "t_end": 0.05})
>>> sorted(row)[:3]
['controller', 'cpu_median', 'cpu_p99']
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import threading

import numpy as np

from ..formulations.registry import default_model
from .loop import input_limit, run_loop, summary
from .names import CONTROLLERS, REFERENCES        # (one list of names: the command line reads it too)

__all__ = ["run_case", "sweep", "perturbed_cases", "REFERENCES", "CONTROLLERS", "reference", "controller"]



def reference(name, task=None):
    """The reference called ``name`` (:data:`REFERENCES`) placed in the workspace of ``task``'s model
    (:func:`pmdyn.control.tracking.placed` in :func:`pmdyn.control.workspace.workspace`); ``task`` None: the
    thesis model's. For the SRSPM these are the thesis's references.

    Examples
    --------
    >>> from pmdyn.formulations.extended import TaskSpace
    >>> ref = reference("circle", TaskSpace("3rpr"))
    >>> ref(0.0)[0].shape
    (3,)
    """
    from ..errors import ParameterError
    from .tracking import placed
    from .workspace import position_index, workspace
    if name not in REFERENCES:
        raise ParameterError(f"reference must be one of {', '.join(REFERENCES)}, got {name!r}")
    task = _model() if task is None else task
    centre, half = workspace(task)
    return placed(name, centre, half, position_index(task.spec))


def controller(name, task, ref, force_limit):
    """The controller called ``name`` (:data:`CONTROLLERS`) on the model ``task``."""
    from .mpc import ModelPredictive
    from .operational import OperationalSpace
    from .tracking import ComputedTorque
    from ..errors import ParameterError
    if name == "ctc":
        return ComputedTorque(task, ref)
    if name == "osc":
        return OperationalSpace(task, ref)
    if name == "mpc":
        return ModelPredictive(task, ref, force_limit)
    raise ParameterError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")


_LOCAL = threading.local()        # one set of models per thread: a model's compiled buffers are not shared


def _model(params_key=None, model=None):
    from ..formulations.extended import specification
    from ..simulation.simulate import make_formulation
    from .loop import perturb
    model = default_model() if model is None else model
    key = (model, repr(params_key))
    _MODELS = _LOCAL.__dict__.setdefault("models", {})
    if key not in _MODELS:
        base = specification(model).default_parameters()
        _MODELS[key] = make_formulation("ecs-task", base if params_key is None else perturb(base, **params_key),
                                        model=model)
    return _MODELS[key]


def run_case(case, arrays=False):
    """Run one case (see the module docstring); returns the summary dict with the case's fields (and ``t``,
    ``pose``, ``desired``, ``forces``, ``demand``, ``error`` arrays with ``arrays=True`` or a true ``arrays``
    entry in the case)."""
    case = dict(case)
    arrays = bool(case.pop("arrays", arrays))
    model = case.get("model") or default_model()
    task = _model(None, model)
    ref = reference(case.get("reference", "circle"), task)
    limit = case["force_limit"] if "force_limit" in case else input_limit(task)
    ctl = controller(case.get("controller", "ctc"), task, ref, limit)
    plant = case.get("plant")
    res = run_loop(ctl, plant=None if plant is None else _model(plant, model), rate=case.get("rate", 1000.0),
                   delay=case.get("delay", 0), noise=case.get("noise", 0.0), seed=case.get("seed"),
                   force_limit=limit, t_end=case.get("t_end"))
    row = {k: v for k, v in case.items() if k != "plant"}
    row.update(summary(res, settle=min(0.2, res.t[-1] / 2)))
    row["wall_s"] = res.wall_time
    if hasattr(ctl, "violations"):
        row["violation"] = max(ctl.violations)
        row["osqp_median"] = float(np.median(ctl.solve_times))
        row["osqp_p99"] = float(np.percentile(ctl.solve_times, 99))
    if arrays:
        row.update(t=res.t, pose=res.pose, desired=res.desired, forces=res.forces, demand=res.demand,
                   error=res.error, saturated=res.saturated, solve_s=res.solve_s, cpu_s=res.cpu_s)
    return row


def perturbed_cases(n, seed=0, reference="circle", controller="osc", t_end=None, mass_spread=0.2, payload=(0, 5),
                    noise=1e-5, delay=1, model=None):
    """``n`` robustness cases of ``model``: platform mass scale uniform in ``1 +- mass_spread``, a payload uniform
    in ``payload`` (kg), the noise (in the actuated coordinates' unit) seeded per case; the numbers drawn from
    ``numpy.random.default_rng(seed)``; the input limit that of :func:`run_case`'s default."""
    rng = np.random.default_rng(seed)
    named = model is not None
    model = default_model() if model is None else model
    limit = input_limit(_model(None, model))
    cases = []
    for i in range(int(n)):
        cases.append({**({"model": model} if named else {}),
                      "reference": reference, "controller": controller, "t_end": t_end, "delay": delay,
                      "noise": noise, "seed": int(rng.integers(2 ** 31)), "force_limit": limit,
                      "plant": {"platform_mass_scale": float(rng.uniform(1 - mass_spread, 1 + mass_spread)),
                                "payload": float(rng.uniform(*payload))}})
    return cases


def _bar(done, total, stream):
    width = 30
    k = int(width * done / total)
    stream.write(f"\rsweep [{'#' * k}{'.' * (width - k)}] {done}/{total}")
    if done == total:
        stream.write("\n")
    stream.flush()


def sweep(cases, executor=None, progress=True, workers=None):
    """Run the cases on ``executor`` (any ``concurrent.futures.Executor``: ``None`` starts a process pool of
    ``workers`` processes, default the CPU count; a ``dask.distributed.Client(...).get_executor()`` runs them on
    a cluster). Returns the rows in the order of ``cases``; ``progress`` draws a bar on stderr."""
    cases = list(cases)
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count())
    try:
        futures = {executor.submit(run_case, c): i for i, c in enumerate(cases)}
        rows = [None] * len(cases)
        done = 0
        for fut in cf.as_completed(futures):
            rows[futures[fut]] = fut.result()
            done += 1
            if progress:
                _bar(done, len(cases), sys.stderr)
        return rows
    finally:
        if own:
            executor.shutdown()
