"""The book's report extension (book/_ext/pmdyn_report.py): each figure saved in a build gets a link to its data
(CSV) under its cell, and each notebook page ends with its run time on this machine and how to rerun it.

A small Sphinx project with one notebook is built (and the notebook executed) in a temporary folder."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import nbformat
import pytest

TOP = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TOP / "book" / "_ext"))

import pmdyn_report  # noqa: E402

from pmdyn import plotting  # noqa: E402


def test_the_log_variable_is_the_one_save_figure_reads():
    assert pmdyn_report.FIGURE_LOG_ENV == plotting.FIGURE_LOG_ENV


@pytest.mark.parametrize("seconds, text", [(0.84, "0.8 s"), (9.94, "9.9 s"), (12.4, "12 s"), (59.4, "59 s"),
                                           (59.6, "1 min 0 s"), (125.2, "2 min 5 s")])
def test_duration(seconds, text):
    assert pmdyn_report.duration(seconds) == text


def test_machine_names_processor_and_cores():
    assert re.fullmatch(r".+, \d+ cores?", pmdyn_report.machine())


def test_read_log_keeps_each_names_last_cell(tmp_path):
    log = tmp_path / "x.jsonl"
    entries = [{"name": "a", "execution_count": 3}, {"name": "b", "execution_count": 3},
               {"name": "a", "execution_count": 5}]
    log.write_text("\n".join(json.dumps(e) for e in entries) + "\n")
    assert pmdyn_report.read_log(log) == {3: ["b"], 5: ["a"]}
    assert pmdyn_report.read_log(tmp_path / "missing.jsonl") == {}


FIGURE_CELL = """\
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from pmdyn.plotting import save_figure
fig, ax = plt.subplots()
ax.plot([0.0, 1.0], [1.0, 2.0], label="height")
ax.set_xlabel("t (s)")
save_figure(fig, "fig-t-1-test")
plt.close(fig)
"""


def _project(tmp_path, execution):
    src = tmp_path / "src"
    (src / "figures").mkdir(parents=True)
    (src / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(TOP / 'book' / '_ext')!r})\n"
        "extensions = ['myst_nb', 'pmdyn_report']\n"
        f"nb_execution_mode = {execution!r}\nnb_execution_raise_on_error = True\n"
        "exclude_patterns = ['_build', 'figures']\n", encoding="utf-8")
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [nbformat.v4.new_markdown_cell("# A page"), nbformat.v4.new_code_cell("x = 1"),
                nbformat.v4.new_code_cell(FIGURE_CELL), nbformat.v4.new_code_cell("print(x)")]
    nbformat.write(nb, src / "index.ipynb")
    return src


def _build(src, monkeypatch):
    from sphinx.application import Sphinx
    from sphinx.util.docutils import docutils_namespace

    monkeypatch.setenv("PMDYN_FIGURES_DIR", str(src / "figures"))   # the kernel inherits it
    monkeypatch.delenv(plotting.FIGURE_LOG_ENV, raising=False)
    out = src / "_build" / "html"
    with docutils_namespace():   # each build registers its nodes afresh, as sphinx-build does per process
        app = Sphinx(str(src), str(src), str(out), str(src / "_build" / ".doctrees"), "html",
                     status=None, warning=None, warningiserror=True, freshenv=True)
        app.build()
    assert app.statuscode == 0
    return out


def _text(html):
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", "", html))


def test_an_executed_page_links_its_figure_data_and_states_its_run_time(tmp_path, monkeypatch):
    src = _project(tmp_path, "force")
    out = _build(src, monkeypatch)
    html = (out / "index.html").read_text(encoding="utf-8")
    assert (src / "figures" / "fig-t-1-test.csv").is_file()
    links = re.findall(r'href="(_downloads/[^"]+/fig-t-1-test\.csv)"', html)
    assert len(links) == 1 and (out / links[0]).is_file()
    # the link is under the cell that saved the figure, before the next cell's output
    cells = html.split('class="cell docutils container"')
    assert ["fig-t-1-test.csv" in c for c in cells[1:]] == [False, True, False]
    assert (out / links[0]).read_text().splitlines()[:2] == ["height: t (s),height: y", "0.0,1.0"]
    assert plotting.FIGURE_LOG_ENV not in os.environ     # set only while the page was read
    runtime = _text(re.search(r'<p class="pmdyn-runtime">(.*?)</p>', html, re.DOTALL).group(1))
    assert re.search(r"ran in [\d.]+ s on .+, \d+ cores?( \(\d+ notebooks running at a time\))? when this book was built", runtime)
    assert "make chapter NB=index.ipynb" in runtime


def test_a_page_of_stored_outputs_says_so_and_links_no_data(tmp_path, monkeypatch):
    src = _project(tmp_path, "off")
    out = _build(src, monkeypatch)
    html = (out / "index.html").read_text(encoding="utf-8")
    assert "fig-t-1-test.csv" not in html
    runtime = _text(re.search(r'<p class="pmdyn-runtime">(.*?)</p>', html, re.DOTALL).group(1))
    assert "shows the results stored with its notebook" in runtime and "make chapter NB=index.ipynb" in runtime
