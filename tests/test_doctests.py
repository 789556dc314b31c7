"""The examples in the public docstrings run (numpydoc ``Examples`` sections, as doctests).

Every module of ``pmdyn`` whose source holds a doctest prompt is collected, so no example is left unrun; the
modules that define the package's public names must be among them; and no public name exported by ``pmdyn`` or
a subpackage's ``__all__`` may lose its ``Examples`` section (:data:`WITHOUT_EXAMPLES` lists those that have
none yet, and may only shrink).
"""

import doctest
import importlib
import inspect
import re
from pathlib import Path

import pytest

import pmdyn

SRC = Path(pmdyn.__file__).parent


def _module_name(path):
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


#: every module with a doctest prompt in its source
MODULES = sorted(_module_name(p) for p in SRC.rglob("*.py") if ">>> " in p.read_text(encoding="utf-8"))

#: modules that must carry examples (the user-facing ones)
REQUIRED = ["pmdyn", "pmdyn.data", "pmdyn.validation", "pmdyn.formulations.extended", "pmdyn.formulations.registry", "pmdyn.mechanisms.srspm.specification",
            "pmdyn.mechanisms.six_rss.specification", "pmdyn.simulation.simulate", "pmdyn.control.tracking", "pmdyn.numerics",
            "pmdyn.ode", "pmdyn.viz.mechanism", "pmdyn.control.operational", "pmdyn.control.loop",
            "pmdyn.control.mpc", "pmdyn.control.wrench", "pmdyn.control.study", "pmdyn.peers.common"]

#: the packages whose ``__all__`` is the public API
PACKAGES = ["pmdyn", "pmdyn.description", "pmdyn.mechanisms", "pmdyn.symbolic", "pmdyn.codegen", "pmdyn.ode",
            "pmdyn.numerics", "pmdyn.kinematics", "pmdyn.formulations", "pmdyn.simulation", "pmdyn.control",
            "pmdyn.viz", "pmdyn.peers", "pmdyn.data", "pmdyn.mechanisms.srspm", "pmdyn.mechanisms.six_rss",
            "pmdyn.mechanisms.three_rpr"]

#: public functions and classes (by defining module) still without an Examples section: may only shrink (the
#: meshcat viewers need a running server; the still image needs a browser)
WITHOUT_EXAMPLES = {
    'pmdyn.viz.mechanism.register_visuals', 'pmdyn.viz.meshcat_scene.LiveViewer',
    'pmdyn.viz.meshcat_scene.animate', 'pmdyn.viz.meshcat_scene.show', 'pmdyn.viz.still.still_image',
}


def public_callables():
    """{defining module.qualname: has an ``Examples`` section with a prompt} over the packages' ``__all__``."""
    found = {}
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                doc = inspect.getdoc(obj) or ""
                found[f"{obj.__module__}.{obj.__qualname__}"] = bool(
                    re.search(r"^Examples\n-{8}", doc, re.M)) and ">>> " in doc
    return found


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has a '>>> ' outside its docstrings' examples"
    assert result.failed == 0


def test_the_user_facing_modules_carry_examples():
    assert sorted(set(REQUIRED) - set(MODULES)) == []


def test_public_names_keep_their_examples():
    found = public_callables()
    missing = {name for name, ok in found.items() if not ok}
    assert sorted(missing - WITHOUT_EXAMPLES) == [], "public names without an Examples section"
    assert sorted(WITHOUT_EXAMPLES - missing) == [], "these have examples now: remove them from WITHOUT_EXAMPLES"
