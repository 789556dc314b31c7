"""The reproduction ledger: every figure, table and headline claim of the thesis with a computed verdict.

The book's chapters glue their results (myst-nb ``glue``) into their stored outputs, and nbval guarantees that
the stored outputs equal a fresh execution. The ledger reads those glued values from the committed notebooks,
sets them beside the thesis's values (``pmdyn/data/ledger.toml``, one entry per row, each with its place in the
thesis) and renders one table row per item: the thesis's value, ours, the difference, the verdict and a link to
where the book shows it.

A verdict is one of

* ``reproduced`` -- the book gets what the thesis got (within the row's tolerance when both are numbers);
* ``differs`` -- the book gets something else, and the row says why (``because``);
* ``cannot`` -- the item cannot be reproduced, and the row says why (``because``).

When a row compares numbers (``value``, ``thesis_value`` and ``compare`` set), the verdict is *computed*: a row
declared ``reproduced`` whose numbers disagree, or declared ``differs`` whose numbers agree, raises
:class:`LedgerError`, and so does a row without a verdict, a ``differs``/``cannot`` row without a reason, a glued key
that a notebook does not hold, and a thesis figure or table that has no row. The book build executes the ledger
page, so any of these fails the build.

Comparisons (``compare``)

* ``"diff"``  -- ``|ours - thesis| <= tol`` (``tol`` in the row's unit);
* ``"ratio"`` -- ``1/tol <= ours/thesis <= tol`` (``tol`` a factor > 1);
* ``"order"`` -- ``|log10(ours/thesis)| <= tol`` (``tol`` in decades).

Examples
--------
>>> rows = [Row(id="Fig. 9.9", kind="figure", item="x", thesis="1.0 s", thesis_value=1.0,
...             ours="{ch:t} s", value="ch:t", compare="diff", tol=0.1, verdict="reproduced",
...             link="sec-x", where="Ch. 9")]
>>> [r.status for r in evaluate(rows, {"ch": {"t": "1.02"}})]
['reproduced']
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from importlib.resources import files
from pathlib import Path

VERDICTS = ("reproduced", "differs", "cannot")
COMPARES = ("diff", "ratio", "order")

#: Every figure and table of the thesis (its list of figures and tables): each needs a ledger row.
THESIS_FIGURES = tuple(
    ["Fig. 1.1", "Fig. 3.1", "Fig. 3.2"]
    + [f"Fig. 4.{k}" for k in range(1, 7)]
    + ["Fig. 5.1", "Fig. 5.2"]
    + [f"Fig. 6.{k}" for k in range(1, 9)]
    + [f"Fig. 7.{k}" for k in range(1, 9)]
    + ["Fig. C.1"]
)
THESIS_TABLES = ("Table 1.1", "Table 4.1", "Table 4.2", "Table 5.1", "Table 6.1", "Table 6.2", "Table 6.3",
                 "Table A.1", "Table A.2", "Table B.1", "Table B.2")

_REF = re.compile(r"\{([0-9a-z]+):([A-Za-z0-9_]+)\}")
_NUMBER = re.compile(r"[-−]?\d[\d,]*(?:\.\d+)?(?:[eE][-+−]?\d+)?")


class LedgerError(ValueError):
    """A ledger row without a verdict, with a verdict its numbers contradict, or with a missing glued value."""


@dataclasses.dataclass(frozen=True)
class Row:
    """One thesis item. ``ours`` and ``because`` are texts with ``{notebook:key}`` references to glued values."""

    id: str
    kind: str                      # "figure", "table" or "claim"
    item: str                      # what it is, in a few words
    thesis: str                    # the thesis's value or statement, as text
    ours: str                      # our value, a template with {notebook:key} references
    verdict: str                   # one of VERDICTS
    link: str                      # a label of the book ("ch4-free-fall") or "doc:<page>"
    where: str                     # the link's text
    source: str = ""               # where the thesis says it (section)
    thesis_value: float | None = None
    value: str | None = None       # "notebook:key" whose number is compared
    compare: str | None = None     # one of COMPARES
    tol: float | None = None
    unit: str = ""
    because: str = ""              # the reason of a "differs" or "cannot", or a note to a "reproduced"
    timing: bool = False           # the row shows a wall-clock time (changes from run to run)


@dataclasses.dataclass(frozen=True)
class Result:
    """A row with its glued values filled in, its difference and its computed status."""

    row: Row
    ours: str
    difference: str
    status: str
    because: str = ""

    @property
    def verdict(self) -> str:
        """The verdict column: the status and, for a difference or an impossibility, its reason."""
        mark = {"reproduced": "✓ reproduced", "differs": "≠ differs", "cannot": "– cannot be reproduced"}[self.status]
        return f"{mark}: {self.because}" if self.because else mark


def number(text: str) -> float | None:
    """The number a glued text states: ``"2.7e-07"`` -> 2.7e-7, ``"454,305"`` -> 454305.0.

    A verdict text (``"< 1e-12 ✓"``) states a bound, not a number, and gives None; so does a text without a number.
    """
    text = text.strip()
    if text.startswith("<") or text.startswith("≤"):
        return None
    m = _NUMBER.search(text)
    if m is None:
        return None
    return float(m.group(0).replace(",", "").replace("−", "-"))


def glued(notebook: str | Path) -> dict[str, str]:
    """The values a committed notebook glues, by name, as the text the book prints."""
    nb = json.loads(Path(notebook).read_text(encoding="utf-8"))
    values: dict[str, str] = {}
    for cell in nb["cells"]:
        for out in cell.get("outputs", []):
            meta = out.get("metadata", {}).get("scrapbook")
            if not meta:
                continue
            data = out.get("data", {})
            prefix = meta.get("mime_prefix", "application/papermill.record/")
            for mime in ("text/markdown", "text/plain"):
                text = data.get(prefix + mime)
                if text is not None:
                    values[meta["name"]] = "".join(text) if isinstance(text, list) else text
                    break
    return values


def notebooks(book: str | Path) -> dict[str, dict[str, str]]:
    """The glued values of every notebook in ``book``, keyed by the file name's first part ("04", "06b", "b")."""
    return {p.name.split("-")[0]: glued(p) for p in sorted(Path(book).glob("*.ipynb"))}


