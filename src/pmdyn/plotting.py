"""Figures of the book: one style, saved reproducibly to ``figures/`` under their thesis number, with their data.

``save_figure(fig, "fig-5-1-ecs-task-checks")`` writes ``figures/fig-5-1-ecs-task-checks.svg`` (no date,
fixed hash salt, so two builds of one commit write identical files) and, beside it, the plotted data as
``figures/fig-5-1-ecs-task-checks.csv`` (:func:`write_figure_data`), and returns the SVG's path. The book
links each figure to its CSV (book/_ext/pmdyn_report.py), so a reader can replot or check any curve.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import matplotlib as mpl
import numpy as np

from .files import write_atomic, write_table

STYLE = {"figure.dpi": 110, "savefig.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "font.size": 10,
         "axes.spines.top": False, "axes.spines.right": False, "svg.hashsalt": "pmdyn", "svg.fonttype": "path"}

#: Set by the book's build while it executes a notebook: the file to which each saved figure appends its name and
#: the execution count of the cell that saved it, so that the page can put the data link beside that cell's figure.
FIGURE_LOG_ENV = "PMDYN_FIGURE_LOG"


def figures_dir() -> Path:
    """``$PMDYN_FIGURES_DIR``, else the repository's ``figures/`` (found from the working directory)."""
    env = os.environ.get("PMDYN_FIGURES_DIR")
    if env:
        d = Path(env)
    else:
        here = Path.cwd().resolve()
        d = next((p / "figures" for p in (here, *here.parents) if (p / "_toc.yml").is_file()), here / "figures")
    d.mkdir(parents=True, exist_ok=True)
    return d


def use_style():
    mpl.rcParams.update(STYLE)


def save_figure(fig, name) -> Path:
    """Save ``fig`` as ``figures/<name>.svg`` without volatile metadata, and its data as ``figures/<name>.csv``."""
    path = figures_dir() / f"{name}.svg"
    fig.savefig(path, format="svg", metadata={"Date": None, "Creator": None}, bbox_inches="tight")
    write_figure_data(fig, path.with_suffix(".csv"))
    _log(name)
    return path


def _log(name) -> None:
    log = os.environ.get(FIGURE_LOG_ENV)
    if not log:
        return
    try:
        from IPython import get_ipython
    except ImportError:
        return
    shell = get_ipython()
    if shell is None:
        return
    # IPython counts the running cell before running it, so its number (In [n], what the executed notebook
    # stores) is one less, as in ipykernel's execute_reply
    count = int(shell.execution_count) - 1
    with open(log, "a", encoding="utf-8") as fh:
        fh.write(json.dumps({"name": str(name), "execution_count": count}) + "\n")


_COMMAND = re.compile(r"\\(mathrm|mathbf|boldsymbol|mathit|text|operatorname)\s*")


def plain(text) -> str:
    """A label as plain text for a column name: mathtext's ``$``, ``\\`` and braces removed, spaces collapsed.

    >>> plain(r"$\\dot\\theta_1$ (rad/s)")
    'dot theta_1 (rad/s)'
    >>> plain(r"$\\mathrm{det}\\,J$")
    'det J'
    """
    text = _COMMAND.sub("", str(text)).replace("$", "")
    text = re.sub(r"\\[,;:! ]", " ", text)                 # mathtext's spaces
    text = re.sub(r"\\([A-Za-z]+)\s*", _word, text)        # \dot\theta_1 -> dot theta_1, \pi/3 -> pi/3
    text = text.replace("\\", "").replace("{", "").replace("}", "")
    return re.sub(r"\s+", " ", text).strip()


def _word(match) -> str:
    """A TeX command as its name, spaced from a letter or command on either side."""
    text, start, end = match.string, match.start(), match.end()
    before = " " if start > 0 and text[start - 1].isalnum() else ""
    after = " " if end < len(text) and (text[end].isalpha() or text[end] in "\\{") else ""
    return before + match.group(1) + after


