"""Benchmarks of the generated numerics, as ratios against named baselines.

    make bench            (or: .venv/bin/python benchmarks/run.py [--quick])

For each model: raw and CSE'd operation counts, generated code size, generation and compile time (fresh,
in a temporary cache), the kernel's per-call time (median of many calls), one constrained forward-dynamics
evaluation, and -- for the SRSPM -- the 1 s free fall with the thesis's RKF45 settings. With THESIS_CPP_DIR set
(a work tree of the companion repository), the thesis's six C++ free-fall programs are built outside this
repository and timed here alternately with the matching pmdyn call (benchmarks/companion.py): the `companion`
section, the only place a ratio to the C++ comes from. The `latency` section (benchmarks/latency.py): the warm
`pmdyn simulate` process against the companion's program, the first call in a fresh process, the per-call
overhead and (full runs) the cold model-to-trajectory time per mechanism. The `generation` section (benchmarks/generation.py,
full runs): per model and per kernel, the derivation, generation and compile seconds of a fresh process with an empty
cache. The companion's published 1000-run means are context only.
Writes benchmarks/results.json. Tests never assert these timings.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pmdyn.data import companion_timings

HERE = Path(__file__).resolve().parent


def median_time(fn, repeats, inner=1):
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return statistics.median(samples)


def kernel_rows(quick):
    from pmdyn.codegen.model import Model
    from pmdyn.formulations import Projection, multipliers, solve_spd
    from pmdyn.mechanisms.chains import double_pendulum, four_bar, spatial_chain
    from pmdyn.mechanisms.srspm.description import extended_mechanism, parameter_values
    from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

    builders = {"double pendulum": double_pendulum, "four-bar": four_bar, "spatial chain": spatial_chain,
                "SRSPM extended space": lambda: (extended_mechanism(), parameter_values(SRSPMParameters.thesis()))}
    rows = []
    rng = np.random.default_rng(0)
    for label, build in builders.items():
        mech, vals = build()
        for backend in ("c", "python"):
            t0 = time.perf_counter()
            model = Model(mech, backend=backend)
            t_total = time.perf_counter() - t0
            meta = model.kernel.meta
            p = model.parameters(vals)
            q = rng.uniform(-0.5, 0.5, mech.n)
            if mech.n == 24:
                q[2] += 1.1
                q[18:] += 1.2
            qd = rng.uniform(-0.5, 0.5, mech.n)
            u = np.zeros(len(mech.inputs))
            inner = 200 if quick else 2000
            t_kernel = median_time(lambda: model.kernel(q, qd, u, p), 7, inner)
            T = model.evaluate(q, qd, None, p)
            if mech.k:
                t_fd = median_time(lambda: multipliers(*(lambda T: (T.M, T.h, T.G, T.J, T.gamma))(
                    model.evaluate(q, qd, None, p))), 7, inner // 10)
            else:
                t_fd = median_time(lambda: solve_spd(*(lambda T: (T.M, -T.h - T.G))(model.evaluate(q, qd, None, p))),
                                   7, inner // 10)
            rows.append(dict(model=label, backend=backend, n=mech.n, constraints=mech.k,
                             nonzeros=meta["n_out"], raw_ops=meta["raw_ops"], cse_ops=meta["cse_ops"],
                             c_bytes=meta["c_bytes"], py_bytes=meta["py_bytes"],
                             derive_s=meta["seconds"]["derive"], cse_s=meta["seconds"]["cse"],
                             print_s=meta["seconds"]["print"], compile_s=meta["seconds"]["compile"],
                             model_total_s=t_total, kernel_us=t_kernel * 1e6, forward_dynamics_us=t_fd * 1e6))
    return rows


# A ratio to the thesis's C++ needs both sides measured in the same run on the same machine (the companion's
# programs built and timed here); the companion's published 1000-run means were measured on its author's machine
# and are recorded beside our times as context only, never divided by.
# Khalil & Guegan (2004), as reproduced in the thesis's Table 1.1: kinematic model 659 '*' + 299 '+', inverse
# dynamic model 631 '*' + 489 '+' for the Gough-Stewart platform: 2078 operations in all.
KHALIL_GUEGAN_OPS = 659 + 299 + 631 + 489


def compiled_rows(quick):
    """ECS -> task space: the compiled right-hand side and inverse dynamics against the numpy path."""
    from pmdyn.mechanisms.srspm.specification import ExtendedTask
    from pmdyn.simulation.integrators import integrate

    fast, slow = ExtendedTask(), ExtendedTask(compiled=False)
    if fast.reduced is None:
        return dict(skipped="no C compiler: the compiled path is not built")
    y0 = fast.initial_state([0, 0, 1.1, 0, 0, 0])
    y = np.r_[0.02, -0.03, 1.15, 0.03, -0.02, 0.05, 0.1, -0.2, 0.3, 0.2, 0.1, -0.3]
    xdd = np.array([0.5, -0.2, 1.0, 0.3, 0.2, -0.1])
    inner = 200 if quick else 2000
    t_eval = np.linspace(0.0, 1.0, 101)
    # the integrator's and the controller's entries (rhs_unchecked, inverse_unchecked): the public rhs and
    # inverse_dynamics add their argument checks (pmdyn.validation), a few microseconds per call
    row = dict(rhs_compiled_us=median_time(lambda: fast.rhs_unchecked(0.0, y), 7, inner) * 1e6,
               rhs_numpy_us=median_time(lambda: slow.rhs_unchecked(0.0, y), 7, inner // 10) * 1e6,
               inverse_compiled_us=median_time(lambda: fast.inverse_unchecked(None, y, xdd), 7, inner) * 1e6,
               inverse_numpy_us=median_time(lambda: fast.inverse_dynamics_reference(None, y[:6], y[6:], xdd), 7,
                                            inner // 10) * 1e6)
    for label, form in (("compiled", fast), ("numpy", slow)):
        def run():
            return integrate(form.rhs_unchecked, (0.0, 1.0), y0, method="rkf45", t_eval=t_eval, rtol=1e-6, atol=1e-6,
                             h0=1e-6)
        sol = run()
        row[f"free_fall_{label}_ms"] = median_time(run, 5 if quick else 21) * 1e3
        row["free_fall_rhs_calls"] = sol.nfev
    meta, inv = fast.reduced.meta, fast.reduced.inverse_meta
    from pmdyn.codegen.reduced import solve_flops
    solve = solve_flops(6)
    by_type = inv["inverse_ops_by_type"] or {}
    row.update(inverse_kernel_cse_ops=inv["inverse_cse_ops"], inverse_ops_by_type=by_type,
               inverse_solve_flops=solve, inverse_total_ops=inv["inverse_cse_ops"] + solve["mul"] + solve["add"],
               khalil_guegan_ops=KHALIL_GUEGAN_OPS)
    row["inverse_target_met"] = row["inverse_total_ops"] < KHALIL_GUEGAN_OPS
    row.update(generate_s=meta["seconds"]["generate"], compile_s=meta["seconds"]["compile"],
               map_cse_ops=meta["map_cse_ops"], constraint_kernel_cse_ops=fast.model.constraint_kernel.meta["cse_ops"],
               dynamics_kernel_cse_ops=fast.model.kernel.meta["cse_ops"],
               companion_published_mean_ms=float(companion_timings("extended-task").mean()) * 1e3)
    return row


def free_fall_rows(quick):
    import pmdyn
    import pmdyn.errors
    from pmdyn.simulation.simulate import FORMULATIONS
    from pmdyn.simulation import make_formulation

    rows = []
    published = {name: float(companion_timings(key).mean())
                 for name, key in (("ecs-task", "extended-task"), ("ecs-actuator", "extended-actuator"),
                                   ("configuration", "configuration"), ("actuator", "actuator"), ("task", "task"))}
    for name in FORMULATIONS:
        t_end = 0.48 if "actuator" in name else 1.0      # the actuator maps stop at the singular pose
        kw = dict(formulation=name, t_end=t_end, samples=100, method="rkf45", rtol=1e-6, atol=1e-6)
        form = make_formulation(name)
        y0 = form.initial_state([0, 0, 1.1, 0, 0, 0])
        rhs_s = median_time(lambda: form.rhs_unchecked(0.0, y0), 7, 50 if quick else 500)

        def run():
            try:
                return pmdyn.simulate([0, 0, 1.1, 0, 0, 0], **kw)
            except pmdyn.errors.SimulationError as exc:
                return exc.partial

        traj = run()
        sims = [run().seconds for _ in range(3 if quick else 10)]
        med = statistics.median(sims)
        rows.append(dict(formulation=name, t_end=t_end, steps=traj.nsteps, rhs_calls=traj.nfev,
                         rhs_us=rhs_s * 1e6, simulate_ms=med * 1e3,
                         companion_published_mean_ms=published[name] * 1e3))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--output", default=str(HERE / "results.json"))
    args = ap.parse_args(argv)
    os.environ.setdefault("PMDYN_PROGRESS", "1")
    t_start = time.perf_counter()
    saved_cache = os.environ.get("PMDYN_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:           # fresh cache: generation and compile are measured
        os.environ["PMDYN_CACHE_DIR"] = tmp
        krows = kernel_rows(args.quick)
        crow = compiled_rows(args.quick)
        frows = free_fall_rows(args.quick)
        sys.path.insert(0, str(HERE))
        import companion
        # the ECS -> task limit: its right-hand sides alone, the kernel of this run called from a C loop (measured
        # here, while this run's kernel cache exists)
        rhs = companion.rhs_limit(args.quick)
    if saved_cache is None:
        os.environ.pop("PMDYN_CACHE_DIR", None)
    else:
        os.environ["PMDYN_CACHE_DIR"] = saved_cache
    # the thesis's C++ programs, timed in this run (the user's kernel cache, the C++ builds cached by source hash)
    comp = companion.companion_section(args.quick, rhs=rhs)
    # latency around the compiled paths (benchmarks/latency.py): the warm process, the first call, per-call overhead;
    # the cold model-to-trajectory times in a full run
    import latency
    lat = latency.latency_section(args.quick, with_cold=not args.quick)
    # what a new mechanism costs (benchmarks/generation.py): per model and kernel, derivation, generation and
    # compile seconds in fresh processes with empty caches (full runs only: minutes)
    import generation
    gen = generation.generation_section() if not args.quick else dict(skipped="full runs only")
    import numpy
    import scipy
    import sympy

    machine = dict(python=sys.version.split()[0], platform=platform.platform(), processor=platform.processor(),
                   cpus=os.cpu_count(), numpy=numpy.__version__, scipy=scipy.__version__, sympy=sympy.__version__)
    if "skipped" not in comp:
        comp["machine"] = machine
    out = dict(machine=machine, quick=args.quick, kernels=krows, compiled_task_space=crow, free_fall=frows,
               rhs_limit_ecs_task=rhs, companion=comp, latency=lat, generation=gen, bench_seconds=time.perf_counter() - t_start)
    Path(args.output).write_text(json.dumps(out, indent=2))
    print(f"machine: {machine}")
    print(f"\n{'model':24s} {'backend':7s} {'nnz':>5s} {'raw ops':>8s} {'CSE ops':>8s} {'C bytes':>8s} "
          f"{'derive s':>8s} {'cse s':>6s} {'cc s':>6s} {'kernel us':>9s} {'fwd dyn us':>10s}")
    for r in krows:
        print(f"{r['model']:24s} {r['backend']:7s} {r['nonzeros']:5d} {r['raw_ops']:8d} {r['cse_ops']:8d} "
              f"{r['c_bytes']:8d} {r['derive_s']:8.2f} {r['cse_s']:6.2f} {r['compile_s']:6.2f} "
              f"{r['kernel_us']:9.2f} {r['forward_dynamics_us']:10.1f}")
    print(f"\n{'formulation':14s} {'t_end s':>7s} {'steps':>6s} {'rhs':>6s} {'rhs us':>8s} {'sim ms':>8s} "
          f"{'companion published ms (its machine, context)':>46s}")
    for r in frows:
        print(f"{r['formulation']:14s} {r['t_end']:7.2f} {r['steps']:6d} {r['rhs_calls']:6d} {r['rhs_us']:8.1f} "
              f"{r['simulate_ms']:8.1f} {r['companion_published_mean_ms']:46.1f}")
    if "skipped" not in crow:
        c = crow
        print(f"\nECS -> task space, compiled vs numpy path: rhs {c['rhs_compiled_us']:.1f} vs {c['rhs_numpy_us']:.1f} us, "
              f"inverse dynamics {c['inverse_compiled_us']:.1f} vs {c['inverse_numpy_us']:.1f} us, "
              f"1 s free fall {c['free_fall_compiled_ms']:.1f} vs {c['free_fall_numpy_ms']:.1f} ms "
              f"({c['free_fall_rhs_calls']} rhs); generation {c['generate_s']:.2f} s + compile {c['compile_s']:.2f} s")
        print(f"inverse dynamics (pose, rates, accelerations -> leg forces): generated system {c['inverse_kernel_cse_ops']} "
              f"ops after CSE {c['inverse_ops_by_type']} + 6x6 solve {c['inverse_solve_flops']} = "
              f"{c['inverse_total_ops']} ops vs Khalil & Guegan {KHALIL_GUEGAN_OPS} -> "
              f"{'met' if c['inverse_target_met'] else 'MISSED'}")
        print(f"1 s free fall {c['free_fall_compiled_ms']:.1f} ms; the companion's published mean "
              f"{c['companion_published_mean_ms']:.1f} ms was measured on its author's machine (context, no ratio)")
    if "rhs_limit_ms" in rhs:
        print(f"\nECS -> task, 1 s free fall (RKF45, epsrel 0): {rhs['rhs_calls']} right-hand sides x "
              f"{rhs['kernel_us_c_loop']:.2f} us (the compiled kernel in a C loop) = {rhs['rhs_limit_ms']:.3f} ms; "
              f"through ctypes {rhs['rhs_us_python']:.2f} us per call; integration {rhs['integrate_ms']:.2f} ms")
    companion.print_table(comp)
    print()
    latency.print_section(lat)
    print()
    if "skipped" in gen:
        print(f"generation: skipped ({gen['skipped']})")
    else:
        generation.print_section(gen)
    print(f"\nbenchmark took {out['bench_seconds']:.0f} s")
    print(f"\nwrote {args.output}")


if __name__ == "__main__":
    main()
