"""The ``pmdyn`` command: one parser, one validation layer, one parameter loader, one trajectory writer.

    pmdyn simulate --model srspm --formulation ecs-task --x0 0 0 1.1 0 0 0 --t-end 1 --samples 100 \\
                   --method rkf45 --rtol 1e-6 --atol 1e-6 --output traj.csv
    pmdyn simulate --model six-rss --x0 0 0 0.3 0 0 0 --t-end 0.5 --output six-rss.csv
    pmdyn simulate --model 3rpr --x0 0.05 -0.05 0.1 --inputs 4 -3 2 --t-end 0.3 --output 3rpr.csv
    pmdyn track --model 3rpr --reference circle --controller ctc --t-end 1 --output run.csv
    pmdyn models                       # the registered mechanisms, their coordinates, units and formulations
    pmdyn params --model srspm --reading companion --output srspm.json
    pmdyn identify --model srspm --data run1.csv --data run2.csv --params prior.json --output identified.json
    pmdyn simulate --module my_mechanism.py --model my-3rrr --x0 ... --output mine.csv   # a user's own model

``--module NAME`` (any command, repeatable) imports a Python module or file that registers a
:class:`~pmdyn.formulations.extended.Specification`; ``--model`` is then checked against the registry.

Files: the CSV is plain (a header line, then numbers) for complete and partial runs alike; what describes the
run (command line, versions, model and parameter fingerprint, settings, status ``ok``/``stopped``/
``interrupted``, stop reason, timings) goes to ``<output>.json`` beside it, written atomically for every run.
With ``--output -`` the CSV goes to standard output and the provenance only where ``--provenance PATH`` says.

Exit status: 0 on success; 1 when a run stopped early (e.g. at a singular configuration: the rows so far are
written and the stop reported); 2 on bad input or usage (nothing is computed); 130 when interrupted (Ctrl-C:
the rows computed so far are written).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import math
import os
import sys
import time
import warnings
from pathlib import Path

from .errors import (InputError, Interrupted, KinematicsError, ParameterError, PmdynError, PmdynWarning,
                     SimulationError, SingularityError)
from .files import STDOUT, check_output, provenance_path, write_atomic, write_provenance, write_table

EXIT_OK, EXIT_STOPPED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


# ---- the validation layer: argparse types that word errors as pmdyn.validation does --------------------
def _typed(convert):
    """An argparse type from a :mod:`pmdyn.validation` check: its InputError becomes argparse's error."""
    def parse(text):
        try:
            return convert(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = getattr(convert, "__name__", "value")
    return parse


def _real(text, name):
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{name} must be a real number, got {text!r}", argument=name) from None


def _number(name, unit="", **bounds):
    from . import validation as check
    return _typed(lambda text: check.number(_real(text, name), name, unit=unit, **bounds))


def _count(name, minimum):
    from . import validation as check

    def convert(text):
        try:
            value = int(text)
        except ValueError:
            value = _real(text, name)
        return check.count(value, name, minimum=minimum)
    return _typed(convert)


# ---- user modules and the registry ------------------------------------------------------------------------
def load_module(name):
    """Import a module (dotted name) or a Python file (path) that registers a Specification when imported."""
    path = Path(name)
    if name.endswith(".py") or path.is_file():
        if not path.is_file():
            raise InputError(f"--module {name!r}: no such file", argument="--module")
        spec = importlib.util.spec_from_file_location(f"pmdyn_user_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            raise InputError(f"--module {name!r} failed to import: {type(exc).__name__}: {exc}",
                             argument="--module") from exc
        return module
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise InputError(f"--module {name!r} cannot be imported: {exc}", argument="--module") from exc


def _spec(args):
    """The model's specification, after the user's modules are imported (the one lookup of a command)."""
    from .formulations.registry import model_names, specification
    for name in args.module or ():
        load_module(name)
    known = model_names()                       # (the names only: no other model's package is loaded)
    if args.model is None:
        return specification(None)
    if args.model not in known:
        raise InputError(f"unknown --model {args.model!r}; the registered models are {', '.join(sorted(known))} "
                         "('pmdyn models'; --module NAME imports your own)", argument="--model")
    return specification(args.model)


def _parameters(spec, source, name):
    from .simulation.parameters import load
    return None if source is None else load(spec, source, name)


# ---- the parser ------------------------------------------------------------------------------------------
def _common(p, model=True):
    p.add_argument("--module", action="append", default=None, metavar="NAME",
                   help="import this Python module or file first (it registers a model); repeatable")
    if model:
        p.add_argument("--model", default=None,
                       help="the mechanism, a registered model name ('pmdyn models' lists them); default the "
                       "one its package declares the default (the thesis's SRSPM)")


def _output(p, required=True, what="CSV"):
    p.add_argument("--output", "-o", required=required, default=None if required else STDOUT,
                   help=f"{what} file to write ('-': standard output)")
    if what == "CSV":
        p.add_argument("--provenance", default=None, metavar="PATH",
                       help="where the run's provenance JSON goes (default: <output>.json; with --output -: "
                       "not written unless given)")


def parser():
    """The ``pmdyn`` argument parser (every command)."""
    from .ode import METHODS
    from .control.names import CONTROLLERS, REFERENCES
    ap = argparse.ArgumentParser(prog="pmdyn", description="Lagrangian dynamics of parallel manipulators")
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a free (or constantly forced) motion and write the trajectory "
                       "as CSV")
    _common(s)
    s.add_argument("--formulation", default="ecs-task",
                   help="formulation ('pmdyn models' lists those of each model); default ecs-task")
    s.add_argument("--x0", nargs="+", type=float, required=True, metavar="X",
                   help="initial task coordinates of the model, one number each, in their units ('pmdyn models')")
    s.add_argument("--xdot0", nargs="+", type=float, default=None, metavar="V",
                   help="initial rates of the task coordinates (their units per second); default at rest")
    s.add_argument("--inputs", nargs="+", type=float, default=None, metavar="U",
                   help="constant actuator inputs, one per actuated coordinate (the model's input unit)")
    s.add_argument("--t-end", type=_number("--t-end", "s", low=0.0, low_open=True), default=1.0, help="end time (s)")
    s.add_argument("--samples", type=_count("--samples", 1), default=100,
                   help="number of output intervals (samples + 1 rows, t = 0 included)")
    s.add_argument("--method", default="rkf45", choices=list(METHODS))
    s.add_argument("--rtol", type=_number("--rtol", low=0.0), default=1e-6, help="relative tolerance (rkf45, dop853)")
    s.add_argument("--atol", type=_number("--atol", low=0.0), default=1e-6, help="absolute tolerance (rkf45, dop853)")
    s.add_argument("--dt", type=_number("--dt", "s", low=0.0, low_open=True), default=None,
                   help="fixed step of rk4 (s)")
    s.add_argument("--params", default=None, help="the model's parameters: JSON text or a file, as 'pmdyn params' "
                   "writes them; default the model's default parameters")
    _output(s)

    t = sub.add_parser("track", help="run a controller in a sampled closed loop and write the run as CSV")
    _common(t)
    t.add_argument("--reference", required=True, choices=REFERENCES,
                   help="the reference, placed in the model's workspace")
    t.add_argument("--controller", required=True, choices=CONTROLLERS)
    t.add_argument("--rate", type=_number("--rate", "Hz", low=0.0, low_open=True), default=1000.0,
                   help="control rate (Hz), default 1000")
    t.add_argument("--delay-samples", type=_count("--delay-samples", 0), default=0,
                   help="measurement delay (samples), default 0")
    t.add_argument("--noise", type=_number("--noise", low=0.0), default=0.0,
                   help="std. dev. of the measurement noise on the actuated coordinates (their unit)")
    t.add_argument("--seed", type=_count("--seed", 0), default=None, help="seed of the noise generator")
    t.add_argument("--force-limit", type=_number("--force-limit", low=0.0, low_open=True), default=None,
                   help="input limit (the model's input unit); default the model's own (the thesis's for the "
                   "SRSPM), else 1.2 x the peak input of nominal computed torque on the model's square4")
    t.add_argument("--plant-params", default=None,
                   help="the plant's parameters: a whole set as 'pmdyn params' writes it, or its deviation from "
                   "the model as a JSON object: platform_mass_scale, payload (kg), reading, or any parameter field")
    t.add_argument("--params", default=None, help="the controller model's parameters (as 'pmdyn params' writes "
                   "them: JSON text or a file)")
    t.add_argument("--t-end", type=_number("--t-end", "s", low=0.0, low_open=True), default=None,
                   help="run time (s), default the reference's duration")
    _output(t)

    m = sub.add_parser("models", help="list the registered mechanisms (names for --model), their coordinates "
                       "with units, inputs and formulations")
    _common(m, model=False)

    p = sub.add_parser("params", help="write a model's default parameters as JSON (read back by --params)")
    _common(p)
    p.add_argument("--reading", default=None,
                   help="a reading of the parameter table, for models whose parameter class has readings "
                   "(its thesis(reading=...))")
    p.add_argument("--gravity", type=_number("--gravity", "m/s^2", low=0.0, low_open=True), default=None)
    _output(p, required=False, what="JSON")

    i = sub.add_parser("identify", help="identify a model's inertial parameters from recorded runs (the CSV columns "
                       "'pmdyn track' writes) and write the identified parameter set as JSON (read back by --params)")
    _common(i)
    i.add_argument("--data", action="append", required=True, metavar="RUN.csv",
                   help="a recorded run: columns t, the task coordinates and the inputs (f1.., tau1.. or u1..) as "
                   "'pmdyn track' writes them; row k's input acts over [t_k, t_k+1); other columns are ignored; "
                   "repeatable")
    i.add_argument("--params", default=None, help="the prior parameter set (as 'pmdyn params' writes it): its "
                   "geometry and gravity are used as they are, its inertial parameters where the data do not "
                   "decide; default the model's default parameters")
    i.add_argument("--cutoff", type=_number("--cutoff", "Hz", low=0.0, low_open=True), default=None,
                   help="cutoff of the low-pass filter before differentiating (Hz); default 10, or a fifth of "
                   "the Nyquist frequency if that is lower")
    i.add_argument("--every", type=_count("--every", 1), default=5,
                   help="use every N-th filtered sample (default 5)")
    _output(i, what="JSON")
    return ap


