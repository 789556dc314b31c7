"""The registry is derived from the mechanism packages: a package that declares its models is found (under
pmdyn.mechanisms, or installed with an entry point), and nothing generic names a mechanism."""

import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import pmdyn
from pmdyn import simulate
from pmdyn.errors import ParameterError
from pmdyn.formulations import registry
from pmdyn.formulations.extended import TaskSpace

SRC = Path(pmdyn.__file__).parent
THREE_RPR = SRC / "mechanisms" / "three_rpr"
X0 = [0.05, -0.05, 0.1]


def _copy_package(target: Path, model: str, absolute: bool):
    """A copy of the 3-RPR package at ``target`` whose model is called ``model`` (its description and kernels
    are the 3-RPR's). ``absolute``: its imports of pmdyn spelled absolutely, as a package of its own would."""
    shutil.copytree(THREE_RPR, target, ignore=shutil.ignore_patterns("__pycache__"))
    for path in target.glob("*.py"):
        text = path.read_text()
        if absolute:
            text = re.sub(r"from \.\.\.(\w)", r"from pmdyn.\1", text)
            text = text.replace("from ...lazy", "from pmdyn.lazy")
        if path.name in ("__init__.py", "specification.py"):
            text = text.replace('"3rpr"', f'"{model}"')
        path.write_text(text)


def _forget(prefix):
    for name in [m for m in sys.modules if m == prefix or m.startswith(prefix + ".")]:
        del sys.modules[name]


@pytest.fixture
def installed(tmp_path):
    """A fourth mechanism package installed in a temporary folder, found through the entry-point group."""
    _copy_package(tmp_path / "fourth_rpr", "fourth-rpr", absolute=True)
    info = tmp_path / "fourth_rpr-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fourth-rpr\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{registry.ENTRY_POINTS}]\nfourth-rpr = fourth_rpr\n")
    sys.path.insert(0, str(tmp_path))
    try:
        registry.discover(refresh=True)
        yield "fourth-rpr"
    finally:
        sys.path.remove(str(tmp_path))
        _forget("fourth_rpr")
        registry.unregister("fourth-rpr")
        registry.discover(refresh=True)


@pytest.fixture
def placed(tmp_path, monkeypatch):
    """A fifth mechanism package placed on pmdyn.mechanisms's path (a folder pmdyn/mechanisms/<name>/)."""
    root = tmp_path / "pmdyn" / "mechanisms"
    root.mkdir(parents=True)
    _copy_package(root / "fifth_rpr", "fifth-rpr", absolute=False)
    import pmdyn.mechanisms
    path = list(pmdyn.mechanisms.__path__)
    pmdyn.mechanisms.__path__.append(str(root))
    try:
        registry.discover(refresh=True)
        yield "fifth-rpr"
    finally:
        pmdyn.mechanisms.__path__[:] = path
        _forget("pmdyn.mechanisms.fifth_rpr")
        registry.unregister("fifth-rpr")
        registry.discover(refresh=True)


def _same_motion_as_the_3rpr(name):
    kw = dict(t_end=0.1, samples=4, rtol=1e-10, atol=1e-10)
    theirs, ours = simulate(X0, model=name, **kw), simulate(X0, model="3rpr", **kw)
    np.testing.assert_allclose(theirs.pose, ours.pose, rtol=0, atol=1e-12)
    assert theirs.pose[-1, 1] < X0[1] - 1e-3                 # it falls: the comparison is not of two rests
    assert registry.specification(name).name == name and registry.specification(name).home == tuple(X0)


