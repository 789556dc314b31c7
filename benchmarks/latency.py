"""Latency: what a user waits for around the compiled paths, as same-run alternating ratios with their spread.

    .venv/bin/python benchmarks/latency.py [--quick] [--cold]     (this section alone; make bench runs it too)
    THESIS_CPP_DIR=/path/to/SRSPM_dynamics ...                      (with the companion's program beside it)

Every row is the 1 s SRSPM free fall (ECS -> task space, the thesis's RKF45 settings, 100 outputs) unless said:

* ``warm_process``: ``pmdyn simulate ... --output run.csv`` as a whole process, spawn to exit, every kernel cached,
  alternating with the companion's ECS -> task program (``THESIS_CPP_DIR``, built by benchmarks/companion.py;
  skipped with a message when unset) and with a bare ``python -c "import numpy"`` (what any such Python program
  pays before pmdyn does anything); per-pair ratios, median and min-max.
* ``first_call``: fresh processes (warm cache) report the time of importing numpy and scipy, then of ``import
  pmdyn`` plus the first ``pmdyn.simulate`` call, then of a second call, and whether sympy was imported.
* ``per_call``: in this process, ``pmdyn.simulate`` against its integration alone (the trajectory's ``seconds``),
  alternating: the overhead of building the formulation and the outputs; ``ExtendedTask().rhs`` (checked) against
  ``rhs_unchecked`` (the same kernel through ctypes), alternating: the checked call runs in C
  (:mod:`pmdyn.codegen.fastcall`), so it can be the faster of the two.
* ``cold`` (``--cold``): model to first trajectory with an empty cache, per mechanism, in a fresh process each
  (the derivation, generation and compilation a new mechanism gets).

Nothing here asserts a time. Python started with ``PYTHONDONTWRITEBYTECODE`` compiles every module on each start:
the child processes run without it, as an installed package does (its bytecode written once).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
X0 = ["0", "0", "1.1", "0", "0", "0"]
FREE_FALL = dict(t_end=1.0, samples=100)
COLD_MODELS = {"srspm": [0, 0, 1.1, 0, 0, 0], "six-rss": [0, 0, 0.3, 0, 0, 0], "3rpr": [0.05, -0.05, 0.1]}


def spread(samples, scale=1.0) -> dict:
    """median, min and max of samples (times ``scale``), and their number."""
    return dict(median=statistics.median(samples) * scale, min=min(samples) * scale, max=max(samples) * scale,
                n=len(samples))


def _env():
    env = dict(os.environ, PMDYN_PROGRESS="0")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _wall(cmd, cwd=None, env=None) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{cmd[0]} exited with {res.returncode}: {res.stderr.decode()[-800:]}")
    return dt


def _companion_program(log):
    """(path of the companion's ECS -> task program, its folder) or (None, why)."""
    root = os.environ.get("THESIS_CPP_DIR")
    if not root:
        return None, "THESIS_CPP_DIR is not set: the companion's program was not timed"
    sys.path.insert(0, str(HERE))
    import companion
    try:
        info = companion.build(Path(root), "ecs-task", log)
    except Exception as exc:                          # no compiler, no GSL, a missing folder: say why
        return None, f"the companion's ECS -> task program could not be built: {str(exc)[:300]}"
    return info["timed"], str(Path(info["timed"]).parent)


def warm_process(pairs: int, log=print) -> dict:
    """The warm ``pmdyn simulate`` process against the companion's program and a bare numpy+scipy process."""
    env = _env()
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "run.csv")
        pmdyn_cmd = [sys.executable, "-m", "pmdyn", "simulate", "--x0", *X0, "--t-end", "1", "--samples", "100",
                     "--output", out]
        bare_cmd = [sys.executable, "-c", "import numpy"]
        _wall(pmdyn_cmd, env=env)                     # kernels and bytecode in place (not timed)
        _wall(bare_cmd, env=env)
        exe, where = _companion_program(log)
        rows = {"pmdyn": [], "bare_python": []}
        if exe is not None:
            rows["companion"] = []
            _wall([exe], cwd=where)
        for _ in range(pairs):
            rows["pmdyn"].append(_wall(pmdyn_cmd, env=env))
            rows["bare_python"].append(_wall(bare_cmd, env=env))
            if exe is not None:
                rows["companion"].append(_wall([exe], cwd=where))
    result = {name: spread(v, 1e3) for name, v in rows.items()}
    result["unit"] = "ms"
    result["ratio_to_bare_python"] = spread([a / b for a, b in zip(rows["pmdyn"], rows["bare_python"])])
    result["beyond_bare_python_ms"] = spread([a - b for a, b in zip(rows["pmdyn"], rows["bare_python"])], 1e3)
    if exe is not None:
        result["ratio_to_companion"] = spread([a / b for a, b in zip(rows["pmdyn"], rows["companion"])])
    else:
        result["companion_skipped"] = where
    return result


