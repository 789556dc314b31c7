"""The book's API reference (book/api/, built by Sphinx autodoc with the helpers of book/_ext/pmdyn_api.py).

The strict book build fails on any unresolved reference; these checks keep the reference complete without a build:
every package of pmdyn has a page, every page is in the table of contents, and the helpers that load the exports,
find the mechanism packages and resolve an object's other names do what the build relies on.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys
from pathlib import Path

import pytest
import yaml

import pmdyn

TOP = Path(__file__).resolve().parents[1]
API = TOP / "book" / "api"
sys.path.insert(0, str(TOP / "book" / "_ext"))
pmdyn_api = importlib.import_module("pmdyn_api")


def _toc_files(node) -> set[str]:
    if isinstance(node, dict):
        return ({node["file"]} if "file" in node else set()).union(*map(_toc_files, node.values()))
    if isinstance(node, list):
        return set().union(*map(_toc_files, node))
    return set()


def documented() -> set[str]:
    return {m for page in API.glob("*.md")
            for m in re.findall(r"\.\. automodule:: ([\w.]+)", page.read_text(encoding="utf-8"))}


def test_every_package_has_a_page():
    packages = {f"pmdyn.{info.name}" for info in pkgutil.iter_modules(pmdyn.__path__)
                if info.ispkg and not info.name.startswith("_")}
    missing = sorted(packages - documented())
    assert not missing, f"packages without a page in book/api/ (add an automodule of each): {missing}"


def test_every_page_is_in_the_toc():
    toc = _toc_files(yaml.safe_load((TOP / "_toc.yml").read_text(encoding="utf-8")))
    pages = {f"book/api/{p.stem}" for p in API.glob("*.md")}
    assert pages and pages <= toc, f"API pages missing from _toc.yml: {sorted(pages - toc)}"


def test_every_name_of_every_all_exists():
    pmdyn_api.load_exports()        # raises AttributeError on a name of an __all__ that the module lacks
    assert "simulate" in vars(pmdyn) and "TaskSpace" in vars(importlib.import_module("pmdyn.formulations"))


def test_a_new_mechanism_package_is_listed_without_an_edit(tmp_path, monkeypatch):
    mechanisms = importlib.import_module("pmdyn.mechanisms")
    (tmp_path / "five_bar").mkdir()
    (tmp_path / "five_bar" / "__init__.py").write_text('"""A planar five-bar."""\n')
    (tmp_path / "not_a_package.py").write_text("")
    before = pmdyn_api.mechanism_packages()
    monkeypatch.setattr(mechanisms, "__path__", [*mechanisms.__path__, str(tmp_path)])
    after = pmdyn_api.mechanism_packages()
    assert sorted(set(after) - set(before)) == ["pmdyn.mechanisms.five_bar"]
    assert "pmdyn.mechanisms.five_bar" in pmdyn_api.documented_modules()


@pytest.mark.parametrize("text, expected", [
    ("the |force| of leg 1", r"the \|force\| of leg 1"),
    (":math:`|c| < 1` and ``|x|``", ":math:`|c| < 1` and ``|x|``"),    # literals and roles untouched
    ("a table | cell |", "a table | cell |"),
])
def test_absolute_values_are_not_substitutions(text, expected):
    assert pmdyn_api._escape_bars(text) == expected


def test_a_dotted_name_finds_what_python_finds():
    from pmdyn.simulation import simulate as function
    from pmdyn.simulation.simulate import formulations

    assert pmdyn_api._import("pmdyn.simulation.simulate") is function          # the package's attribute
    assert pmdyn_api._import("pmdyn.simulation.simulate.formulations") is formulations   # else the module's
    assert pmdyn_api._import("pmdyn.simulatee") is None
    assert pmdyn_api._import("pmdyn.simulation.Trajectory.posee") is None


def test_instance_attributes_are_told_from_typos():
    from pmdyn.simulation import Trajectory

    assert pmdyn_api._has_instance_attribute(Trajectory, "pose")
    assert not pmdyn_api._has_instance_attribute(Trajectory, "posee")


def test_a_signature_with_a_repr_default_stays_parseable():
    sig = "(a: int, b: dict = <factory>, c=<function _no_limits>)"
    assert pmdyn_api.readable_signature(None, "class", "x", None, {}, sig, None) == \
        ("(a: int, b: dict = ..., c=_no_limits)", None)
