"""``pmdyn simulate --model six-rss`` and ``--model 3rpr`` cross-validated against Pinocchio (issue 14, "Done when").

The command line is run in-process (:func:`pmdyn.cli.main`) and writes its CSV; the columns read back (the
model's own task and actuator names) are compared with a closed-loop Pinocchio run of the same mechanism
(:mod:`pmdyn.mechanisms.six_rss.pinocchio`, :mod:`pmdyn.mechanisms.three_rpr.pinocchio`: rigid-body trees closed by
loop-joint constraints, sharing none of pmdyn's derivation). pmdyn runs DOP853 at rtol = atol = 1e-12; the peer
runs RK4 at dt = 1 ms, whose own error is what the differences measure (RK4 at 2 ms is >= 8x worse in
tests/test_six_rss_peers.py). A free fall and a forced run (constant inputs, ``--inputs``) per model.

Tolerance: the issue asks 1e-7; measured worst differences (pose / actuated coordinates) are
6-RSS free fall 3.0e-12 / 1.2e-10, 6-RSS constant torques 1.9e-10 / 3.1e-10, 3-RPR free fall 8.4e-12 / 8.9e-12,
3-RPR constant forces 2.3e-11 / 8.1e-12 (printed by ``pytest -s``), so TOL = 1e-9 keeps a >= 3x margin over the
worst while being 100x tighter than the issue. Without Pinocchio these tests skip; with PMDYN_REQUIRE_PEERS=1
they fail instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_peer

from pmdyn import cli
from pmdyn.formulations.extended import TaskSpace, specification
from pmdyn.simulation import read_csv

require_peer("pinocchio", "Pinocchio", "pin")

from pmdyn.mechanisms.six_rss import pinocchio as ps  # noqa: E402
from pmdyn.mechanisms.three_rpr import pinocchio as pr  # noqa: E402

ISSUE_TOL = 1e-7
TOL = 1e-9
DT = 1e-3

#: (model, case) -> (x0, t_end, samples, input offset added to the static inputs at x0, or None: free fall)
CASES = {
    ("six-rss", "free-fall"): (np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]), 0.4, 40, None),
    ("six-rss", "forced"): (np.array([0.0, 0.0, 0.35, 0.0, 0.0, 0.0]), 0.3, 30,
                            np.array([30.0, -20.0, 10.0, 40.0, -30.0, 20.0])),
    ("3rpr", "free-fall"): (np.array([0.05, -0.05, 0.1]), 0.3, 30, None),
    ("3rpr", "forced"): (np.array([0.05, -0.05, 0.1]), 0.3, 30, np.array([4.0, -3.0, 2.0])),
}


@pytest.fixture(scope="module")
def peers():
    six, three = specification("six-rss"), specification("3rpr")
    return {"six-rss": (ps, ps.build(six.default_parameters())), "3rpr": (pr, pr.build(three.default_parameters()))}


def _peer_run(model, engine, sys, x0, t_end, samples, inputs):
    if model == "six-rss":
        run = engine.simulate_rk4(sys, x0, t_end=t_end, dt=DT, torques=inputs, samples=samples)
        return run.pose, run.cranks, run.violation[:, 0]
    run = engine.simulate_rk4(sys, x0, t_end=t_end, dt=DT, forces=inputs, samples=samples)
    return run.pose, run.legs, run.violation


@pytest.mark.parametrize("model, case", list(CASES), ids=[f"{m}-{c}" for m, c in CASES])
def test_cli_run_matches_pinocchio(peers, tmp_path, model, case):
    x0, t_end, samples, offset = CASES[(model, case)]
    spec = specification(model)
    inputs = None
    if offset is not None:             # the static inputs at x0 (pmdyn's inverse dynamics) plus an offset
        inputs = TaskSpace(model).inverse_dynamics(0.0, x0, np.zeros_like(x0), np.zeros_like(x0))[0] + offset
    out = tmp_path / f"{model}-{case}.csv"
    args = ["simulate", "--model", model, "--x0", *map(repr, x0.tolist()), "--t-end", repr(t_end),
            "--samples", str(samples), "--method", "dop853", "--rtol", "1e-12", "--atol", "1e-12", "-o", str(out)]
    if inputs is not None:
        args += ["--inputs", *map(repr, inputs.tolist())]
    assert cli.main(args) == cli.EXIT_OK
    cols = read_csv(out)
    assert list(cols) == ["t", *spec.task_columns, *spec.actuator_columns, "energy"]
    pose = np.column_stack([cols[c] for c in spec.task_columns])
    actuated = np.column_stack([cols[c] for c in spec.actuator_columns])
    engine, sys = peers[model]
    peer_pose, peer_actuated, closure = _peer_run(model, engine, sys, x0, t_end, samples, inputs)
    np.testing.assert_allclose(cols["t"], np.linspace(0.0, t_end, samples + 1), rtol=0, atol=1e-15)
    dev, dev_act = float(np.max(np.abs(pose - peer_pose))), float(np.max(np.abs(actuated - peer_actuated)))
    moved = float(np.max(np.abs(pose[-1] - x0)))
    print(f"{model} {case}: pose {dev:.1e}, actuated {dev_act:.1e}, loop closure {closure.max():.1e} m, "
          f"moved {moved:.3f}")
    assert dev < TOL and dev_act < TOL <= ISSUE_TOL
    assert closure.max() < 1e-9                       # the peer's loops stay closed: its run is a valid reference
    assert moved > 1e-2                               # something happened