_FIRST_CALL = """
import json, sys, time
t0 = time.perf_counter()
import numpy, scipy, scipy.integrate
t1 = time.perf_counter()
import pmdyn
traj = pmdyn.simulate([0, 0, 1.1, 0, 0, 0], t_end=1.0, samples=100)
t2 = time.perf_counter()
pmdyn.simulate([0, 0, 1.1, 0, 0, 0], t_end=1.0, samples=100)
t3 = time.perf_counter()
print(json.dumps(dict(numpy_scipy=t1 - t0, first=t2 - t1, second=t3 - t2, sympy="sympy" in sys.modules,
                      integration=traj.seconds)))
"""


def first_call(repeats: int) -> dict:
    """The first ``pmdyn.simulate`` call in fresh processes with a warm cache."""
    env = _env()
    runs = []
    for k in range(repeats + 1):
        res = subprocess.run([sys.executable, "-c", _FIRST_CALL], capture_output=True, text=True, env=env)
        if res.returncode != 0:
            raise RuntimeError(res.stderr[-1500:])
        if k:                                         # the first run writes what is missing: not counted
            runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    out = {name: spread([r[name] for r in runs], 1e3) for name in ("numpy_scipy", "first", "second", "integration")}
    out["first_beyond_integration"] = spread([r["first"] - r["integration"] for r in runs], 1e3)
    out["sympy_imported"] = any(r["sympy"] for r in runs)
    out["unit"] = "ms"
    return out


def per_call(pairs: int, inner: int) -> dict:
    """In this process: the whole simulate call against its integration, and rhs checked against unchecked."""
    import numpy as np

    import pmdyn
    from pmdyn.mechanisms.srspm.specification import ExtendedTask

    x0 = [0, 0, 1.1, 0, 0, 0]
    pmdyn.simulate(x0, **FREE_FALL)
    calls, integ = [], []
    for _ in range(pairs):
        t0 = time.perf_counter()
        traj = pmdyn.simulate(x0, **FREE_FALL)
        calls.append(time.perf_counter() - t0)
        integ.append(traj.seconds)
    form = ExtendedTask()
    y = form.initial_state(x0)
    checked, unchecked = [], []
    for _ in range(pairs):
        for fn, into in ((form.rhs, checked), (form.rhs_unchecked, unchecked)):
            t0 = time.perf_counter()
            for _ in range(inner):
                fn(0.0, y)
            into.append((time.perf_counter() - t0) / inner)
    return dict(simulate_ms=spread(calls, 1e3), integration_ms=spread(integ, 1e3),
                overhead_ms=spread([a - b for a, b in zip(calls, integ)], 1e3),
                rhs_checked_us=spread(checked, 1e6), rhs_unchecked_us=spread(unchecked, 1e6),
                checks_us=spread([a - b for a, b in zip(checked, unchecked)], 1e6),
                ratio_checked_to_unchecked=spread([a / b for a, b in zip(checked, unchecked)]),
                state_finite=bool(np.isfinite(y).all()))


