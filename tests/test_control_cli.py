"""``pmdyn track``: the sampled closed loop from the command line, for every model and controller."""

import csv
import json

import numpy as np
import pytest

from pmdyn.cli import main
from pmdyn.mechanisms.srspm.control import FORCE_LIMIT
from pmdyn.cli import track_columns
from pmdyn.formulations.extended import specification

COLUMNS = tuple(track_columns(specification("srspm")))


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], float)


def test_track_mpc_square2_columns_and_limits(tmp_path):
    out = tmp_path / "run.csv"
    assert main(["track", "--reference", "square2", "--controller", "mpc", "--t-end", "0.6", "--output",
                 str(out)]) == 0
    head, data = _read(out)
    assert tuple(head) == COLUMNS
    assert len(data) == 600
    assert np.allclose(data[:, 0], np.arange(600) * 1e-3, atol=1e-12, rtol=0)
    forces = data[:, 13:19]
    assert np.abs(forces).max() <= FORCE_LIMIT * (1 + 1e-6)
    # the plant starts at rest at the reference's first pose; error = |p_d - p|
    assert np.array_equal(data[0, 1:7], data[0, 7:13])
    assert np.allclose(data[:, 25], np.linalg.norm(data[:, 7:10] - data[:, 1:4], axis=1), atol=1e-10)
    assert np.array_equal(data[:, 19:25], data[:, 7:13] - data[:, 1:7])     # per coordinate, desired - actual
    assert (data[:, 26] > 0).all()


def test_track_ctc_saturates_with_limit(tmp_path):
    out = tmp_path / "run.csv"
    plant = json.dumps({"platform_mass_scale": 1.2, "payload": 2.0})
    assert main(["track", "--reference", "square2", "--controller", "ctc", "--t-end", "0.55", "--force-limit", "3000",
                 "--plant-params", plant, "--delay-samples", "1", "--noise", "1e-5", "--seed", "1", "--output",
                 str(out)]) == 0
    _, data = _read(out)
    forces = np.abs(data[:, 13:19])
    assert forces.max() == pytest.approx(3000.0)


@pytest.mark.parametrize("argv, word", [
    (["--reference", "square3", "--controller", "mpc"], "--reference"),
    (["--reference", "circle", "--controller", "pid"], "--controller"),
    (["--reference", "circle", "--controller", "osc", "--rate", "-5"], "--rate"),
    (["--reference", "circle", "--controller", "osc", "--force-limit", "0"], "--force-limit"),
    (["--reference", "circle", "--controller", "osc", "--delay-samples", "-1"], "--delay-samples"),
    (["--reference", "circle", "--controller", "osc", "--noise", "-1"], "--noise"),
    (["--reference", "circle", "--controller", "osc", "--plant-params", "[1]"], "--plant-params"),
    (["--reference", "circle", "--controller", "osc", "--plant-params", '{"mass": 1}'], "--plant-params"),
    (["--reference", "circle", "--controller", "osc", "--plant-params", '{"payload": -1}'], "payload"),
])
def test_track_bad_input_exit_2(tmp_path, capsys, argv, word):
    try:
        code = main(["track", *argv, "--output", str(tmp_path / "x.csv")])
    except SystemExit as exc:              # argparse's choices
        code = exc.code
    assert code == 2
    assert word in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def _dict_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("model, controller", [("six-rss", "ctc"), ("six-rss", "osc"), ("six-rss", "mpc"),
                                               ("3rpr", "ctc"), ("3rpr", "osc"), ("3rpr", "mpc")])
def test_track_any_model_and_controller(tmp_path, capsys, model, controller):
    """Each reference is placed in the model's own workspace: the run starts on it and tracks it."""
    out = tmp_path / "run.csv"
    assert main(["track", "--model", model, "--reference", "circle", "--controller", controller, "--t-end", "0.3",
                 "--output", str(out)]) == 0
    spec = specification(model)
    head, data = _read(out)
    assert head == track_columns(spec)
    n, m = len(spec.task), len(spec.actuated)
    assert data.shape == (300, 1 + 3 * n + m + 2)
    pose, desired = data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n]
    assert np.array_equal(pose[0], desired[0])
    centre = np.zeros(n) if spec.home is None else np.array(spec.home, float)
    assert np.abs(desired - centre).max() < 0.5              # near the model's home, not the SRSPM's z = 1 m
    assert np.abs(desired[:, :2] - centre[:2]).max() > 1e-3    # and moving
    err = data[:, 1 + 2 * n + m:1 + 3 * n + m]
    assert np.array_equal(err, desired - pose)
    assert np.abs(err[150:]).max() < 5e-3
    msg = capsys.readouterr().err
    assert "per coordinate" in msg and ("rad" in msg or model != "3rpr")
    record = json.loads((tmp_path / "run.csv.json").read_text())
    assert record["model"] == model and record["status"] == "ok" and record["columns"] == head
    assert record["units"]["task"]["x"] == "m"


