"""The warm path: a declared model whose kernels are cached loads from its manifest records without sympy and
without deriving anything; an edited mechanism source, a registered copy or a changed constant never does
(pmdyn.formulations.manifest)."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pmdyn
from pmdyn.codegen.kernel import compiler
from pmdyn.formulations import manifest, registry

SRC = Path(pmdyn.__file__).parent
needs_cc = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")

_BUILT_IN = textwrap.dedent("""
    import json, sys
    import numpy as np
    import pmdyn
    out = {}
    for model, x0 in (("srspm", [0, 0, 1.1, 0, 0, 0]), ("3rpr", [0.05, -0.05, 0.1]),
                      ("six-rss", [0, 0, 0.3, 0, 0, 0])):
        for formulation in ("ecs-task", "ecs-actuator"):
            traj = pmdyn.simulate(x0, model=model, formulation=formulation, t_end=0.05, samples=5)
            out[f"{model} {formulation}"] = traj.pose.tolist()
    out["sympy"] = "sympy" in sys.modules
    print(json.dumps(out))
""")


def _run(script, *args, env=None):
    res = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True,
                         env=dict(os.environ, PMDYN_PROGRESS="0", **(env or {})), timeout=1200)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


@needs_cc
def test_a_cached_built_in_model_simulates_without_importing_sympy():
    first = _run(_BUILT_IN)             # writes what is missing (kernels, manifest records)
    second = _run(_BUILT_IN)
    assert second.pop("sympy") is False, "the warm path imported sympy"
    first.pop("sympy")
    assert second == first              # the same kernels: the same numbers, to the last digit
    # and the same as the full path in this process (the reference numbers of the tests elsewhere)
    here = pmdyn.simulate([0, 0, 1.1, 0, 0, 0], model="srspm", t_end=0.05, samples=5)
    np.testing.assert_array_equal(here.pose, np.array(second["srspm ecs-task"]))


_CLASSICAL = textwrap.dedent("""
    import json, sys
    import pmdyn
    out = {}
    for formulation, t_end in (("configuration", 0.05), ("actuator", 0.05), ("task", 0.05)):
        traj = pmdyn.simulate([0, 0, 1.1, 0, 0, 0], formulation=formulation, t_end=t_end, samples=5)
        out[formulation] = traj.pose.tolist()
    out["sympy"] = "sympy" in sys.modules
    print(json.dumps(out))
""")


@needs_cc
def test_the_classical_formulations_load_without_importing_sympy():
    """The SRSPM's configuration, actuator and task spaces (thesis Ch. 4) take the warm path too."""
    first = _run(_CLASSICAL)
    second = _run(_CLASSICAL)
    assert second.pop("sympy") is False, "the warm path of the classical formulations imported sympy"
    first.pop("sympy")
    assert second == first


# ---- an edited mechanism source misses the manifest ------------------------------------------------------
_PLACED = textwrap.dedent("""
    import json, sys
    import numpy as np
    import pmdyn.mechanisms
    pmdyn.mechanisms.__path__.append(sys.argv[1])
    from pmdyn.formulations.extended import TaskSpace
    y = np.r_[[0.05, -0.05, 0.1], [0.2, -0.1, 0.3]]
    fast = TaskSpace(sys.argv[2]).rhs(0.25, y)
    sympy = "sympy" in sys.modules
    slow = TaskSpace(sys.argv[2], compiled=False).rhs(0.25, y)
    print(json.dumps(dict(sympy=sympy, fast=fast.tolist(), slow=slow.tolist())))
""")


def _place(root: Path, package: str, model: str):
    """A copy of the 3-RPR package placed on pmdyn.mechanisms's path (``root/package``) whose model is called
    ``model``, with the generated closed form as its numeric IK too (so its numpy path follows an edited IK)."""
    target = root / package
    shutil.copytree(SRC / "mechanisms" / "three_rpr", target, ignore=shutil.ignore_patterns("__pycache__"))
    for path in (target / "__init__.py", target / "specification.py"):
        path.write_text(path.read_text().replace('"3rpr"', f'"{model}"'))
    spec = target / "specification.py"
    text = spec.read_text()
    assert "configuration=three_rpr.configuration" in text
    spec.write_text(text.replace("configuration=three_rpr.configuration", "configuration=None"))
    return target


