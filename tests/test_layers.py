"""The package's architecture: imports flow one way, and no module reaches another's private names."""

import ast
from pathlib import Path

import pytest

import pmdyn

SRC = Path(pmdyn.__file__).parent

# the layers, bottom to top: a module may import its own layer and those below (package __init__ files, which
# re-export, are exempt)
LAYERS = [
    {"errors", "validation", "numerics", "files", "report", "plotting", "data", "lazy"},
    {"description"},
    {"mechanisms", "symbolic"},
    {"codegen"},
    {"ode", "kinematics"},
    {"formulations"},
    {"simulation", "control"},
    {"viz", "peers", "cli"},
]
RANK = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def _modules(root=SRC):
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root.parent).with_suffix("").parts
        yield path, parts


def _imports(path, parts):
    """(imported pmdyn module path, names) of every import in the file."""
    package = list(parts[:-1]) if path.name != "__init__.py" else list(parts[:-1])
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


def _violations(root=SRC):
    for path, parts in _modules(root):
        own = _layer(parts)
        for target, names in _imports(path, parts):
            if target[:len(parts)] != list(parts):
                private = [n for n in names if n.startswith("_") and not n.startswith("__")]
                if private:
                    yield f"{'.'.join(parts)} imports the private {private} of {'.'.join(target)}"
            if path.name == "__init__.py" or own is None or len(target) < 2:
                continue
            theirs = _layer(target)
            if theirs is not None and theirs > own:
                yield f"{'.'.join(parts)} imports {'.'.join(target)} (a layer above)"


def test_imports_flow_down_and_stay_public():
    assert list(_violations()) == []


def test_the_check_catches_an_upward_import_and_a_private_name(tmp_path):
    bad = tmp_path / "pmdyn" / "kinematics"
    bad.mkdir(parents=True)
    (bad / "bad.py").write_text("from ..formulations.extended import TaskSpace\nfrom ..codegen.model import _x\n")
    found = list(_violations(tmp_path / "pmdyn"))
    assert any("a layer above" in v for v in found) and any("private ['_x']" in v for v in found)


def test_kinematics_imports_neither_simulation_nor_formulations():
    for path, parts in _modules():
        if parts[1] != "kinematics":
            continue
        for target, _ in _imports(path, parts):
            assert target[1:2] not in (["simulation"], ["formulations"]), f"{'.'.join(parts)} imports {'.'.join(target)}"
