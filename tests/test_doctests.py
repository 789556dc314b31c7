"""The examples in the public docstrings run (numpydoc ``Example`` sections, as doctests)."""

import doctest
import importlib

import pytest

# modules whose docstrings carry examples; each must have at least one and all must pass
MODULES = ["pmdyn", "pmdyn.data", "pmdyn.validation", "pmdyn.formulations.extended", "pmdyn.formulations.srspm",
           "pmdyn.formulations.six_rss", "pmdyn.simulation.simulate", "pmdyn.control.tracking", "pmdyn.numerics",
           "pmdyn.ode", "pmdyn.simulation.integrators", "pmdyn.viz.mechanism", "pmdyn.report"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no docstring example"
    assert result.failed == 0
