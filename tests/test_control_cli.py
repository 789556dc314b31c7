"""Issue 15: ``pmdyn track`` (pmdyn.tracking_cli)."""

import csv
import json

import numpy as np
import pytest

from pmdyn.cli import main
from pmdyn.control.loop import FORCE_LIMIT
from pmdyn.tracking_cli import COLUMNS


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
    assert np.allclose(data[:, 19], np.linalg.norm(data[:, 7:10] - data[:, 1:4], axis=1), atol=1e-10)
    assert (data[:, 20] > 0).all()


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