# ---- messages and files ----------------------------------------------------------------------------------
def _say(message):
    print(f"pmdyn: {message}", file=sys.stderr, flush=True)


def _notice(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line on stderr (the library's notices: a rebuilt cache entry, a fallback)."""
    kind = "notice" if issubclass(category, PmdynWarning) else category.__name__
    _say(f"{kind}: {message}")


def _where(path):
    return "standard output" if path == STDOUT else path


def _write(args, write, record):
    """Write the table with ``write(fh)`` (:func:`pmdyn.files.write_table`; atomically, or to stdout for '-')
    and its provenance beside it."""
    if args.output == STDOUT:
        write(sys.stdout)
        sys.stdout.flush()
    else:
        write_atomic(args.output, write, newline="")
    target = args.provenance or (None if args.output == STDOUT else provenance_path(args.output))
    if target is not None:
        write_provenance(target, record)


def _kept(args, traj, record):
    """Write a stopped or interrupted run's rows; returns what to say about it (one clause)."""
    try:
        _write(args, traj.write_csv, record)
    except (OSError, KeyboardInterrupt) as exc:
        why = "interrupted" if isinstance(exc, KeyboardInterrupt) else str(exc)
        return f"could not write the {len(traj.t)} samples computed so far to {_where(args.output)} ({why})"
    where = args.provenance or (None if args.output == STDOUT else provenance_path(args.output))
    return (f"wrote {len(traj.t)} samples up to t = {traj.t[-1]:.6g} s to {_where(args.output)} (status "
            f"{record['status']}{'' if where is None else f' in {where}'})")


def _checked(args):
    check_output(args.output, "--output")              # before any work: a long run must not be lost
    if getattr(args, "provenance", None):
        check_output(args.provenance, "--provenance")


def _command(argv):
    return ["pmdyn", *(sys.argv[1:] if argv is None else argv)]


# ---- the commands ----------------------------------------------------------------------------------------
def _simulate(args, argv):
    from .simulation.simulate import formulations, simulate

    _checked(args)
    spec = _spec(args)
    table = formulations(spec)
    if args.formulation not in table:
        raise InputError(f"model {spec.name!r} has no formulation {args.formulation!r}; it has "
                         f"{', '.join(sorted(table))}", argument="--formulation")
    for name, value in (("--x0", args.x0), ("--xdot0", args.xdot0)):
        if value is not None and len(value) != len(spec.task):
            raise InputError(f"{name} needs {len(spec.task)} numbers for model {spec.name!r} "
                             f"({' '.join(spec.task_columns)}), got {len(value)}", argument=name)
    params = _parameters(spec, args.params, "--params")
    extra = {"command": _command(argv)}

    try:
        traj = simulate(args.x0, args.xdot0, model=spec, formulation=args.formulation, t_end=args.t_end,
                        samples=args.samples, method=args.method, rtol=args.rtol, atol=args.atol,
                        params=params, dt=args.dt, inputs=args.inputs)
    except Interrupted as exc:                         # one line: where it stopped and what was kept
        part = exc.partial
        kept = _kept(args, part, part.provenance(**extra)) \
            if part is not None and len(part.t) else "nothing computed yet"
        _say(f"interrupted ({exc}): {kept}")
        return EXIT_INTERRUPTED
    except SimulationError as exc:
        part = exc.partial
        if part is not None:
            _say(_kept(args, part, part.provenance(**extra)))
        _say(f"simulation stopped: {exc}")               # the stop is reported even if the write failed
        return EXIT_STOPPED
    try:
        _write(args, traj.write_csv, traj.provenance(**extra))
    except OSError as exc:                             # e.g. a full disk: any previous file is kept intact
        _say(f"error: could not write the {len(traj.t)} samples to {_where(args.output)}: {exc}")
        return EXIT_USAGE
    _say(f"wrote {len(traj.t)} samples to {_where(args.output)} ({traj.nsteps} steps, {traj.nfev} "
         f"right-hand sides, {traj.seconds * 1e3:.1f} ms)")
    return EXIT_OK


def track_columns(spec):
    """The columns of ``pmdyn track``'s CSV for a model: ``t``; the task coordinates; the desired ones (each
    name + ``d``); the inputs (``f1..`` forces, ``tau1..`` torques, else ``u1..``); the error of each task
    coordinate (``e_`` + name, desired - actual, in its unit); ``error``, the position error norm over the task
    coordinates that are lengths (m); ``solve_s``, the controller's compute time of the step (s)."""
    prefix = {"forces": "f", "torques": "tau"}.get(spec.inputs, "u")
    task = list(spec.task_columns)
    return ["t", *task, *(f"{c}d" for c in task), *(f"{prefix}{i}" for i in range(1, len(spec.actuated) + 1)),
            *(f"e_{c}" for c in task), "error", "solve_s"]


def _track(args, argv):
    import numpy as np

    from .control import run_loop, summary
    from .control import input_limit
    from .control.study import controller, reference
    from .control.workspace import units
    from .simulation.parameters import fingerprint, load_plant
    from .simulation.simulate import make_formulation

    _checked(args)
    spec = _spec(args)
    params = _parameters(spec, args.params, "--params") or spec.default_parameters()
    model = make_formulation("ecs-task", params, model=spec)
    plant = None
    if args.plant_params:
        plant = make_formulation("ecs-task", load_plant(spec, args.plant_params, params), model=spec)
    ref = reference(args.reference, model)
    limit = args.force_limit if args.force_limit is not None else input_limit(model)
    ctl = controller(args.controller, model, ref, limit)
    header = track_columns(spec)
    settings = {"reference": args.reference, "controller": args.controller, "rate": args.rate,
                "delay_samples": args.delay_samples, "noise": args.noise, "seed": args.seed, "force_limit": limit,
                "t_end": args.t_end}
    record = {"kind": "closed-loop tracking", "command": _command(argv), "model": spec.name,
              "parameters": {"class": type(params).__name__, "sha256": fingerprint(spec, params)},
              "plant_parameters": None if plant is None else {"sha256": fingerprint(spec, plant.params)},
              "settings": settings, "columns": header}
    start = time.perf_counter()
    try:
        res = run_loop(ctl, plant=plant, rate=args.rate, delay=args.delay_samples, noise=args.noise, seed=args.seed,
                       force_limit=limit, t_end=args.t_end)
    except (KeyboardInterrupt, SimulationError, SingularityError, KinematicsError) as exc:
        if isinstance(exc, InputError):
            raise
        # the loop keeps no rows of a stopped run: the provenance says why, no CSV is written
        status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "stopped"
        record.update(status=status, stop_reason=" ".join(str(exc).split()) or type(exc).__name__, rows=0,
                      timings={"wall_s": time.perf_counter() - start})
        target = args.provenance or (None if args.output == STDOUT else provenance_path(args.output))
        if target is not None:
            write_provenance(target, record)
        _say(f"closed loop {status}: {exc}" + ("" if target is None else f" (provenance: {target}; no CSV)"))
        return EXIT_INTERRUPTED if status == "interrupted" else EXIT_STOPPED
    wall = time.perf_counter() - start
    rows = np.column_stack([res.t, res.pose, res.desired, res.forces, res.errors, res.error, res.solve_s])
    s = summary(res, settle=min(0.2, res.t[-1] / 2))
    u = units(spec)
    settings["t_end"] = float(res.t[-1] + 1.0 / args.rate)
    record.update(status="ok", stop_reason=None, rows=len(res.t),
                  timings={"wall_s": wall, "loop_s": res.wall_time, "step_median_s": s["solve_median"],
                           "step_p99_s": s["solve_p99"]},
                  summary=s, units={"task": dict(zip(spec.task_columns, u["task"])), "inputs": spec.input_unit})
    _write(args, lambda fh: write_table(fh, header, rows), record)
    extra = f", max limit violation {max(ctl.violations):.1e} (relative)" if hasattr(ctl, "violations") else ""
    per = ", ".join(f"{c} {np.abs(res.errors[res.after(min(0.2, res.t[-1] / 2)), i]).max():.3g}"
                    + ("" if un == "1" else f" {un}")
                    for i, (c, un) in enumerate(zip(spec.task_columns, u["task"])))
    cpu = (f" (CPU time: median {s['cpu_median'] * 1e6:.0f} us, p99 {s['cpu_p99'] * 1e6:.0f} us)"
           if math.isfinite(s["cpu_p99"]) else " (compiled loop)")
    _say(f"wrote {len(res.t)} steps to {_where(args.output)}: max error after settling {s['max_error'] * 1e3:.3g} mm "
         f"(position), per coordinate {per}; peak input {s['peak_force']:.4g} {spec.input_unit} (limit "
         f"{limit:.4g} {spec.input_unit}, saturated {s['saturated_s']:.3f} s), step time median "
         f"{s['solve_median'] * 1e6:.0f} us, p99 {s['solve_p99'] * 1e6:.0f} us{cpu}{extra}")
    return EXIT_OK


def _models(args, argv):
    from .control.workspace import units
    from .formulations.extended import models
    from .simulation.simulate import formulations

    for name in args.module or ():
        load_module(name)
    for name, spec in models().items():
        u = units(spec)
        print(f"{name}: {spec.title}")
        print(f"    task coordinates ({len(spec.task)}): "
              + " ".join(f"{c} [{un}]" for c, un in zip(spec.task_columns, u["task"])))
        print(f"    actuated coordinates ({len(spec.actuated)}): "
              + " ".join(f"{c} [{un}]" for c, un in zip(spec.actuator_columns, u["actuated"]))
              + f"; inputs: {spec.inputs} [{spec.input_unit}]")
        if spec.home is not None:
            print(f"    home pose: {' '.join(f'{v:g}' for v in spec.home)}")
        print(f"    formulations: {' '.join(sorted(formulations(spec)))}")
    return EXIT_OK


def _params(args, argv):
    from .simulation.parameters import to_json

    check_output(args.output, "--output")
    spec = _spec(args)
    if args.reading is not None or args.gravity is not None:
        import inspect
        thesis = getattr(spec.parameters, "thesis", None)
        accepts = inspect.signature(thesis).parameters if thesis is not None else {}
        options = {k: v for k, v in (("reading", args.reading), ("gravity", args.gravity)) if v is not None}
        if not set(options) <= set(accepts):
            other = " or ".join(sorted(set(options) - set(accepts)))
            raise InputError(f"model {spec.name!r}: its parameters take no {other} option", argument="--reading")
        params = thesis(**options)
    else:
        params = spec.default_parameters()
    text = to_json(spec, params)
    if args.output == STDOUT:
        print(text)
    else:
        write_atomic(args.output, lambda fh: fh.write(text + "\n"))
    return EXIT_OK


def _identify(args, argv):
    import numpy as np

    from .identification.identify import identify
    from .simulation.parameters import to_json
    from .simulation.simulate import read_csv

    check_output(args.output, "--output")
    spec = _spec(args)
    prior = _parameters(spec, args.params, "--params") or spec.default_parameters()
    prefix = {"forces": "f", "torques": "tau"}.get(spec.inputs, "u")
    task = list(spec.task_columns)
    inputs = [f"{prefix}{k}" for k in range(1, len(spec.actuated) + 1)]
    runs = []
    for path in args.data:
        try:
            columns = read_csv(path)
        except (OSError, ValueError, IndexError) as exc:
            raise InputError(f"--data {path}: cannot read it as a CSV of numbers: {exc}", argument="--data") from None
        missing = [c for c in ["t", *task, *inputs] if c not in columns]
        if missing:
            raise InputError(f"--data {path}: no column(s) {', '.join(missing)} (model {spec.name!r} needs t, "
                             f"{', '.join(task)} and {', '.join(inputs)})", argument="--data")
        runs.append((columns["t"], np.column_stack([columns[c] for c in task]),
                     np.column_stack([columns[c] for c in inputs])))
    try:
        result = identify(spec, runs, prior, cutoff=args.cutoff, every=args.every)
    except ParameterError as exc:
        raise InputError(f"--data: {exc}", argument="--data") from None
    text = to_json(spec, result.params)
    if args.output == STDOUT:                          # the report beside the JSON, not in it
        print(result.report(), file=sys.stderr)
        print(text)
    else:
        print(result.report())
        write_atomic(args.output, lambda fh: fh.write(text + "\n"))
        _say(f"wrote the identified parameters of {spec.name!r} to {args.output} ({result.rows} samples from "
             f"{len(runs)} run(s), {result.base.rank} base parameters)")
    return EXIT_OK


COMMANDS = {"simulate": _simulate, "track": _track, "models": _models, "params": _params, "identify": _identify}


def main(argv=None):
    os.environ.setdefault("PMDYN_PROGRESS", "1")
    shown, warnings.showwarning = warnings.showwarning, _notice
    try:
        try:
            args = parser().parse_args(argv)
        except SystemExit as exc:                      # usage errors (exit 2, worded by the validators), --help
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE if exc.code else EXIT_OK
        try:
            return COMMANDS[args.command](args, argv)
        except (PmdynError, OSError, ValueError) as exc:
            _say(f"error: {exc}")
            return EXIT_USAGE
    except KeyboardInterrupt:
        _say("interrupted")
        return EXIT_INTERRUPTED
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":
    sys.exit(main())