def load(path: str | Path | None = None) -> list[Row]:
    """The ledger's rows from a TOML file (default: the package's ``data/ledger.toml``)."""
    text = (Path(path).read_text(encoding="utf-8") if path is not None
            else files("pmdyn.data").joinpath("ledger.toml").read_text(encoding="utf-8"))
    return load_rows(tomllib.loads(text)["row"])


def load_rows(entries: list[dict]) -> list[Row]:
    """Rows from their table entries; raise :class:`LedgerError` for a missing field or verdict."""
    fields = {f.name for f in dataclasses.fields(Row)}
    rows = []
    for entry in entries:
        unknown = set(entry) - fields
        if unknown:
            raise LedgerError(f"ledger row {entry.get('id', '?')!r}: unknown fields {sorted(unknown)}")
        missing = [k for k in ("id", "kind", "item", "thesis", "ours", "link", "where") if not entry.get(k)]
        if missing:
            raise LedgerError(f"ledger row {entry.get('id', '?')!r}: missing {missing}")
        if not entry.get("verdict"):
            raise LedgerError(f"ledger row {entry['id']!r} has no verdict")
        rows.append(Row(**entry))
    return rows


def _lookup(ref: str, values: dict[str, dict[str, str]], row: Row) -> str:
    nb, _, key = ref.partition(":")
    if nb not in values:
        raise LedgerError(f"ledger row {row.id!r}: no notebook {nb!r} (have {sorted(values)})")
    if key not in values[nb]:
        raise LedgerError(f"ledger row {row.id!r}: notebook {nb!r} glues no {key!r}")
    return values[nb][key]


