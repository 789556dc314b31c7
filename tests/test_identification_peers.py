"""The identification's "done when": ``pmdyn identify`` recovers, from measurements of a robot simulated by an
engine that shares none of pmdyn's derivation (Pinocchio's closed-loop SRSPM carrying a 5 kg payload the model
does not know), a model with which computed torque tracks a held-out reference on that robot as well as with
the robot's true parameters: within a factor of 2 of the true model's error, and at least ten times better than
the nominal model.

The experiment: an exciting trajectory (a few Fourier coefficients chosen on the condition number of the stacked
base regressor, within the workspace and the leg-force limit) tracked by computed torque with the nominal model
on the Pinocchio robot at 1 kHz; the recorded poses with 10 um (m, and per Cayley parameter) of noise rounded to
1 um, the leg forces with 0.5 N of noise; written in the columns ``pmdyn track`` writes and identified by the
command. The held-out reference is the thesis's circle, which the experiment never ran. Without Pinocchio this
test skips; with PMDYN_REQUIRE_PEERS=1 it fails instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_peer

from pmdyn import cli
from pmdyn.control.loop import perturb
from pmdyn.control.study import reference
from pmdyn.control.tracking import ComputedTorque
from pmdyn.files import write_table
from pmdyn.formulations.extended import TaskSpace, specification
from pmdyn.identification import ActuatorRegressor
from pmdyn.identification.base import base_parameters
from pmdyn.identification.experiment import closed_loop, design, fourier, measure, position_error
from pmdyn.simulation.parameters import load

require_peer("pinocchio", "Pinocchio", "pin")

from pmdyn.mechanisms.srspm import pinocchio as ps  # noqa: E402

RATE = 1000.0          # Hz
PAYLOAD = 5.0          # kg, at the platform centre
CENTRE = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
SCALE = np.array([0.15, 0.15, 0.1, 0.1, 0.1, 0.1])        # m, and per Cayley parameter
PERIOD, DURATION = 4.0, 6.0                                   # s
SETTLE = 0.2           # s: the start-up transient of the held-out runs is left out, as in the closed-loop tables


def _rms_error(params, true, held, t_end=1.5):
    spec = specification("srspm")
    ctl = ComputedTorque(TaskSpace(spec, params), held)
    run = closed_loop(ctl, ps.Plant(ps.build(true), held(0.0)[0]), RATE, t_end, spec.input_limit)
    e = position_error(run.X, held.path(run.t), [0, 1, 2])[run.t >= SETTLE]
    return float(np.sqrt(np.mean(e ** 2)))


def test_identified_model_tracks_as_well_as_the_true_one(tmp_path, capsys):
    spec = specification("srspm")
    nominal = spec.default_parameters()
    true = perturb(nominal, payload=PAYLOAD)
    reg = ActuatorRegressor(spec, nominal)
    base = base_parameters(reg)
    C, cond0, cond = design(reg, base, CENTRE, SCALE, harmonics=2, period=PERIOD, limit=spec.input_limit,
                            iterations=100)
    assert cond < cond0
    excite = fourier(CENTRE, C, PERIOD, duration=DURATION)
    run = closed_loop(ComputedTorque(TaskSpace(spec, nominal), excite), ps.Plant(ps.build(true), CENTRE), RATE,
                      DURATION, spec.input_limit)
    assert np.abs(run.U).max() < spec.input_limit              # within the force limit, never saturated
    meas = measure(run, pose_noise=1e-5, pose_step=1e-6, force_noise=0.5, seed=1)
    header = cli.track_columns(spec)
    desired = excite.path(meas.t)
    rows = np.column_stack([meas.t, meas.X, desired, meas.U, desired - meas.X,
                            position_error(meas.X, desired, [0, 1, 2]), np.zeros(len(meas.t))])
    data = tmp_path / "experiment.csv"
    with open(data, "w", newline="") as fh:
        write_table(fh, header, rows)
    out = tmp_path / "identified.json"
    assert cli.main(["identify", "--model", "srspm", "--data", str(data), "--output", str(out)]) == 0
    print(capsys.readouterr().out)
    identified = load(spec, str(out))
    held = reference("circle", TaskSpace(spec, nominal))
    errors = {name: _rms_error(p, true, held) for name, p in
              (("true", true), ("identified", identified), ("nominal", nominal))}
    print({k: f"{v * 1e6:.3g} um" for k, v in errors.items()})
    assert errors["identified"] <= 2 * errors["true"]
    assert errors["nominal"] >= 10 * errors["identified"]
