"""Files users keep: one parameter loader (what ``pmdyn params`` writes reads back everywhere), one plain-CSV
writer with its provenance beside it, and the workspace and units the references and errors are stated in."""

import dataclasses
import json

import numpy as np
import pytest

from pmdyn.cli import main
from pmdyn.control.workspace import units, workspace
from pmdyn.errors import ParameterError
from pmdyn.files import write_provenance, write_table
from pmdyn.formulations.extended import specification
from pmdyn.simulation import make_formulation
from pmdyn.simulation.parameters import fingerprint, load, load_plant, to_json


def _same(p, q):
    for f in dataclasses.fields(p):
        a, b = getattr(p, f.name), getattr(q, f.name)
        assert (a == b) if isinstance(a, (dict, str, type(None))) else np.array_equal(a, b), f.name


@pytest.mark.parametrize("model", ["srspm", "six-rss", "3rpr"])
def test_parameters_round_trip_through_their_json(model, tmp_path):
    spec = specification(model)
    p = spec.default_parameters()
    _same(p, load(spec, to_json(spec, p)))
    path = tmp_path / "p.json"
    assert main(["params", "--model", model, "--output", str(path)]) == 0
    _same(p, load(spec, str(path)))
    assert fingerprint(spec, load(spec, str(path))) == fingerprint(spec, p)
    heavier = load_plant(spec, '{"payload": 2.5}', p)
    assert heavier.platform_mass == pytest.approx(p.platform_mass + 2.5)
    assert fingerprint(spec, heavier) != fingerprint(spec, p)


def test_the_loader_names_what_is_wrong(tmp_path):
    spec = specification("3rpr")
    with pytest.raises(ParameterError, match="format must be 'pmdyn.3rpr-parameters/1'"):
        load(spec, to_json(specification("srspm"), specification("srspm").default_parameters()))
    with pytest.raises(ParameterError, match=r"unknown field\(s\) \['legs'\]"):
        load(spec, '{"legs": 3}')
    with pytest.raises(ParameterError, match="missing.json"):
        load(spec, str(tmp_path / "missing.json"))
    with pytest.raises(ParameterError, match="has no readings"):
        load_plant(spec, '{"reading": "table-labels"}', spec.default_parameters())


def test_one_writer_plain_csv_and_atomic_provenance(tmp_path):
    out = tmp_path / "t.csv"
    with open(out, "w", newline="") as fh:
        write_table(fh, ["t", "x"], [[0.0, 0.1], [0.5, np.nan]])
    assert out.read_text().splitlines() == ["t,x", "0.0,0.1", "0.5,nan"]
    target = write_provenance(out, {"status": "stopped", "value": float("nan"), "array": np.arange(2)})
    assert target.name == "t.csv.json"
    doc = json.loads(target.read_text())           # strict JSON: no NaN
    assert doc["value"] is None and doc["array"] == [0, 1] and doc["versions"]["numpy"] == np.__version__


def test_units_and_workspaces_come_from_the_description():
    assert units(specification("srspm")) == {"task": ("m", "m", "m", "1", "1", "1"), "actuated": ("m",) * 6}
    assert units(specification("six-rss"))["actuated"] == ("rad",) * 6
    centre, half = workspace(make_formulation("ecs-task", model="srspm"))
    assert centre.tolist() == [0, 0, 1, 0, 0, 0] and half.tolist() == [0.5, 0.5, 0.5, 0, 0, 0]   # declared
    task = make_formulation("ecs-task", model="six-rss")
    centre, half = workspace(task)
    assert centre.tolist() == list(task.spec.home) and (half[:3] > 0.05).all() and (half[3:] == 0).all()
    for sign in (1, -1):                            # the box's corners are valid poses of the 6-RSS
        task.kinematics(centre + sign * half, np.zeros(6))


def test_a_case_of_another_model_runs_in_its_own_workspace_and_units():
    from pmdyn.control.study import perturbed_cases, run_case
    case = perturbed_cases(1, model="3rpr", t_end=0.1)[0]
    assert case["model"] == "3rpr" and case["force_limit"] < 1000.0       # its own limit (N), not the SRSPM's
    row = run_case({**case, "arrays": True})
    assert row["desired"].shape == (100, 3) and row["max_error"] < 5e-3
    assert "model" not in perturbed_cases(1)[0]                          # the thesis's cases are as they were


def test_versions_are_the_installed_metadata():
    """The provenance's versions, read from the dist-info folders directly, are what importlib.metadata says
    (and pmdyn's is the version its pyproject.toml declares)."""
    import re
    from importlib import metadata
    from pathlib import Path

    import pmdyn
    from pmdyn.files import installed_version, versions

    found = versions()
    for name in ("numpy", "scipy", "sympy"):
        assert found[name] == metadata.version(name)
    assert installed_version("no-such-distribution-pmdyn") is None
    pyproject = (Path(pmdyn.__file__).parents[2] / "pyproject.toml").read_text()
    assert found["pmdyn"] == re.search(r'^version = "([^"]+)"', pyproject, re.M).group(1)