@needs_cc
def test_an_edited_mechanism_source_misses_the_manifest(tmp_path):
    """A placed mechanism runs from its manifest once its kernels are cached; its IK edited in the source (the
    other branch: negative leg lengths) misses the manifest in the next process, which derives the edited kernels
    (its compiled numbers are its numpy path's, not the original's)."""
    root = tmp_path / "placed"
    target = _place(root, "warm_rpr", "warm-rpr")
    env = dict(PMDYN_CACHE_DIR=str(tmp_path / "cache"))
    first = _run(_PLACED, root, "warm-rpr", env=env)
    second = _run(_PLACED, root, "warm-rpr", env=env)
    assert first["sympy"] is True and second["sympy"] is False           # cold, then from the manifest
    assert second["fast"] == first["fast"]
    np.testing.assert_allclose(second["fast"], second["slow"], rtol=0, atol=1e-10)

    desc = target / "description.py"
    text = desc.read_text()
    old = ("        values[phi[i - 1]] = sp.atan2(d[1], d[0])\n"
           "        values[rho[i - 1]] = length\n")
    assert old in text
    desc.write_text(text.replace(old, "        values[phi[i - 1]] = sp.atan2(-d[1], -d[0])\n"
                                      "        values[rho[i - 1]] = -length\n"))
    edited = _run(_PLACED, root, "warm-rpr", env=env)
    assert edited["sympy"] is True                                       # the manifest missed: derived again
    np.testing.assert_allclose(edited["fast"], edited["slow"], rtol=0, atol=1e-10)
    assert np.abs(np.array(edited["fast"]) - np.array(first["fast"])).max() > 1e-3   # the edited numbers


# ---- what has no manifest ---------------------------------------------------------------------------------
def test_a_registered_copy_has_no_manifest():
    base = registry.specification("3rpr")
    assert manifest.source_key(base) is not None
    copy = registry.register(dataclasses.replace(base, name="warm-copy"), replace=True)
    try:
        assert manifest.source_key(copy) is None
        assert manifest.lookup(copy, ["model", "auto", "[]"]) is None
    finally:
        registry.unregister("warm-copy")
    # a declared model replaced by register(replace=True) under its own name: not what its package declares
    replaced = registry.register(dataclasses.replace(base), replace=True)
    try:
        assert manifest.source_key(replaced) is None
    finally:
        registry.register(base, replace=True)
    assert manifest.source_key(base) is not None


def test_a_changed_constant_or_function_of_a_mechanism_module_changes_the_source_key(monkeypatch):
    spec = registry.specification("3rpr")
    module = sys.modules[spec.inverse_kinematics.__module__]
    before = manifest.source_key(spec)
    assert manifest.source_key(spec) == before                            # the same sources, the same key
    monkeypatch.setattr(module, "MIN_LENGTH", module.MIN_LENGTH * 2)
    changed = manifest.source_key(spec)
    assert changed != before
    monkeypatch.undo()
    assert manifest.source_key(spec) == before

    def coordinates():                                                    # a helper replaced at run time
        raise AssertionError("not called")
    monkeypatch.setattr(module, "coordinates", coordinates)
    assert manifest.source_key(spec) != before



# ---- the warm command line ---------------------------------------------------------------------------------
_CLI = textwrap.dedent("""
    import json, subprocess, sys
    started = []
    real = subprocess.Popen.__init__
    def record(self, args, *a, **k):
        started.append(str(args))
        real(self, args, *a, **k)
    subprocess.Popen.__init__ = record
    from pmdyn.cli import main
    code = main(["simulate", "--x0", "0", "0", "1.1", "0", "0", "0", "--t-end", "0.1", "--samples", "10",
                 "--output", sys.argv[1]])
    heavy = [m for m in ("sympy", "scipy", "matplotlib", "importlib.metadata", "pmdyn.control.study")
             if m in sys.modules]
    print(json.dumps(dict(code=code, heavy=heavy, started=started)))
""")


@needs_cc
def test_the_warm_command_line_imports_and_asks_nothing_it_does_not_need(tmp_path):
    """With the kernels cached, ``pmdyn simulate`` imports no sympy, scipy, matplotlib or importlib.metadata
    and starts no process (the compiler's and GSL's answers are kept, pmdyn.codegen.probes)."""
    out = tmp_path / "run.csv"
    _run(_CLI, out)                     # writes what is missing
    warm = _run(_CLI, out)
    assert warm == dict(code=0, heavy=[], started=[])
    assert json.loads(out.with_name("run.csv.json").read_text())["versions"]["numpy"] == np.__version__
