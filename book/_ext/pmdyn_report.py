"""Sphinx helpers that make the book a report a reader can take away.

* **Each figure's data.** While the build executes a notebook it sets ``PMDYN_FIGURE_LOG`` (read by
  :func:`pmdyn.plotting.save_figure`): every figure the notebook saves appends its name and the execution count of
  the cell that saved it. After the page is parsed, :class:`FigureData` puts a "data (CSV)" download link
  under that cell's output, to ``figures/<name>.csv`` (written by ``save_figure`` beside the SVG); Sphinx copies
  the file into the built book. `make book` executes the notebooks before the build (tools/execute.py), each
  with its own log, which the page then reads (``PMDYN_EXECUTED_FIGURES`` names their folder). A page rendered
  from stored outputs (not executed in this build) gets no links: its CSV files may be older than its outputs.
* **Each chapter's run time.** :class:`RunTime` ends every notebook page with one line: how long its code ran in
  this build (MyST-NB's execution data), on which processor and how many cores, and how to rerun it
  (``make chapter NB=book/...``). It is page chrome, not a cell output, so no output comparison sees it.

Both are transforms of the parsed page, so the HTML, single-page HTML and PDF builds show the same lines.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

from docutils import nodes
from sphinx import addnodes
from sphinx.transforms import SphinxTransform

FIGURE_LOG_ENV = "PMDYN_FIGURE_LOG"   # the name pmdyn.plotting reads (the book's extension imports no pmdyn)
FIGURES = "figures"                   # save_figure's folder, relative to the book's source folder
EXECUTED_ENV = "PMDYN_EXECUTED_FIGURES"  # the folder of tools/execute.py's figure logs (set by `make book`)


def sharing() -> str:
    """How many notebooks the build executed at a time, if more than one (``PMDYN_EXECUTE_JOBS``, set by
    `make book` for tools/execute.py's workers): a page's time then includes waiting for the cores it shared."""
    try:
        jobs = int(os.environ.get("PMDYN_EXECUTE_JOBS", "1"))
    except ValueError:
        jobs = 1
    return f" ({jobs} notebooks running at a time)" if jobs > 1 else ""


def machine() -> str:
    """The processor's model name and the number of cores, e.g. ``"AMD EPYC, 2 cores"``."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model", "Hardware") and value.strip():
                model = value.strip()
                break
    except OSError:
        pass
    model = model or platform.processor() or platform.machine() or "unknown processor"
    cores = os.cpu_count() or 1
    return f"{model}, {cores} core{'s' if cores != 1 else ''}"


def duration(seconds: float) -> str:
    """A run time as a reader reads it: ``"0.8 s"``, ``"12 s"``, ``"2 min 5 s"``."""
    if seconds < 9.95:
        return f"{seconds:.1f} s"
    if seconds < 59.5:
        return f"{seconds:.0f} s"
    minutes, rest = divmod(round(seconds), 60)
    return f"{minutes} min {rest} s"


def figure_log(app, docname: str) -> Path:
    return Path(app.doctreedir) / "pmdyn-figures" / f"{docname}.jsonl"


def read_log(path: Path) -> dict[int, list[str]]:
    """Execution count -> the figure names that cell saved, in order (a name saved twice keeps its last cell)."""
    cells: dict[int, list[str]] = {}
    last: dict[str, int] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                entry = json.loads(line)
                last[entry["name"]] = int(entry["execution_count"])
    for name, count in last.items():
        cells.setdefault(count, []).append(name)
    return cells


def _start_log(app, docname, source) -> None:
    """Before a page is read (and its notebook executed): a fresh, empty log for it, named in the environment
    that the notebook's kernel inherits."""
    if Path(app.env.doc2path(docname)).suffix != ".ipynb":
        return
    path = figure_log(app, docname)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    # executed before the build (tools/execute.py, `make book`): the log of that execution, which the page's
    # cached outputs come from
    ahead = os.environ.get(EXECUTED_ENV)
    if ahead and app.config.nb_execution_mode == "cache":
        done = Path(ahead) / f"{docname}.figures.jsonl"
        if done.is_file():
            path.write_bytes(done.read_bytes())
            return
    os.environ[FIGURE_LOG_ENV] = str(path)


def _end_log(app, doctree) -> None:
    """After the page is read: no later kernel of this process (another page, another build) writes to its log."""
    os.environ.pop(FIGURE_LOG_ENV, None)


def _is_code_cell(node) -> bool:
    return isinstance(node, nodes.container) and node.get("nb_element") == "cell_code"


class FigureData(SphinxTransform):
    """A "data (CSV)" link under the output of every cell that saved a figure in this build."""

    default_priority = 870  # before DoctreeReadEvent (880), whose collectors register the CSV as a download

    def apply(self, **kwargs) -> None:
        docname = self.env.docname
        cells = read_log(figure_log(self.app, docname))
        if not cells:
            return
        figures = Path(self.env.srcdir) / FIGURES
        for cell in self.document.findall(_is_code_cell):
            names = [n for n in cells.get(cell.get("exec_count"), []) if (figures / f"{n}.csv").is_file()]
            if names:
                cell += self.links(names)

    def links(self, names) -> nodes.paragraph:
        para = nodes.paragraph(classes=["pmdyn-figure-data"])
        para += nodes.Text("Data of this figure: " if len(names) == 1 else "Data of these figures: ")
        for k, name in enumerate(names):
            if k:
                para += nodes.Text(", ")
            ref = addnodes.download_reference("", "", refdoc=self.env.docname, refexplicit=True,
                                              reftarget=f"/{FIGURES}/{name}.csv")
            ref += nodes.literal("", f"{name}.csv")
            para += ref
        para += nodes.Text(" (CSV: one column per plotted coordinate, named by panel, curve and axis with its unit).")
        return para


class RunTime(SphinxTransform):
    """The last line of every notebook page: its run time in this build, the machine, and how to rerun it."""

    default_priority = 871

    def apply(self, **kwargs) -> None:
        docname = self.env.docname
        source = Path(self.env.doc2path(docname))
        if source.suffix != ".ipynb" or not self.document.children:
            return
        try:
            from myst_nb.sphinx_ import NbMetadataCollector
            data = NbMetadataCollector.get_exec_data(self.env, docname) or {}
        except ImportError:
            data = {}
        rel = source.relative_to(self.env.srcdir).as_posix()
        para = nodes.paragraph(classes=["pmdyn-runtime"])
        if data.get("succeeded") and data.get("runtime") is not None:
            para += nodes.Text(f"The code of this page ran in {duration(float(data['runtime']))} "
                               f"on {machine()}{sharing()} when this book was built. To run it again: ")
        else:
            para += nodes.Text("This page shows the results stored with its notebook. To run its code: ")
        para += nodes.literal("", f"make chapter NB={rel}")
        para += nodes.Text(".")
        section = next(iter(self.document.findall(nodes.section)), None)
        (section if section is not None else self.document).append(para)


def setup(app):
    app.connect("source-read", _start_log)
    app.connect("doctree-read", _end_log)
    app.add_transform(FigureData)
    app.add_transform(RunTime)
    return {"parallel_read_safe": False, "parallel_write_safe": True, "version": "1"}
