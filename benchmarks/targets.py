"""Issue 8's, 15's and 17's performance targets, read from the records of benchmarks/run.py, benchmarks/peers.py and
benchmarks/control.py.

    .venv/bin/python benchmarks/targets.py        (the last step of `make bench`)

Prints one line per target (value, target, met or missed) and writes benchmarks/targets.json. Only reports:
no test asserts a timing. A ratio to the thesis's C++ comes only from the `companion` section of results.json
(both sides timed in the same run, alternating, on the machine it names); without it the target is skipped.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def targets(results: dict, peers: dict | None, control: dict | None = None) -> list[dict]:
    rows = []
    c = results.get("compiled_task_space", {})
    comp = results.get("companion") or {}
    progs = comp.get("programs", {})
    ecs = progs.get("ecs-task")
    if ecs:
        for limit in (0.25, 0.03):
            rows.append(dict(target=f"1 s free fall (ECS -> task, RKF45) / thesis C++, same run [{limit:g}x]",
                             value=ecs["ratio"], limit=limit, unit="x",
                             detail=f"{ecs['pmdyn_ms']:.2f} ms vs {ecs['cpp_ms']:.2f} ms, medians of "
                                    f"{ecs['pairs']} alternating pairs"))
    else:
        why = comp.get("skipped") or comp.get("failed", {}).get("ecs-task") or "no companion section in results.json"
        for limit in (0.25, 0.03):
            rows.append(dict(target=f"1 s free fall (ECS -> task, RKF45) / thesis C++, same run [{limit:g}x]",
                             value=None, limit=limit, unit="x", detail=f"skipped: {why[:160]}"))
    if progs:
        for key, r in progs.items():
            rows.append(dict(target=f"free fall, {r['label']} / its thesis C++ program, same run",
                             value=r["ratio"], limit=0.1, unit="x",
                             detail=f"{r['pmdyn_ms']:.2f} ms vs {r['cpp_ms']:.2f} ms"))
        for key, why in comp.get("failed", {}).items():
            rows.append(dict(target=f"free fall, {key} / its thesis C++ program, same run", value=None, limit=0.1,
                             unit="x", detail=f"skipped: the C++ was not built or run: {why[:120]}"))
    else:
        rows.append(dict(target="every formulation's free fall / its thesis C++ program, same run", value=None,
                         limit=0.1, unit="x",
                         detail=f"skipped: {comp.get('skipped', 'no companion section in results.json')[:160]}"))
    lim = comp.get("rhs_limit_ecs_task", {})
    if "limit_ratio_to_cpp" in lim:
        rows.append(dict(target="ECS -> task free fall, its right-hand sides alone / thesis C++ [limit, no target]",
                         value=lim["limit_ratio_to_cpp"], limit=None, unit="x",
                         detail=f"{lim['rhs_calls']} x {lim['kernel_us_c_loop']:.2f} us = {lim['rhs_limit_ms']:.2f} ms "
                                f"(C loop) vs C++ {lim['cpp_ms']:.2f} ms; whole simulate {lim['simulate_ms']:.2f} ms"))
    if "free_fall_compiled_ms" in c:
        rows.append(dict(target="inverse-dynamics operations / Khalil & Guegan's 2078",
                         value=c["inverse_total_ops"] / c["khalil_guegan_ops"], limit=1.0, unit="x",
                         detail=f"{c['inverse_total_ops']} ops (generated {c['inverse_kernel_cse_ops']} + "
                                f"6x6 solve {sum(c['inverse_solve_flops'].values())})"))
    if peers:
        pc = peers.get("per_call", {})
        if pc:
            rows.append(dict(target="one right-hand side / one Pinocchio constraintDynamics call",
                             value=pc["ratio"], limit=0.2, unit="x",
                             detail=f"{pc['pmdyn_ecs_task_rhs_s'] * 1e6:.1f} us vs "
                                    f"{pc['pinocchio_constraintDynamics_s'] * 1e6:.1f} us"))
        mj = peers.get("mujoco", {})
        pairs = [p for p in mj.get("equal_accuracy", []) if p.get("ratio") is not None]
        if pairs:
            p = min(pairs, key=lambda p: abs(p["dt"] - 1e-4))      # the "small time step"
            rows.append(dict(target=f"equal-accuracy 1 s simulation / MuJoCo (RK4, dt = {p['dt']:g} s)",
                             value=p["ratio"], limit=0.05, unit="x",
                             detail=f"pmdyn rkf45 tol {p['pmdyn_tol']:g}: {p['pmdyn_integration_seconds'] * 1e3:.1f} ms "
                                    f"vs MuJoCo {p['mujoco_seconds'] * 1e3:.0f} ms at pose deviation <= "
                                    f"{p['level']:.1e}"))
        eq = peers.get("equal_accuracy", {}).get("thesis_rkf45_accuracy", {})
        if eq.get("ratio") is not None:
            rows.append(dict(target="equal-accuracy 1 s simulation / Pinocchio (RK4) [reported, no target]",
                             value=eq["ratio"], limit=None, unit="x",
                             detail=f"pose deviation <= {eq['level']:.1e}"))
    rows += control_targets(control)
    for r in rows:
        r["met"] = None if r["limit"] is None or r["value"] is None else bool(r["value"] <= r["limit"])
    return rows


def control_targets(control: dict | None) -> list[dict]:
    """Issue 15's speed targets from benchmarks/control.json (benchmarks/control.py)."""
    if not control:
        return [dict(target="issue 15: compiled control step, circle run, MPC p99, 200-run sweep", value=None,
                     limit=None, unit="", detail="skipped: no benchmarks/control.json (run benchmarks/control.py)")]
    rows = []
    def avg(v):
        return "?" if not v else "/".join(f"{x:.2f}" for x in v)
    load = f"load average {avg(control.get('load_before'))} -> {avg(control.get('load_after'))}"
    for name, s in control.get("steps", {}).items():
        rows.append(dict(target=f"one compiled {name} step in the closed loop (median) [us]", value=s["in_loop_median_us"],
                         limit=10.0, unit="us",
                         detail=f"p99 {s['in_loop_p99_us']:.2f} us; from Python {s['compiled_python_call_us']:.1f} us vs "
                                f"numpy {s['numpy_us']:.1f} us ({s['ratio']:.1f}x, same run)"))
    for name, c in control.get("circle", {}).items():
        rows.append(dict(target=f"whole compiled closed-loop circle run, {name}, 1 kHz [s] (0.1 x thesis 0.552 s)",
                         value=c["compiled_median_s"], limit=c["target_s"], unit="s",
                         detail=f"median; {c['compiled_min_s'] * 1e3:.1f}..{c['compiled_max_s'] * 1e3:.1f} ms; Python loop "
                                f"{c['python_median_s']:.2f} s ({c['ratio_python']:.0f}x, same run); {load}"))
    m = control.get("mpc_square2")
    if m:
        rows.append(dict(target="MPC step p99 on the 2 s square, wall clock [ms]", value=m["wall_p99_ms"],
                         limit=m["target_ms"], unit="ms",
                         detail=f"median {m['wall_median_ms']:.3f} ms; CPU median {m['cpu_median_ms']:.3f} ms p99 "
                                f"{m['cpu_p99_ms']:.3f} ms; OSQP median {m['osqp_median_ms']:.3f} ms; {load}"))
        rows.append(dict(target="MPC step p99 on the 2 s square, CPU time [ms]", value=m["cpu_p99_ms"],
                         limit=m["target_ms"], unit="ms", detail=f"{m['steps']} steps"))
    s = control.get("sweep")
    if s:
        rows.append(dict(target=f"robustness sweep of {s['runs']} runs on {s['workers']} workers [s]",
                         value=s["wall_s"] if s["runs"] >= 200 else None, limit=s["target_s"], unit="s",
                         detail=(f"{s['runs']} perturbed {s['controller']} {s['reference']} runs of {s['run_s']:.2f} s, "
                                 f"{s['wall_s']:.1f} s" + ("" if s["runs"] >= 200 else " (quick: fewer than 200, "
                                                           "no verdict)") + f"; {load}")))
    return rows


def main(argv=None):
    res_path, peers_path = HERE / "results.json", HERE / "peers.json"
    if not res_path.is_file():
        sys.exit("benchmarks/results.json is missing: run benchmarks/run.py first")
    results = json.loads(res_path.read_text())
    peers = json.loads(peers_path.read_text()) if peers_path.is_file() else None
    control_path = HERE / "control.json"
    control = json.loads(control_path.read_text()) if control_path.is_file() else None
    rows = targets(results, peers, control)
    print(f"\n{'target':78s} {'value':>8s} {'limit':>6s}  result")
    for r in rows:
        lim = "" if r["limit"] is None else f"{r['limit']:.2f}"
        verdict = ("skipped" if r["value"] is None else "-") if r["met"] is None else ("met" if r["met"] else "MISSED")
        value = "-" if r["value"] is None else f"{r['value']:.3f}"
        print(f"{r['target']:78s} {value:>8s} {lim:>6s}  {verdict}   ({r['detail']})")
    (HERE / "targets.json").write_text(json.dumps(rows, indent=2) + "\n")
    print("wrote benchmarks/targets.json")


if __name__ == "__main__":
    main()