def figure_columns(fig) -> list[tuple[str, np.ndarray]]:
    """The data drawn in ``fig`` as named columns, panel by panel: for every line its x and y (and z in a 3D
    panel), for every scatter its points, for every bar its position and height, for every image its pixels
    (row, column, value). A column is named ``<panel>: <series>: <axis label>``: the panel by its title (or
    its letter, a, b, ... in drawing order), the series by its legend label (or ``line k``), the axis by its
    label with its unit as the figure shows it."""
    columns: list[tuple[str, np.ndarray]] = []
    axes = [ax for ax in fig.get_axes() if ax.get_label() != "<colorbar>"]
    for k, ax in enumerate(axes):
        panel = plain(ax.get_title()) or (chr(ord("a") + k) if len(axes) > 1 else "")
        labels = [_label(ax, "x") or "x", _label(ax, "y") or "y"]
        zlabel = getattr(ax, "get_zlabel", None)
        if zlabel is not None:
            labels.append(plain(zlabel()) or "z")

        def add(series, values):
            for axis, column in zip(labels, values):
                parts = [p for p in (panel, series, axis) if p]
                columns.append((": ".join(parts), np.asarray(column, dtype=float).ravel()))

        def series_name(artist, kind, j):
            label = artist.get_label()
            return plain(label) if label and not label.startswith("_") else f"{kind} {j + 1}"

        for j, line in enumerate(ax.lines):
            data = line.get_data_3d() if hasattr(line, "get_data_3d") else line.get_data()
            add(series_name(line, "line", j), [_numeric(d) for d in data])
        points = [c for c in ax.collections if type(c).__name__ in ("PathCollection", "Path3DCollection")]
        for j, coll in enumerate(points):
            xyz = getattr(coll, "_offsets3d", None)  # a 3D scatter keeps its data coordinates only there
            values = list(xyz) if xyz is not None else list(np.asarray(coll.get_offsets()).T)
            add(series_name(coll, "points", j), values)
        for j, bars in enumerate(ax.containers):
            rects = [p for p in bars if hasattr(p, "get_height")]
            if rects:
                add(series_name(bars, "bars", j), [[r.get_x() + r.get_width() / 2 for r in rects],
                                                    [r.get_height() for r in rects]])
        for j, image in enumerate(ax.images):
            a = np.asarray(image.get_array(), dtype=float)
            if a.ndim == 2:
                rows, cols = np.indices(a.shape)
                name = series_name(image, "image", j)
                for axis, column in (("row", rows), ("column", cols), ("value", a)):
                    columns.append((": ".join(p for p in (panel, name, axis) if p), column.ravel()))
    return _unique(columns)


def _label(ax, axis) -> str:
    """The axis label of ``ax``, else that of an axes sharing the axis (a grid labels only its outer panels)."""
    own = plain(getattr(ax, f"get_{axis}label")())
    if own:
        return own
    group = getattr(ax, f"get_shared_{axis}_axes")()
    for other in group.get_siblings(ax):
        text = plain(getattr(other, f"get_{axis}label")())
        if text:
            return text
    return ""


def _numeric(values) -> np.ndarray:
    """Masked points (gaps in a line) as nan."""
    return np.ma.filled(np.ma.asarray(values, dtype=float), np.nan)


def _unique(columns):
    seen: dict[str, int] = {}
    out = []
    for name, values in columns:
        seen[name] = seen.get(name, 0) + 1
        out.append((name if seen[name] == 1 else f"{name} ({seen[name]})", values))
    return out


def write_figure_data(fig, path) -> Path:
    """Write the data drawn in ``fig`` (:func:`figure_columns`) as one plain CSV table (UTF-8) at ``path``: one column
    per drawn coordinate, a series shorter than the longest padded with ``nan``; written atomically. Returns
    ``path``."""
    columns = figure_columns(fig)
    header = [name for name, _ in columns]
    length = max((len(values) for _, values in columns), default=0)
    table = np.full((length, len(columns)), np.nan)
    for j, (_, values) in enumerate(columns):
        table[: len(values), j] = values
    write_atomic(path, lambda fh: write_table(fh, header, table), newline="", encoding="utf-8")
    return Path(path)
