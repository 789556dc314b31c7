"""Issue 15: the docstring examples of the new control modules run (kept apart from test_doctests.py)."""

import doctest
import importlib

import pytest

MODULES = ["pmdyn.control.operational", "pmdyn.control.loop", "pmdyn.control.mpc", "pmdyn.control.wrench",
           "pmdyn.control.study", "pmdyn.control.compiled"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no docstring example"
    assert result.failed == 0
