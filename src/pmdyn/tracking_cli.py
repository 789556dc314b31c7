"""``pmdyn track``: one sampled closed-loop tracking run written as CSV (issue 15).

    pmdyn track --reference square2 --controller mpc --output run.csv
    pmdyn track --reference circle --controller osc --rate 1000 --delay-samples 1 --noise 1e-5 --seed 3 \\
                --plant-params '{"platform_mass_scale": 1.2, "payload": 3}' --output run.csv

Columns: ``t`` (s); the actual pose ``x,y,z,c1,c2,c3`` and the desired pose ``xd,yd,zd,c1d,c2d,c3d`` at that
row's time; the leg forces ``f1..f6`` (N) the controller computed there, after the saturation at
``--force-limit``, which the plant receives until the next row's time (zero-order hold); ``error``, the position
error norm (m); ``solve_s``, the controller's compute time for the step (s, wall clock). One row per control
step; the plant starts at rest at the reference's initial pose.
"""

from __future__ import annotations

import os

from .control.study import CONTROLLERS, REFERENCES, controller, reference  # noqa: F401  (the CLI's choices)

COLUMNS = ("t", "x", "y", "z", "c1", "c2", "c3", "xd", "yd", "zd", "c1d", "c2d", "c3d",
           "f1", "f2", "f3", "f4", "f5", "f6", "error", "solve_s")


def add_parser(sub):
    """Add the ``track`` sub-command to the argparse sub-parsers ``sub``."""
    from .control.loop import FORCE_LIMIT
    t = sub.add_parser("track", help="run a controller in a sampled closed loop and write the run as CSV")
    t.add_argument("--reference", required=True, choices=REFERENCES)
    t.add_argument("--controller", required=True, choices=CONTROLLERS)
    t.add_argument("--rate", type=float, default=1000.0, help="control rate (Hz), default 1000")
    t.add_argument("--delay-samples", type=int, default=0, help="measurement delay (samples), default 0")
    t.add_argument("--noise", type=float, default=0.0, help="std. dev. of the leg-length measurement noise (m)")
    t.add_argument("--seed", type=int, default=None, help="seed of the noise generator")
    t.add_argument("--force-limit", type=float, default=FORCE_LIMIT,
                   help=f"leg-force limit (N), default {FORCE_LIMIT:.2f} (1.2 x the nominal peak on square4)")
    t.add_argument("--plant-params", default=None,
                   help="the plant's deviation from the model as a JSON object: platform_mass_scale, payload (kg), "
                   "reading (e.g. \"table-labels\"), or any parameter field")
    t.add_argument("--params", default=None, help="the controller model's SRSPM parameters as JSON (text or file)")
    t.add_argument("--t-end", type=float, default=None, help="run time (s), default the reference's duration")
    t.add_argument("--output", "-o", required=True, help="CSV file to write ('-': standard output)")
    return t


def _csv(res, fh):
    import numpy as np
    fh.write(",".join(COLUMNS) + "\n")
    data = np.column_stack([res.t, res.pose, res.desired, res.forces, res.error, res.solve_s])
    for row in data:
        fh.write(",".join(f"{v:.12g}" for v in row) + "\n")


def run(args, say):
    """The ``track`` command; returns the exit status."""
    import sys

    from .control import run_loop, summary
    from .control.loop import parse_plant
    from .errors import ParameterError
    from .files import STDOUT, check_output, write_atomic
    from .formulations.extended import TaskSpace
    from .formulations.registry import specification

    check_output(args.output, "--output")
    ref = reference(args.reference)
    SRSPMParameters = specification("srspm").parameters
    params = SRSPMParameters.from_json(args.params) if args.params else SRSPMParameters.thesis()
    for name, value, low in (("--rate", args.rate, 0.0), ("--force-limit", args.force_limit, 0.0)):
        if not (value > low and value < float("inf")):
            raise ParameterError(f"{name} must be a positive finite number, got {value!r}")
    if args.delay_samples < 0:
        raise ParameterError(f"--delay-samples must be >= 0, got {args.delay_samples}")
    if not (args.noise >= 0 and args.noise < float("inf")):
        raise ParameterError(f"--noise must be a non-negative standard deviation in m, got {args.noise!r}")
    if args.t_end is not None and not (args.t_end > 0 and args.t_end < float("inf")):
        raise ParameterError(f"--t-end must be a positive number of seconds, got {args.t_end!r}")
    model = TaskSpace("srspm", params)
    plant = None
    if args.plant_params:
        text = args.plant_params
        if not text.lstrip().startswith("{") and os.path.exists(text):
            with open(text, encoding="utf-8") as fh:
                text = fh.read()
        plant = TaskSpace("srspm", parse_plant(text, params))
    ctl = controller(args.controller, model, ref, args.force_limit)
    res = run_loop(ctl, plant=plant, rate=args.rate, delay=args.delay_samples, noise=args.noise, seed=args.seed,
                   force_limit=args.force_limit, t_end=args.t_end)
    if args.output == STDOUT:
        _csv(res, sys.stdout)
        sys.stdout.flush()
    else:
        write_atomic(args.output, lambda fh: _csv(res, fh))
    s = summary(res, settle=min(0.2, res.t[-1] / 2))
    extra = ""
    if hasattr(ctl, "violations"):
        extra = f", max limit violation {max(ctl.violations):.1e} (relative)"
    say(f"wrote {len(res.t)} steps to {'standard output' if args.output == STDOUT else args.output}: max error "
        f"{s['max_error'] * 1e3:.3g} mm after settling, peak force {s['peak_force']:.1f} N (limit "
        f"{args.force_limit:.1f} N, saturated {s['saturated_s']:.3f} s), step time median "
        f"{s['solve_median'] * 1e6:.0f} us, p99 {s['solve_p99'] * 1e6:.0f} us"
        + (f" (CPU time: median {s['cpu_median'] * 1e6:.0f} us, p99 {s['cpu_p99'] * 1e6:.0f} us)"
           if s["cpu_p99"] == s["cpu_p99"] else " (compiled loop)") + extra)
    return 0
