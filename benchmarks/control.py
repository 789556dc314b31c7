"""Issue 15's speed targets of the control laws: compiled against numpy steps, whole closed-loop runs, the MPC's
solve times and the 200-run robustness sweep.

    .venv/bin/python benchmarks/control.py [--quick]      (part of `make bench`, before targets.py)

Both sides of every ratio are timed in this run, alternating. The thesis's 0.552 s for its circle run is context
only (another machine, another program); the issue's target for a whole compiled circle run is the fixed number
0.1 x 0.552 s = 55 ms, reported as measured against that number. Writes benchmarks/control.json (read by
targets.py). Tests never assert these timings. The machine's load average is recorded with the numbers: on a
shared machine the wall-clock times include preemption by other jobs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

THESIS_CIRCLE_S = 0.552         # s, the thesis's reported closed-loop circle run (context only)
STEP_TARGET_S = 10e-6           # s, issue 15: one computed-torque step <= 1 % of a 1 kHz period
CIRCLE_TARGET_S = 0.1 * THESIS_CIRCLE_S
SWEEP_TARGET_S = 60.0
MPC_P99_TARGET_S = 1e-3


def load():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def alternate(a, b, pairs, inner):
    """Median per-call seconds of a() and b(), timed in alternating blocks of ``inner`` calls."""
    ta, tb = [], []
    for _ in range(pairs):
        for f, out in ((a, ta), (b, tb)):
            t0 = time.perf_counter()
            for _ in range(inner):
                f()
            out.append((time.perf_counter() - t0) / inner)
    return statistics.median(ta), statistics.median(tb)


def steps(task, quick):
    from pmdyn.control import ComputedTorque, OperationalSpace, circle, run_loop
    from pmdyn.control.compiled import compile_law
    ref = circle()
    t = 0.5
    x, xd, _ = ref(t)
    x = x + 1e-3
    out = {}
    for name, Law in (("ctc", ComputedTorque), ("osc", OperationalSpace)):
        ctl = Law(task, ref)
        law = compile_law(ctl)
        numpy_s, compiled_s = alternate(lambda: ctl.forces_unchecked(t, x, xd), lambda: law.forces_unchecked(t, x, xd),
                                        5 if quick else 11, 200 if quick else 1000)
        r = ref(t)
        _, bare_s = alternate(lambda: None, lambda: law.step(x, xd, r), 3, 200 if quick else 1000)
        res = run_loop(ctl, compiled=True)
        out[name] = dict(numpy_us=numpy_s * 1e6, compiled_python_call_us=compiled_s * 1e6,
                         compiled_step_call_us=bare_s * 1e6, ratio=numpy_s / compiled_s,
                         in_loop_median_us=float(np.median(res.solve_s)) * 1e6,
                         in_loop_p99_us=float(np.percentile(res.solve_s, 99)) * 1e6)
    return out


def circle_runs(task, quick):
    from pmdyn.control import ComputedTorque, OperationalSpace, circle, run_loop
    out = {}
    for name, Law in (("ctc", ComputedTorque), ("osc", OperationalSpace)):
        ctl = Law(task, circle())
        comp, py = [], []
        for _ in range(2 if quick else 3):               # alternating: compiled, Python, compiled, ...
            for flag, sink in ((True, comp), (False, py)):
                t0 = time.perf_counter()
                run_loop(ctl, compiled=flag)
                sink.append(time.perf_counter() - t0)
        extra = [0.0] * (3 if quick else 6)
        for i in range(len(extra)):                       # more compiled runs: cheap, and their spread says much
            t0 = time.perf_counter()
            res = run_loop(ctl, compiled=True)
            extra[i] = time.perf_counter() - t0
        comp += extra
        out[name] = dict(steps=len(res.t), compiled_median_s=statistics.median(comp), compiled_min_s=min(comp),
                         compiled_max_s=max(comp), python_median_s=statistics.median(py),
                         ratio_python=statistics.median(py) / statistics.median(comp),
                         target_s=CIRCLE_TARGET_S, thesis_s=THESIS_CIRCLE_S)
    return out


def mpc(task):
    from pmdyn.control import ModelPredictive, rectangle, run_loop
    from pmdyn.mechanisms.srspm.control import FORCE_LIMIT
    ctl = ModelPredictive(task, rectangle(0.5), FORCE_LIMIT)
    res = run_loop(ctl)
    osqp = np.array(ctl.solve_times)
    return dict(steps=len(res.t), wall_median_ms=float(np.median(res.solve_s)) * 1e3,
                wall_p99_ms=float(np.percentile(res.solve_s, 99)) * 1e3,
                cpu_median_ms=float(np.median(res.cpu_s)) * 1e3, cpu_p99_ms=float(np.percentile(res.cpu_s, 99)) * 1e3,
                osqp_median_ms=float(np.median(osqp)) * 1e3, osqp_p99_ms=float(np.percentile(osqp, 99)) * 1e3,
                iterations_median=float(np.median(ctl.iterations)), iterations_max=int(max(ctl.iterations)),
                max_violation=float(max(ctl.violations)), target_ms=MPC_P99_TARGET_S * 1e3)


def sweep_run(quick):
    from pmdyn.control.study import perturbed_cases, sweep
    n = 20 if quick else 200
    cases = perturbed_cases(n, seed=1)
    t0 = time.perf_counter()
    rows = sweep(cases, workers=2, progress=True)
    wall = time.perf_counter() - t0
    return dict(runs=n, workers=2, wall_s=wall, run_s=float(np.pi), controller="osc", reference="circle",
                per_run_median_s=statistics.median(r["wall_s"] for r in rows), target_s=SWEEP_TARGET_S)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, a 20-run sweep")
    args = ap.parse_args(argv)
    from pmdyn.mechanisms.srspm.specification import ExtendedTask
    task = ExtendedTask()
    out = dict(machine=dict(platform=platform.platform(), processor=platform.processor() or platform.machine(),
                            cpus=os.cpu_count(), python=sys.version.split()[0]), load_before=load(), quick=args.quick)
    out["steps"] = steps(task, args.quick)
    out["circle"] = circle_runs(task, args.quick)
    out["mpc_square2"] = mpc(task)
    out["sweep"] = sweep_run(args.quick)
    out["load_after"] = load()
    for name, s in out["steps"].items():
        print(f"{name} step: numpy {s['numpy_us']:.1f} us, compiled {s['compiled_python_call_us']:.1f} us from Python "
              f"({s['ratio']:.1f}x), {s['in_loop_median_us']:.2f} us in the compiled loop (median, p99 "
              f"{s['in_loop_p99_us']:.2f} us)")
    for name, c in out["circle"].items():
        print(f"{name} circle run ({c['steps']} steps): compiled {c['compiled_median_s'] * 1e3:.1f} ms (median; "
              f"{c['compiled_min_s'] * 1e3:.1f}..{c['compiled_max_s'] * 1e3:.1f}), Python {c['python_median_s']:.2f} s; "
              f"target {CIRCLE_TARGET_S * 1e3:.0f} ms")
    m = out["mpc_square2"]
    print(f"MPC square2: wall median {m['wall_median_ms']:.3f} ms p99 {m['wall_p99_ms']:.3f} ms; CPU median "
          f"{m['cpu_median_ms']:.3f} ms p99 {m['cpu_p99_ms']:.3f} ms; OSQP median {m['osqp_median_ms']:.3f} ms")
    s = out["sweep"]
    print(f"sweep: {s['runs']} runs of {s['run_s']:.2f} s on {s['workers']} workers in {s['wall_s']:.1f} s")
    print(f"load average before {out['load_before']}, after {out['load_after']}")
    (HERE / "control.json").write_text(json.dumps(out, indent=2) + "\n")
    print("wrote benchmarks/control.json")


if __name__ == "__main__":
    main()
