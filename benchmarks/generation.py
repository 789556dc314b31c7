"""Generation: what a new mechanism costs before its first trajectory, per model and per kernel.

    .venv/bin/python benchmarks/generation.py [--quick] [--rounds N] [--against OTHER_CHECKOUT]
    (make bench runs it too)

Each row is one fresh process with an empty kernel cache (``PMDYN_CACHE_DIR`` a new temporary directory) that
imports pmdyn and runs a 0.1 s trajectory of the model: the derivation, the generation (layout, joint CSE,
printing) and the compilation of every kernel the call needs, then the run. The process's wall time is the row's
``seconds``; each kernel's own record (its metadata in the cache) gives its derivation (building the expressions
it prints), generation and compile seconds. Models: the SRSPM in its extended configuration space (ECS -> task),
the 6-RSS, the 3-RPR and the SRSPM's configuration-space formulation.

``--against DIR`` runs every model also with the package source of another checkout (``DIR/src`` first on the
path), alternating with this one in each round, and reports the per-round ratios (this / other) with their
spread: the before/after of a change, in the same run. Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

MODELS = {
    "srspm-ecs": ("srspm", [0, 0, 1.1, 0, 0, 0], {}),
    "six-rss": ("six-rss", [0, 0, 0.3, 0, 0, 0], {}),
    "3rpr": ("3rpr", [0.05, -0.05, 0.1], {}),
    "srspm-configuration": ("srspm", [0, 0, 1.1, 0, 0, 0], {"formulation": "configuration"}),
}

_CHILD = """
import json, sys, time
model, x0, kw = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
t0 = time.perf_counter()
import pmdyn
pmdyn.simulate(x0, model=model, t_end=0.1, samples=10, **kw)
print(json.dumps(dict(seconds=time.perf_counter() - t0, package=pmdyn.__file__)))
"""


def spread(samples) -> dict:
    return dict(median=statistics.median(samples), min=min(samples), max=max(samples), n=len(samples))


def kernel_records(cache_dir: Path) -> list:
    """Every generated artefact's name and seconds (derivation, generation, compile) from its metadata."""
    rows = []
    for meta in sorted(cache_dir.glob("*/meta.json")):
        d = json.loads(meta.read_text())
        sec = d.get("seconds")
        if not sec:
            continue
        generator = d.get("generator", "")
        name = d.get("name") or generator.rsplit(".", 1)[-1]
        derive = sec.get("derive", 0.0)
        # a kernel's whole lowering (layout, substitution, counts, CSE, printing) where recorded, else its CSE
        # and printing
        generate = sec.get("generate", 0.0) + sec.get("lower", sec.get("cse", 0.0) + sec.get("print", 0.0))
        rows.append(dict(kernel=name, generator=generator, derive_s=derive, generate_s=generate,
                         compile_s=sec.get("compile", 0.0)))
    return rows


def cold_run(model: str, src: str | None = None) -> dict:
    """One fresh process with an empty cache: its wall seconds and each kernel's record."""
    name, x0, kw = MODELS[model]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PMDYN_CACHE_DIR=tmp, PMDYN_PROGRESS="0")
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        if src:
            env["PYTHONPATH"] = os.pathsep.join([src] + [p for p in [env.get("PYTHONPATH")] if p])
        res = subprocess.run([sys.executable, "-c", _CHILD, name, json.dumps(x0), json.dumps(kw)],
                             capture_output=True, text=True, env=env)
        if res.returncode != 0:
            raise RuntimeError(f"{model}: {res.stderr[-1500:]}")
        out = json.loads(res.stdout.strip().splitlines()[-1])
        if src and not out["package"].startswith(str(Path(src).resolve())):
            raise RuntimeError(f"{model}: ran {out['package']}, not the package under {src}")
        kernels = kernel_records(Path(tmp))
    totals = {k: sum(r[k] for r in kernels) for k in ("derive_s", "generate_s", "compile_s")}
    return dict(seconds=out["seconds"], kernels=kernels, **totals)


def generation_section(quick=False, rounds=None, against=None, models=None, log=print) -> dict:
    rounds = rounds or 1
    models = list(models or MODELS)
    other = str(Path(against).resolve() / "src") if against else None
    runs = {m: [] for m in models}
    other_runs = {m: [] for m in models}
    for r in range(rounds):
        for m in models:
            # alternate which goes first, so that neither always meets the same machine load
            order = [False, True] if r % 2 == 0 else [True, False]
            for use_other in (order if other else [False]):
                run = cold_run(m, other if use_other else None)
                (other_runs if use_other else runs)[m].append(run)
                log(f"generation: {m}{' (against)' if use_other else ''} round {r + 1}: {run['seconds']:.1f} s "
                    f"(derivation {run['derive_s']:.1f}, generation {run['generate_s']:.1f}, "
                    f"compile {run['compile_s']:.1f})")
    sec = dict(what="fresh process, empty cache: import, derivation, generation, compilation and a 0.1 s run",
               rounds=rounds, models={})
    for m in models:
        rs = runs[m]
        row = dict(seconds=spread([r["seconds"] for r in rs]),
                   derive_s=spread([r["derive_s"] for r in rs]), generate_s=spread([r["generate_s"] for r in rs]),
                   compile_s=spread([r["compile_s"] for r in rs]), kernels=rs[-1]["kernels"])
        if other:
            os_ = other_runs[m]
            row["against"] = dict(seconds=spread([r["seconds"] for r in os_]),
                                  derive_s=spread([r["derive_s"] for r in os_]),
                                  generate_s=spread([r["generate_s"] for r in os_]),
                                  compile_s=spread([r["compile_s"] for r in os_]),
                                  kernels=os_[-1]["kernels"])
            row["ratio"] = spread([a["seconds"] / b["seconds"] for a, b in zip(rs, os_)])
        sec["models"][m] = row
    if other:
        sec["against"] = str(against)
    return sec


def print_section(sec, print=print):
    print(f"generation ({sec['what']}; {sec['rounds']} round(s), medians):")
    for m, row in sec["models"].items():
        line = (f"generation: {m:20s} {row['seconds']['median']:6.1f} s ({row['seconds']['min']:.1f}-"
                f"{row['seconds']['max']:.1f}): derivation {row['derive_s']['median']:.1f}, generation "
                f"{row['generate_s']['median']:.1f}, compile {row['compile_s']['median']:.1f}")
        if "against" in row:
            a = row["against"]
            line += (f"; against {a['seconds']['median']:.1f} s (derivation {a['derive_s']['median']:.1f}, "
                     f"generation {a['generate_s']['median']:.1f}, compile {a['compile_s']['median']:.1f}); "
                     f"ratio {row['ratio']['median']:.2f} ({row['ratio']['min']:.2f}-{row['ratio']['max']:.2f})")
        print(line)
        for k in row["kernels"]:
            print(f"generation:     {k['kernel']:32s} derivation {k['derive_s']:6.2f} s, generation "
                  f"{k['generate_s']:6.2f} s, compile {k['compile_s']:6.2f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one round (the default)")
    ap.add_argument("--rounds", type=int, default=None, help="rounds per model (default 1)")
    ap.add_argument("--against", help="another checkout whose src/ runs alternately with this one")
    ap.add_argument("--models", help="comma-separated subset of " + ", ".join(MODELS))
    ap.add_argument("--output", help="write the section as JSON here")
    args = ap.parse_args(argv)
    models = args.models.split(",") if args.models else None
    sec = generation_section(args.quick, args.rounds, args.against, models)
    print_section(sec)
    if args.output:
        Path(args.output).write_text(json.dumps(sec, indent=2) + "\n")


if __name__ == "__main__":
    main()
