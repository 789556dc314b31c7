"""The ``pmdyn`` command.

    pmdyn simulate --model srspm --formulation ecs-task --x0 0 0 1.1 0 0 0 --t-end 1 --samples 100 \\
                   --method rkf45 --rtol 1e-6 --atol 1e-6 --output traj.csv
    pmdyn simulate --model six-rss --x0 0 0 0.3 0 0 0 --t-end 0.5 --output six-rss.csv
    pmdyn simulate --model 3rpr --x0 0.05 -0.05 0.1 --inputs 4 -3 2 --t-end 0.3 --output 3rpr.csv
    pmdyn models                       # the registered mechanisms, their coordinates and formulations
    pmdyn params --reading companion --output srspm.json
    pmdyn track --reference square2 --controller mpc --output run.csv   # sampled closed loop (pmdyn.tracking_cli)

Exit status: 0 on success; 1 when a simulation stopped early (e.g. at a singular configuration: the trajectory
so far is written, marked ``# partial:``); 2 on bad input or usage (nothing is computed); 130 when interrupted
(Ctrl-C: the samples computed so far are written, marked ``# partial: interrupted``). ``--output -`` writes
the CSV to standard output. Output files are checked before the computation and written atomically.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from .errors import Interrupted, ParameterError, PmdynError, PmdynWarning, SimulationError
from .files import STDOUT, check_output, write_atomic

EXIT_OK, EXIT_STOPPED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def _parser():
    ap = argparse.ArgumentParser(prog="pmdyn", description="Lagrangian dynamics of parallel manipulators")
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a free (or constantly forced) motion of a registered mechanism and "
                       "write the trajectory as CSV")
    from .formulations.extended import models
    from .simulation.simulate import formulations
    known = models()
    s.add_argument("--model", default="srspm", choices=sorted(known),
                   help="the mechanism ('pmdyn models' lists each one's coordinates and formulations)")
    names = sorted({f for spec in known.values() for f in formulations(spec)})
    s.add_argument("--formulation", default="ecs-task", choices=names,
                   help="formulation (see 'pmdyn models' for those of each model)")
    tasks = "; ".join(f"{name}: {' '.join(spec.task_columns)}" for name, spec in sorted(known.items()))
    inputs = "; ".join(f"{name}: {len(spec.actuator_columns)} {spec.inputs} in {spec.input_unit}"
                       for name, spec in sorted(known.items()))
    s.add_argument("--x0", nargs="+", type=float, required=True, metavar="X",
                   help=f"initial task coordinates of the model, one number each ({tasks})")
    s.add_argument("--xdot0", nargs="+", type=float, default=None, metavar="V",
                   help="initial rates of the task coordinates (SI units per second), as many as --x0; default at rest")
    s.add_argument("--inputs", nargs="+", type=float, default=None, metavar="U",
                   help=f"constant actuator inputs, one per actuated coordinate ({inputs}); default none")
    s.add_argument("--t-end", type=float, default=1.0, help="end time (s)")
    s.add_argument("--samples", type=int, default=100,
                   help="number of output intervals (samples + 1 rows, t = 0 included)")
    s.add_argument("--method", default="rkf45", choices=["rkf45", "dop853", "rk4"])
    s.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance of rkf45 and dop853")
    s.add_argument("--atol", type=float, default=1e-6, help="absolute tolerance of rkf45 and dop853")
    s.add_argument("--dt", type=float, default=None, help="fixed step of rk4 (s)")
    readers = ", ".join(name for name, spec in sorted(known.items()) if hasattr(spec.parameters, "from_json"))
    s.add_argument("--params", default=None, help="the model's parameters as JSON, for the models whose parameters "
                   f"have a JSON form ({readers}); default: the model's default parameters (the SRSPM: the "
                   "thesis's, companion reading)")
    s.add_argument("--output", "-o", required=True, help="CSV file to write ('-': standard output)")
    sub.add_parser("models", help="list the registered mechanisms (names for --model)")
    p = sub.add_parser("params", help="write the SRSPM parameters as JSON")
    p.add_argument("--reading", default="companion",
                   choices=["companion", "table-labels", "steel-plate", "consistent-plate"])
    p.add_argument("--gravity", type=float, default=9.8)
    p.add_argument("--output", "-o", default="-", help="JSON file to write ('-', the default: standard output)")
    # ---- issue 15: pmdyn track (pmdyn.tracking_cli) ----
    from .tracking_cli import add_parser as _add_track
    _add_track(sub)
    return ap


def _say(message):
    print(f"pmdyn: {message}", file=sys.stderr, flush=True)


def _notice(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line on stderr (the library's notices: a rebuilt cache entry, a fallback)."""
    kind = "notice" if issubclass(category, PmdynWarning) else category.__name__
    _say(f"{kind}: {message}")


