"""The package's architecture: imports flow one way, no generic module imports a mechanism, and no module
reaches another's private names."""

import ast
from pathlib import Path

import pytest

import pmdyn

SRC = Path(pmdyn.__file__).parent

# the layers, bottom to top: a module may import its own layer and those below. Every module of pmdyn is in
# one (test_every_module_has_a_layer). The mechanism packages are the top layer: each imports the generic
# layers it needs, and no generic module imports them.
LAYERS = [
    {"errors", "validation", "numerics", "files", "report", "plotting", "data", "lazy"},
    {"description"},
    {"symbolic"},
    {"codegen"},
    {"ode", "kinematics"},
    {"formulations"},
    {"simulation", "control", "identification"},
    {"viz", "peers", "ledger"},
    {"cli", "__main__"},
    {"mechanisms"},
]
RANK = {name: k for k, layer in enumerate(LAYERS) for name in layer}
MECHANISMS = ("pmdyn", "mechanisms")


def _modules(root=SRC):
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root.parent).with_suffix("").parts
        yield path, parts


def _imports(path, parts):
    """(imported pmdyn module path, names) of every import in the file (also those inside functions)."""
    package = list(parts[:-1])
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1] + (node.module.split(".") if node.module else [])
            else:
                base = (node.module or "").split(".")
            if base and base[0] == "pmdyn":
                yield base, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "pmdyn":
                    yield a.name.split("."), []


#: leaf modules that import nothing of pmdyn but the errors: usable from every layer
LEAVES = {("pmdyn", "kinematics", "rotations"), ("pmdyn", "description", "rotations")}


def _layer(parts):
    if tuple(parts) in LEAVES:
        return 0
    return RANK.get(parts[1]) if len(parts) > 1 else None


def _generic(parts):
    """Whether a module is generic: not a mechanism package's, and not the top-level facade ``pmdyn``."""
    return tuple(parts[:2]) != MECHANISMS and tuple(parts) != ("pmdyn", "__init__")


def _targets(target, names):
    """The modules an import names: ``from pmdyn.mechanisms import srspm`` names pmdyn.mechanisms.srspm."""
    if tuple(target) == MECHANISMS:
        return [target + [n] for n in names] or [target]
    return [target]


def _violations(root=SRC):
    for path, parts in _modules(root):
        own = _layer(parts)
        for target, names in _imports(path, parts):
            if target[:len(parts)] != list(parts):
                private = [n for n in names if n.startswith("_") and not n.startswith("__")]
                if private:
                    yield f"{'.'.join(parts)} imports the private {private} of {'.'.join(target)}"
            for t in _targets(target, names):
                if tuple(t[:2]) != MECHANISMS or len(t) < 3:
                    continue
                if _generic(parts):
                    yield f"{'.'.join(parts)} (generic) imports the mechanism {'.'.join(t)}"
                elif tuple(parts[:2]) == MECHANISMS and len(parts) > 3 and t[2] != parts[2]:
                    yield f"{'.'.join(parts)} imports another mechanism, {'.'.join(t)}"
            if path.name == "__init__.py" or own is None or len(target) < 2:
                continue
            theirs = _layer(target)
            if theirs is not None and theirs > own:
                yield f"{'.'.join(parts)} imports {'.'.join(target)} (a layer above)"


def test_imports_flow_down_and_stay_public():
    assert list(_violations()) == []


def test_every_module_has_a_layer():
    unplaced = [".".join(parts) for _, parts in _modules() if len(parts) > 1 and parts[1] != "__init__"
                and _layer(parts) is None]
    assert unplaced == []


def test_the_check_catches_an_upward_import_a_private_name_and_a_mechanism_in_a_generic_module(tmp_path):
    bad = tmp_path / "pmdyn" / "kinematics"
    bad.mkdir(parents=True)
    (bad / "bad.py").write_text("from ..formulations.extended import TaskSpace\nfrom ..codegen.model import _x\n")
    (bad / "__init__.py").write_text("from ..mechanisms.srspm.fk import forward_kinematics\n")
    control = tmp_path / "pmdyn" / "control"
    control.mkdir()
    (control / "loop.py").write_text("def f():\n    from ..mechanisms import six_rss\n")
    (tmp_path / "pmdyn" / "cli.py").write_text("import pmdyn.mechanisms.three_rpr.specification\n")
    found = list(_violations(tmp_path / "pmdyn"))
    assert any("a layer above" in v for v in found) and any("private ['_x']" in v for v in found)
    mechanisms = sorted(v for v in found if "imports the mechanism" in v)
    assert mechanisms == ["pmdyn.cli (generic) imports the mechanism pmdyn.mechanisms.three_rpr.specification",
                          "pmdyn.control.loop (generic) imports the mechanism pmdyn.mechanisms.six_rss",
                          "pmdyn.kinematics.__init__ (generic) imports the mechanism pmdyn.mechanisms.srspm.fk"]


def test_a_mechanism_package_imports_the_generic_layers_but_no_other_mechanism(tmp_path):
    pkg = tmp_path / "pmdyn" / "mechanisms" / "mine"
    pkg.mkdir(parents=True)
    (pkg / "specification.py").write_text("from ...formulations.registry import Specification\n"
                                          "from ...viz.scene import Sphere\nfrom . import description\n"
                                          "from ..mine.viz import visuals\n")
    assert list(_violations(tmp_path / "pmdyn")) == []
    (pkg / "description.py").write_text("from ..srspm.parameters import SRSPMParameters\n")
    assert list(_violations(tmp_path / "pmdyn")) == [
        "pmdyn.mechanisms.mine.description imports another mechanism, pmdyn.mechanisms.srspm.parameters"]


def test_kinematics_imports_neither_simulation_nor_formulations():
    for path, parts in _modules():
        if parts[1] != "kinematics":
            continue
        for target, _ in _imports(path, parts):
            assert target[1:2] not in (["simulation"], ["formulations"]), \
                f"{'.'.join(parts)} imports {'.'.join(target)}"


@pytest.mark.parametrize("module", ["pmdyn.mechanisms.srspm", "pmdyn.mechanisms.six_rss", "pmdyn.mechanisms.three_rpr",
                                    "pmdyn.formulations.registry"])
def test_a_mechanism_package_and_the_registry_import_without_sympy(module):
    # the declarations the registry reads cost no derivation: a fresh interpreter imports them, and lists the
    # model names, without loading sympy
    import subprocess
    import sys
    code = (f"import sys, importlib; importlib.import_module({module!r}); "
            "from pmdyn.formulations.registry import model_names; names = model_names(); "
            "assert 'sympy' not in sys.modules, 'sympy loaded'; print(' '.join(names))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert {"3rpr", "six-rss", "srspm"} <= set(out)