def rhs_against_pinocchio(pairs: int, inner: int) -> dict | None:
    """One checked ``ExtendedTask().rhs`` call against one Pinocchio ``constraintDynamics`` of the same SRSPM (24
    dof, six loop constraints) at the same moving state, alternating: None without Pinocchio (``make peers``)."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    import numpy as np

    from pmdyn.mechanisms.srspm import pinocchio as ps
    from pmdyn.mechanisms.srspm.specification import ExtendedTask

    peer = ps.build()
    form = ExtendedTask()
    x = np.array([0, 0, 1.1, 0, 0, 0]) + np.array([0.02, -0.03, 0.05, 0.03, -0.02, 0.05])
    xd = np.array([0.1, -0.2, 0.3, 0.2, 0.1, -0.3])
    q, v = ps.to_pinocchio(peer, x, xd)
    y = np.concatenate([x, xd])
    tau = np.zeros(peer.model.nv)
    m, d, cm, cd, prox = peer.model, peer.data, peer.cmodels, peer.cdatas, peer.prox
    rhs = form.rhs
    rhs(0.0, y)
    ours, theirs = [], []
    for _ in range(pairs):
        t0 = time.perf_counter()
        for _ in range(inner):
            rhs(0.0, y)
        ours.append((time.perf_counter() - t0) / inner)
        t0 = time.perf_counter()
        for _ in range(inner):
            pin.constraintDynamics(m, d, q, v, tau, cm, cd, prox)
        theirs.append((time.perf_counter() - t0) / inner)
    return dict(rhs_checked_us=spread(ours, 1e6), pinocchio_constraintDynamics_us=spread(theirs, 1e6),
                ratio=spread([a / b for a, b in zip(ours, theirs)]))


_COLD = """
import json, sys, time
model, x0 = sys.argv[1], json.loads(sys.argv[2])
t0 = time.perf_counter()
import pmdyn
pmdyn.simulate(x0, model=model, t_end=0.1, samples=10)
print(json.dumps(dict(seconds=time.perf_counter() - t0)))
"""


def cold(log=print) -> dict:
    """Model to first trajectory with an empty cache, per mechanism (one fresh process each)."""
    out = {}
    for model, x0 in COLD_MODELS.items():
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(_env(), PMDYN_CACHE_DIR=tmp)
            res = subprocess.run([sys.executable, "-c", _COLD, model, json.dumps(x0)], capture_output=True,
                                 text=True, env=env)
            if res.returncode != 0:
                raise RuntimeError(res.stderr[-1500:])
            out[model] = json.loads(res.stdout.strip().splitlines()[-1])["seconds"]
            log(f"latency: cold {model}: {out[model]:.1f} s")
    return dict(seconds=out, what="an empty cache: derivation, generation, compilation and a 0.1 s run, ecs-task")


def latency_section(quick=False, with_cold=False, log=print) -> dict:
    pairs = 5 if quick else 15
    sec = dict(warm_process=warm_process(pairs, log), first_call=first_call(3 if quick else 9),
               per_call=per_call(pairs, 200 if quick else 2000),
               rhs_against_pinocchio=rhs_against_pinocchio(4 * pairs, 50 if quick else 500))   # (short, many pairs: a
               # load burst spoils few of them)
    if with_cold:
        sec["cold"] = cold(log)
    return sec


def print_section(sec, print=print):
    w = sec["warm_process"]
    print(f"latency: warm `pmdyn simulate` process {w['pmdyn']['median']:.0f} ms "
          f"({w['pmdyn']['min']:.0f}-{w['pmdyn']['max']:.0f}); bare numpy process "
          f"{w['bare_python']['median']:.0f} ms; pmdyn beyond it {w['beyond_bare_python_ms']['median']:.0f} ms")
    if "ratio_to_companion" in w:
        r = w["ratio_to_companion"]
        print(f"latency: ratio to the companion's program {r['median']:.1f} ({r['min']:.1f}-{r['max']:.1f})")
    else:
        print(f"latency: {w['companion_skipped']}")
    f = sec["first_call"]
    print(f"latency: fresh process: numpy+scipy {f['numpy_scipy']['median']:.0f} ms, first simulate "
          f"{f['first']['median']:.0f} ms ({f['first']['min']:.0f}-{f['first']['max']:.0f}; its integration "
          f"{f['integration']['median']:.1f} ms), second {f['second']['median']:.1f} ms, sympy imported: "
          f"{f['sympy_imported']}")
    p = sec["per_call"]
    print(f"latency: per call: simulate {p['simulate_ms']['median']:.2f} ms, integration "
          f"{p['integration_ms']['median']:.2f} ms, overhead {p['overhead_ms']['median']:.2f} ms; rhs checked "
          f"{p['rhs_checked_us']['median']:.2f} us vs unchecked {p['rhs_unchecked_us']['median']:.2f} us "
          f"(checks {p['checks_us']['median']:.2f} us, {p['checks_us']['min']:.2f}-{p['checks_us']['max']:.2f})")
    r = sec.get("rhs_against_pinocchio")
    if r is None:
        print("latency: Pinocchio is not installed: the rhs call was not compared with constraintDynamics")
    else:
        print(f"latency: checked rhs {r['rhs_checked_us']['median']:.2f} us vs Pinocchio constraintDynamics "
              f"{r['pinocchio_constraintDynamics_us']['median']:.1f} us: ratio {r['ratio']['median']:.3f} "
              f"({r['ratio']['min']:.3f}-{r['ratio']['max']:.3f})")
    if "cold" in sec:
        print("latency: cold " + ", ".join(f"{m} {s:.1f} s" for m, s in sec["cold"]["seconds"].items()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--cold", action="store_true", help="also the cold model-to-trajectory times (minutes)")
    ap.add_argument("--output", help="write the section as JSON here")
    args = ap.parse_args(argv)
    sec = latency_section(args.quick, args.cold)
    print_section(sec)
    if args.output:
        Path(args.output).write_text(json.dumps(sec, indent=2) + "\n")


if __name__ == "__main__":
    main()