def _difference(row: Row, ours: float) -> tuple[str, bool]:
    """The difference text and whether it is within the row's tolerance."""
    thesis = float(row.thesis_value)
    unit = f" {row.unit}" if row.unit else ""
    if row.compare == "diff":
        d = ours - thesis
        text = f"{d:+.3g}{unit}".replace("+0 ", "0 ") if d != 0 else f"0{unit}"
        return text, abs(d) <= row.tol * (1 + 1e-12)
    if ours <= 0 or thesis <= 0:
        raise LedgerError(f"ledger row {row.id!r}: a {row.compare} comparison needs positive values")
    ratio = ours / thesis
    if row.compare == "ratio":
        return f"×{ratio:.3g}", 1 / row.tol <= ratio <= row.tol
    decades = math.log10(ratio)
    return f"×{ratio:.2g} ({decades:+.1f} decades)", abs(decades) <= row.tol


def evaluate(rows: list[Row], values: dict[str, dict[str, str]], *, complete: bool = False) -> list[Result]:
    """Fill in every row's glued values and compute its status; raise :class:`LedgerError` on any gap.

    ``complete=True`` also requires a row for every thesis figure and table.
    """
    results = []
    ids = [r.id for r in rows]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise LedgerError(f"ledger rows appear twice: {duplicates}")
    for row in rows:
        if row.verdict not in VERDICTS:
            raise LedgerError(f"ledger row {row.id!r}: verdict {row.verdict!r} is not one of {VERDICTS}")
        if row.verdict != "reproduced" and not row.because.strip():
            raise LedgerError(f"ledger row {row.id!r}: a {row.verdict!r} verdict must say why (because)")
        ours, because = (_REF.sub(lambda m: _lookup(f"{m.group(1)}:{m.group(2)}", values, row), text)
                         for text in (row.ours, row.because))
        status, difference = row.verdict, "—"
        if row.compare is not None:
            if row.compare not in COMPARES:
                raise LedgerError(f"ledger row {row.id!r}: compare {row.compare!r} is not one of {COMPARES}")
            if row.verdict == "cannot":
                raise LedgerError(f"ledger row {row.id!r}: a row that compares numbers cannot be 'cannot'")
            if row.value is None or row.thesis_value is None or row.tol is None:
                raise LedgerError(f"ledger row {row.id!r}: a comparison needs value, thesis_value and tol")
            x = number(_lookup(row.value, values, row))
            if x is None:
                raise LedgerError(f"ledger row {row.id!r}: {row.value} holds no number")
            difference, agree = _difference(row, x)
            status = "reproduced" if agree else "differs"
            if status != row.verdict:
                raise LedgerError(
                    f"ledger row {row.id!r} says {row.verdict!r}, but ours ({x:g}) against the thesis's "
                    f"({row.thesis_value:g}) gives {difference}, {'within' if agree else 'outside'} the tolerance "
                    f"{row.tol:g}: the verdict must be reviewed")
        results.append(Result(row=row, ours=ours, difference=difference, status=status, because=because))
    if complete:
        missing = [i for i in THESIS_FIGURES + THESIS_TABLES if i not in ids]
        if missing:
            raise LedgerError(f"thesis items without a ledger row: {missing}")
    return results


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _link(row: Row) -> str:
    if row.link.startswith("doc:"):
        return f"{{doc}}`{row.where} <{row.link[4:]}>`"
    return f"{{ref}}`{row.where} <{row.link}>`"


def table(results: list[Result]) -> str:
    """The ledger as a MyST table: item, thesis, ours, difference, verdict, where (render with myst format)."""
    lines = ["| item | thesis | ours | difference | verdict | shown in |", "|---|---|---|---|---|---|"]
    for r in results:
        item = f"**{r.row.id}** {r.row.item}"
        lines.append("| " + " | ".join(_cell(t) for t in (item, r.row.thesis, r.ours, r.difference, r.verdict,
                                                          _link(r.row))) + " |")
    return "\n".join(lines)


def tally(results: list[Result]) -> dict[str, int]:
    """How many rows have each status."""
    return {v: sum(r.status == v for r in results) for v in VERDICTS}
