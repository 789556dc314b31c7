"""The book build's executions, compared with the stored outputs exactly as nbval compares them.

`make book` executes every chapter from scratch (tools/execute.py, on several workers) and keeps each executed
notebook, as the kernel left it, in ``_build/executed/book/``; the HTML build reads the same executions from its
notebook cache. Executing them a second time for nbval would double the cost of `make test`, so this check reuses
those executions: for every code cell it applies nbval's own comparison
(``nbval.plugin.IPyNbCell.compare_outputs``: the same output keys skipped, PNG/JPEG not compared, streams
coalesced, the sanitizers of ``tests/nbval_sanitize.cfg`` applied to both sides) and honours the same markers
(``# NBVAL_IGNORE_OUTPUT``, ``# NBVAL_SKIP`` and their tags). The ``glue`` outputs are split off both cells by
MyST-NB's own function and compared key by key (a build that executed the notebooks itself, such as a plain
``jupyter-book build .`` in ``_build/jupyter_execute``, keeps them in ``NAME.glue.json``: read too, with
``PMDYN_EXECUTED_DIR`` pointing there). `make nbval` still runs nbval itself, and `make nbval-portable`
re-executes every chapter under nbval on another floating-point path.

    make book && .venv/bin/python -m pytest tests/test_executed_outputs.py -m executed
"""

from __future__ import annotations

import copy
import difflib
import json
import os
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import nbformat
import pytest
from myst_nb.ext.glue import extract_glue_data_cell
from nbval import plugin as nbval_plugin

TOP = Path(__file__).resolve().parents[1]
BOOK = TOP / "book"
EXECUTED = Path(os.environ.get("PMDYN_EXECUTED_DIR", TOP / "_build" / "executed" / "book")).resolve()
SANITIZE = TOP / "tests" / "nbval_sanitize.cfg"

pytestmark = pytest.mark.executed

# nbval 0.11's IPyNbFile.skip_compare without --nbdime (checked below against nbval itself)
SKIP_COMPARE = ("metadata", "traceback", "prompt_number", "output_type", "name", "execution_count",
                "application/vnd.jupyter.widget-view+json", "image/png", "image/jpeg")


class _Cell:
    """The part of nbval's IPyNbCell that ``compare_outputs`` uses: the skipped keys, the sanitizers, the report."""

    sanitize = nbval_plugin.IPyNbCell.sanitize

    def __init__(self, patterns):
        self.parent = SimpleNamespace(skip_compare=SKIP_COMPARE, sanitize_patterns=patterns)
        self.colors = nbval_plugin.nocolors
        self.comparison_traceback = []

    def format_output_compare(self, key, left, right):
        diff = difflib.unified_diff(str(left).splitlines(), str(right).splitlines(), "stored", "executed",
                                    lineterm="", n=1)
        self.comparison_traceback.append(f"mismatch {key!r}:\n" + "\n".join(diff))

    def compare(self, test, ref) -> bool:
        return nbval_plugin.IPyNbCell.compare_outputs(self, test, ref)


def _options(cell) -> dict:
    """nbval's per-cell options: tags first, comment markers override (IPyNbFile.collect)."""
    options = defaultdict(bool, nbval_plugin.find_metadata_tags(cell.metadata))
    options.update(dict(nbval_plugin.find_comment_markers(cell.source)))
    options.setdefault("check", True)
    return options


def _patterns():
    # nbval keeps them in a dict in file order (IPyNbFile.setup_sanitize_files)
    return dict(nbval_plugin.get_sanitize_patterns(SANITIZE.read_text(encoding="utf-8")))


NOTEBOOKS = sorted(p.stem for p in BOOK.glob("*.ipynb"))


def test_skip_list_is_nbvals():
    """SKIP_COMPARE is what nbval itself skips; a new nbval that changed it would make this check drift."""
    import inspect

    source = inspect.getsource(nbval_plugin.IPyNbFile.__init__)
    for key in SKIP_COMPARE:
        assert repr(key) in source, key


def test_a_changed_output_is_caught():
    """The comparison fails on a changed number and passes on a sanitized duration (it can fail)."""
    cell = _Cell(_patterns())
    ref = [nbformat.from_dict({"output_type": "stream", "name": "stdout", "text": "residual < 1e-12 ✓ in 3.1 ms\n"})]
    same = [nbformat.from_dict({"output_type": "stream", "name": "stdout", "text": "residual < 1e-12 ✓ in 9.7 ms\n"})]
    other = [nbformat.from_dict({"output_type": "stream", "name": "stdout", "text": "residual 3e-16 in 3.1 ms\n"})]
    assert cell.compare(same, ref)
    assert not cell.compare(other, ref)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_executed_outputs_match_stored(name):
    executed_path = EXECUTED / f"{name}.ipynb"
    if not executed_path.is_file():
        pytest.fail(f"{executed_path} does not exist: build the book first (`make book`)", pytrace=False)
    stored = nbformat.read(BOOK / f"{name}.ipynb", as_version=4)
    executed = nbformat.read(executed_path, as_version=4)
    stored_code = [c for c in stored.cells if c.cell_type == "code"]
    executed_code = [c for c in executed.cells if c.cell_type == "code"]
    assert [c.source for c in stored_code] == [c.source for c in executed_code], \
        f"{executed_path} was executed from another version of {name}.ipynb: rebuild the book"
    glue_path = executed_path.with_suffix(".glue.json")
    executed_glue = json.loads(glue_path.read_text(encoding="utf-8")) if glue_path.is_file() else {}
    patterns = _patterns()
    failures = []
    for number, (ref, test) in enumerate(zip(stored_code, executed_code)):
        options = _options(ref)
        if options["skip"] or not options["check"] or ref.execution_count is None:
            if ref.execution_count is None and ref.outputs:
                failures.append(f"Cell {number}: unrun reference cell has outputs")
            continue
        ref, test = copy.deepcopy(ref), copy.deepcopy(test)
        stored_glue = extract_glue_data_cell(ref)          # as the build does to the executed cell
        executed_glue.update((key, output) for key, output in extract_glue_data_cell(test))
        cell = _Cell(patterns)
        if not cell.compare(nbval_plugin.coalesce_streams(list(test.outputs)),
                            nbval_plugin.coalesce_streams(list(ref.outputs))):
            failures.append(f"Cell {number}: outputs differ\n" + "\n".join(cell.comparison_traceback))
        for key, output in stored_glue:
            cell = _Cell(patterns)
            if key not in executed_glue:
                failures.append(f"Cell {number}: glue {key!r} is stored but the build did not produce it")
            elif not cell.compare([nbformat.from_dict(executed_glue[key])], [output]):
                failures.append(f"Cell {number}: glue {key!r} differs\n" + "\n".join(cell.comparison_traceback))
    assert not failures, f"{name}.ipynb: {len(failures)} cell(s) differ from the stored outputs\n\n" + \
        "\n\n".join(failures)