def test_a_fourth_mechanism_installed_with_an_entry_point_is_reachable(installed, tmp_path, capsys):
    assert installed in registry.model_names() and installed in pmdyn.models()
    assert registry.discover()[installed][2] == "entry point fourth-rpr"
    _same_motion_as_the_3rpr(installed)
    assert TaskSpace(installed).spec.visuals is not None
    from pmdyn import cli                                       # and from the command line
    assert cli.main(["models"]) == 0 and installed in capsys.readouterr().out
    out = tmp_path / "fourth.csv"
    assert cli.main(["simulate", "--model", installed, "--x0", *map(str, X0), "--t-end", "0.05", "--samples", "2",
                     "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0].startswith("t,x,y,alpha,rho_1")


def test_a_mechanism_package_placed_on_the_mechanisms_path_is_reachable(placed):
    assert registry.discover()[placed][0] == "pmdyn.mechanisms.fifth_rpr.specification"
    _same_motion_as_the_3rpr(placed)


def test_the_shipped_models_come_from_their_packages():
    declared = registry.discover()
    assert {name: declared[name][0] for name in ("3rpr", "six-rss", "srspm")} == {
        "3rpr": "pmdyn.mechanisms.three_rpr.specification", "six-rss": "pmdyn.mechanisms.six_rss.specification",
        "srspm": "pmdyn.mechanisms.srspm.specification"}


def test_no_generic_module_holds_a_table_of_the_models():
    # beyond the imports (test_layers): no dict keyed by the shipped models' names in a generic module (the
    # companion programs' data files, named after the programs, are data, not a registry)
    import ast
    shipped = {"srspm", "six-rss", "3rpr"}
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.parts[0] in ("mechanisms", "data") or rel == Path("__init__.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Dict) and any(isinstance(k, ast.Constant) and k.value in shipped
                                                  for k in node.keys):
                found.append(f"{rel}:{node.lineno}")
    assert found == []


def test_a_declaration_that_is_not_its_model_is_refused(tmp_path):
    root = tmp_path / "pmdyn" / "mechanisms"
    root.mkdir(parents=True)
    _copy_package(root / "wrong_rpr", "wrong-rpr", absolute=False)
    spec = root / "wrong_rpr" / "specification.py"
    spec.write_text(spec.read_text().replace('name="wrong-rpr"', 'name="other"'))
    import pmdyn.mechanisms
    path = list(pmdyn.mechanisms.__path__)
    pmdyn.mechanisms.__path__.append(str(root))
    try:
        registry.discover(refresh=True)
        with pytest.raises(ParameterError, match="not the Specification of a model named 'wrong-rpr'"):
            registry.specification("wrong-rpr")
    finally:
        pmdyn.mechanisms.__path__[:] = path
        _forget("pmdyn.mechanisms.wrong_rpr")
        registry.discover(refresh=True)


def test_register_and_unregister_a_model_of_ones_own():
    spec = registry.specification("3rpr")
    import dataclasses
    mine = dataclasses.replace(spec, name="my-rpr", formulations={})
    try:
        assert registry.register(mine) is mine and registry.specification("my-rpr") is mine
        with pytest.raises(ParameterError, match="registered already"):
            registry.register(dataclasses.replace(mine))
    finally:
        registry.unregister("my-rpr")
    with pytest.raises(ParameterError, match="my-rpr"):
        registry.specification("my-rpr")


@pytest.mark.parametrize("name", ["srspm", "six-rss", "3rpr"])
def test_every_shipped_parameter_class_provides_what_a_specification_needs(name):
    # a default set, hashing (the run-time parameter vectors are memoised per set) and a JSON form (the one
    # loader's, pmdyn.simulation.parameters) whose round trip is exact
    from pmdyn.simulation.parameters import load, to_json
    spec = registry.specification(name)
    params = spec.default_parameters()
    assert isinstance(params, spec.parameters) and isinstance(hash(params), int)
    text = to_json(spec, params)
    assert to_json(spec, load(spec, text)) == text


def test_the_home_pose_and_the_visuals_belong_to_the_specification():
    import dataclasses
    from pmdyn.viz.mechanism import mechanism_scene, register_visuals, visuals_of
    spec = registry.specification("3rpr")
    with pytest.raises(ParameterError, match="home pose of 2 numbers for 3 task coordinates"):
        dataclasses.replace(spec, name="bad-rpr", home=(0.0, 0.1))
    bare = registry.register(dataclasses.replace(spec, name="bare-rpr", home=None, visuals=None, formulations={}))
    try:
        with pytest.raises(ParameterError, match="needs a pose"):
            mechanism_scene(bare)
        plain = mechanism_scene(bare, pose=X0)                         # a sphere per body
        assert visuals_of(bare) is None and "platform/0" in plain
        register_visuals(bare, spec.visuals)                          # a look for a specification without one
        assert visuals_of("bare-rpr") is spec.visuals
        assert set(mechanism_scene(bare, pose=X0).names) == set(mechanism_scene("3rpr").names)
    finally:
        register_visuals(bare, None)
        registry.unregister("bare-rpr")