def test_track_3rpr_units_keep_metres_apart_from_radians(tmp_path):
    out = tmp_path / "run.csv"
    assert main(["track", "--model", "3rpr", "--reference", "square2", "--controller", "ctc", "--t-end", "0.2",
                 "--output", str(out)]) == 0
    head, data = _read(out)
    i = head.index
    position = np.hypot(data[:, i("e_x")], data[:, i("e_y")])
    assert np.allclose(data[:, i("error")], position, rtol=0, atol=1e-15)   # alpha (rad) is not in the m error
    record = json.loads((tmp_path / "run.csv.json").read_text())
    assert record["units"]["task"] == {"x": "m", "y": "m", "alpha": "rad"}


def test_plant_params_reads_what_pmdyn_params_writes(tmp_path):
    params = tmp_path / "srspm.json"
    assert main(["params", "--reading", "table-labels", "--output", str(params)]) == 0
    out = tmp_path / "run.csv"
    assert main(["track", "--reference", "circle", "--controller", "osc", "--t-end", "0.05", "--plant-params",
                 str(params), "--params", str(params), "--output", str(out)]) == 0
    mine = tmp_path / "3rpr.json"
    assert main(["params", "--model", "3rpr", "--output", str(mine)]) == 0
    assert main(["track", "--model", "3rpr", "--reference", "circle", "--controller", "ctc", "--t-end", "0.05",
                 "--plant-params", str(mine), "--output", str(out)]) == 0


def test_plant_params_of_another_model_is_refused(tmp_path, capsys):
    params = tmp_path / "srspm.json"
    assert main(["params", "--output", str(params)]) == 0
    code = main(["track", "--model", "3rpr", "--reference", "circle", "--controller", "ctc", "--plant-params",
                 str(params), "--output", str(tmp_path / "x.csv")])
    assert code == 2 and "--plant-params" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_unknown_model_lists_the_known_ones(tmp_path, capsys):
    code = main(["track", "--model", "5-rss", "--reference", "circle", "--controller", "ctc", "--output",
                 str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "5-rss" in err and "3rpr" in err and "six-rss" in err and "--module" in err


USER_MODULE = '''
import dataclasses
from pmdyn.formulations.extended import register, specification

register(dataclasses.replace(specification("3rpr"), name="my-3rpr", title="my own planar manipulator"),
         replace=True)
'''


def test_module_makes_a_users_model_reachable(tmp_path, capsys):
    mod = tmp_path / "my_mechanism.py"
    mod.write_text(USER_MODULE)
    assert main(["models", "--module", str(mod)]) == 0
    listing = capsys.readouterr().out
    assert "my-3rpr: my own planar manipulator" in listing and "alpha [rad]" in listing
    out = tmp_path / "mine.csv"
    assert main(["simulate", "--module", str(mod), "--model", "my-3rpr", "--x0", "0.05", "-0.05", "0.1",
                 "--t-end", "0.02", "--samples", "2", "--output", str(out)]) == 0
    assert _dict_rows(out)[0].keys() >= {"t", "x", "y", "alpha", "rho_1", "energy"}
    assert json.loads((tmp_path / "mine.csv.json").read_text())["model"] == "my-3rpr"
    assert main(["track", "--module", str(mod), "--model", "my-3rpr", "--reference", "circle", "--controller",
                 "ctc", "--t-end", "0.02", "--output", str(out)]) == 0
    code = main(["models", "--module", str(tmp_path / "missing.py")])
    assert code == 2 and "missing.py" in capsys.readouterr().err


def test_a_stopped_closed_loop_exits_1_with_its_provenance(tmp_path, capsys, monkeypatch):
    import pmdyn.control as control
    from pmdyn.errors import SingularityError

    def singular(*args, **kwargs):
        raise SingularityError("computed torque at t = 0.1 s: the actuator Jacobian dtheta/dx is singular")

    monkeypatch.setattr(control, "run_loop", singular)
    out = tmp_path / "run.csv"
    code = main(["track", "--model", "3rpr", "--reference", "circle", "--controller", "ctc", "--force-limit", "100",
                 "--output", str(out)])
    assert code == 1 and "closed loop stopped" in capsys.readouterr().err
    record = json.loads((tmp_path / "run.csv.json").read_text())
    assert record["status"] == "stopped" and "singular" in record["stop_reason"] and not out.exists()


def test_dash_output_writes_the_provenance_only_where_asked(tmp_path, capsys):
    args = ["simulate", "--model", "3rpr", "--x0", "0.05", "-0.05", "0.1", "--t-end", "0.02", "--samples", "2",
            "--output", "-"]
    assert main(args) == 0
    assert capsys.readouterr().out.splitlines()[0] == "t,x,y,alpha,rho_1,rho_2,rho_3,energy"
    assert main(args + ["--provenance", str(tmp_path / "run.json")]) == 0
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "ok" and record["rows"] == 3 and record["command"][-1] == str(tmp_path / "run.json")
