"""``pmdyn identify``: recorded runs in the columns ``pmdyn track`` writes, to an identified parameter set that
``--params`` reads back; unusable data refused with the reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pmdyn import cli
from pmdyn.formulations.extended import specification
from pmdyn.simulation.parameters import load
from pmdyn.simulation.simulate import read_csv


@pytest.fixture(scope="module")
def run3(tmp_path_factory):
    """A closed-loop run of the 3-RPR with a 0.5 kg payload (its plant) under computed torque."""
    path = tmp_path_factory.mktemp("runs") / "run.csv"
    code = cli.main(["track", "--model", "3rpr", "--reference", "lissajous", "--controller", "ctc",
                     "--plant-params", '{"payload": 0.5}', "--output", str(path)])
    assert code == 0
    return path


def test_identify_writes_parameters_that_params_reads(run3, tmp_path, capsys):
    out = tmp_path / "identified.json"
    assert cli.main(["identify", "--model", "3rpr", "--data", str(run3), "--output", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "platform.m + 3 rod.m" in printed and "residual RMS" in printed
    spec = specification("3rpr")
    P = load(spec, str(out))
    prior = spec.default_parameters()
    # the identifiable total mass moving with the platform: platform + three rods, with the 0.5 kg payload
    # (within 1 %: the run's filtered data)
    total = P.platform_mass + 3 * P.rod_mass
    assert total == pytest.approx(prior.platform_mass + 0.5 + 3 * prior.rod_mass, rel=1e-2)
    assert np.array_equal(P.base_points, prior.base_points)       # the geometry is the prior's


def _write(path, columns):
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, rows, delimiter=",")


@pytest.mark.parametrize("damage, why", [
    ("short", "too short"), ("nan", "not finite"), ("jitter", "inconsistent sampling"),
    ("column", "no column"), ("still", "not exciting")])
def test_identify_refuses_bad_data(run3, tmp_path, capsys, damage, why):
    columns = read_csv(run3)
    if damage == "short":
        columns = {k: v[:30] for k, v in columns.items()}
    elif damage == "nan":
        columns["y"][400] = np.nan
    elif damage == "jitter":
        columns["t"] = columns["t"] + 3e-4 * (np.arange(len(columns["t"])) % 2)
    elif damage == "column":
        del columns["f2"]
    else:                                   # at rest, holding the pose: nothing is excited
        for c in ("x", "y", "alpha", "f1", "f2", "f3"):
            columns[c] = np.full_like(columns[c], columns[c][0])
    path = tmp_path / "bad.csv"
    _write(path, columns)
    code = cli.main(["identify", "--model", "3rpr", "--data", str(path), "--output", str(tmp_path / "o.json")])
    assert code == 2
    assert why in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_identify_validates_its_options(run3, tmp_path, capsys):
    assert cli.main(["identify", "--model", "3rpr", "--data", str(run3), "--cutoff", "-1", "--output",
                     str(tmp_path / "o.json")]) == 2
    assert "--cutoff" in capsys.readouterr().err