def _write(traj, path):
    """Write the trajectory CSV to ``path`` (atomically) or to stdout for '-'."""
    if path == STDOUT:
        traj.write_csv(sys.stdout)
        sys.stdout.flush()
    else:
        traj.to_csv(path)


def _write_partial(traj, path):
    """Write a stopped or interrupted run's samples; returns what to say about it (one clause)."""
    where = "standard output" if path == STDOUT else path
    try:
        _write(traj, path)
    except (OSError, KeyboardInterrupt) as exc:
        why = "interrupted" if isinstance(exc, KeyboardInterrupt) else str(exc)
        return f"could not write the {len(traj.t)} samples computed so far to {where} ({why})"
    return f"wrote {len(traj.t)} samples up to t = {traj.t[-1]:.6g} s to {where}, marked '# partial'"


def _simulate(args):
    from .formulations.extended import specification
    from .simulation.simulate import formulations, simulate

    check_output(args.output, "--output")              # before any work: a long run must not be lost
    spec = specification(args.model)
    table = formulations(spec)
    if args.formulation not in table:
        raise ParameterError(f"model {spec.name!r} has no formulation {args.formulation!r}; it has "
                             f"{', '.join(sorted(table))}")
    for name, value in (("--x0", args.x0), ("--xdot0", args.xdot0)):
        if value is not None and len(value) != len(spec.task):
            raise ParameterError(f"{name} needs {len(spec.task)} numbers for model {spec.name!r} "
                                 f"({' '.join(spec.task_columns)}), got {len(value)}")
    params = None
    if args.params:
        if not hasattr(spec.parameters, "from_json"):
            raise ParameterError(f"model {spec.name!r} does not read --params ({spec.parameters.__name__} has no JSON "
                                 "form)")
        params = spec.parameters.from_json(args.params)
    try:
        traj = simulate(args.x0, args.xdot0, model=spec, formulation=args.formulation, t_end=args.t_end,
                        samples=args.samples, method=args.method, rtol=args.rtol, atol=args.atol,
                        params=params, dt=args.dt, inputs=args.inputs)
    except Interrupted as exc:                         # one line: where it stopped and what was kept
        kept = _write_partial(exc.partial, args.output) if exc.partial is not None and len(exc.partial.t) \
            else "nothing computed yet"
        _say(f"interrupted ({exc}): {kept}")
        return EXIT_INTERRUPTED
    except SimulationError as exc:
        if exc.partial is not None:
            _say(_write_partial(exc.partial, args.output))
        _say(f"simulation stopped: {exc}")               # the stop is reported even if the write failed
        return EXIT_STOPPED
    where = "standard output" if args.output == STDOUT else args.output
    try:
        _write(traj, args.output)
    except OSError as exc:                             # e.g. a full disk: any previous file is kept intact
        _say(f"error: could not write the {len(traj.t)} samples to {where}: {exc}")
        return EXIT_USAGE
    _say(f"wrote {len(traj.t)} samples to {where} ({traj.nsteps} steps, {traj.nfev} "
         f"right-hand sides, {traj.seconds * 1e3:.1f} ms)")
    return EXIT_OK


def _models(args):
    from .formulations.extended import models
    from .simulation.simulate import formulations

    for name, spec in models().items():
        print(f"{name}: {spec.title}")
        print(f"    task coordinates: {' '.join(spec.task_columns)}")
        print(f"    actuated coordinates: {' '.join(spec.actuator_columns)} (inputs: {spec.inputs}, {spec.input_unit})")
        print(f"    formulations: {' '.join(sorted(formulations(spec)))}")
    return EXIT_OK


def _params(args):
    from .formulations.registry import specification

    check_output(args.output, "--output")
    text = specification("srspm").parameters.thesis(args.reading, gravity=args.gravity).to_json()
    if args.output == STDOUT:
        print(text)
    else:
        write_atomic(args.output, lambda fh: fh.write(text))
    return EXIT_OK


def main(argv=None):
    os.environ.setdefault("PMDYN_PROGRESS", "1")
    shown, warnings.showwarning = warnings.showwarning, _notice
    try:
        args = _parser().parse_args(argv)
        try:
            if args.command == "track":                    # issue 15 (pmdyn.tracking_cli)
                from .tracking_cli import run as _track
                return _track(args, _say)
            return {"simulate": _simulate, "models": _models, "params": _params}[args.command](args)
        except (ParameterError, PmdynError, OSError, ValueError) as exc:
            _say(f"error: {exc}")
            return EXIT_USAGE
    except KeyboardInterrupt:
        _say("interrupted")
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":
    sys.exit(main())
