"""The reproduction ledger: every figure, table and headline claim of the thesis with a verdict.

The book's chapters glue their results (myst-nb ``glue``) into their stored outputs, and nbval guarantees that
the stored outputs equal a fresh execution. The ledger reads those glued values from the committed notebooks,
sets them beside the thesis's values (``pmdyn/data/ledger.toml``, one entry per row, each with its place in the
thesis) and renders one entry per item: the item and its verdict first, then the thesis's value, ours, the
comparison with its tolerance and the reason for that tolerance, and a link to where the book shows it.

A verdict is one of

* ``reproduced`` -- *measured*: a computed value agrees with the thesis's value within the row's stated tolerance
  (the row must set ``value``, ``thesis_value``, ``compare``, ``tol`` and ``tol_why``);
* ``differs`` -- the book gets something else, and the row says why (``because``); *measured* when the row compares
  numbers, *judged* otherwise;
* ``agrees in kind`` -- *judged*: the book's result agrees with what the thesis says, but the thesis gives no number
  to compare with (or the comparison is of a statement, not of a value); the row says what was judged (``because``);
* ``no thesis value`` -- the book ran the experiment and shows its result, but the thesis states no value and its
  figure is not available, so there is nothing to compare with;
* ``cannot`` -- the book has nothing to compare: the experiment needs software or data the book does not have.

When a row compares numbers (``value``, ``thesis_value``, ``compare`` and ``tol`` set), the verdict is *computed*:
a row declared ``reproduced`` whose numbers disagree, or declared ``differs`` whose numbers agree, raises
:class:`LedgerError`. So does a ``reproduced`` row that compares nothing or does not say why its tolerance is what it
is, a row without a verdict, a verdict other than ``reproduced`` without a reason, a judged or ``cannot`` row that
sets a comparison, a ``cannot`` row that shows a glued value (then the book has something to compare), a glued key
that a notebook does not hold, and a thesis figure or table that has no row.

A row that compares wall-clock times (``timing = true``) must also name the smallest and the largest value over the
repeated runs the chapter measures (``lo`` and ``hi``): the verdict must be the same at both ends of that spread, or
the ledger raises (the tolerance is then narrower than the run-to-run spread and cannot justify a verdict). Only
when that spread is wider than ``max_spread`` (a factor, default 2: the machine was too busy to measure) does the row
keep its stated verdict, marked *unconfirmed in this run* on the page and counted apart (``tally()["unconfirmed"]``).

Comparisons (``compare``)

* ``"diff"``  -- ``|ours - thesis| <= tol`` (``tol`` in the row's unit);
* ``"ratio"`` -- ``1/tol <= ours/thesis <= tol`` (``tol`` a factor > 1);
* ``"order"`` -- ``|log10(ours/thesis)| <= tol`` (``tol`` in decades);
* ``"at_most"`` -- ``ours <= thesis + tol`` (the thesis states a bound, e.g. a settling time);
* ``"at_least"`` -- ``ours >= thesis - tol`` (e.g. a speed-up the thesis claims);
* ``"spread"`` -- for wall-clock times: the thesis's value lies within the range our repeated runs span
  (``lo``/``tol <= thesis <= hi``·``tol``; ``tol`` a factor >= 1, 1 for a ratio of two runs on one machine, whose
  speed cancels); the tolerance is the measured spread itself;
* ``"check"`` -- the glued value is a verdict of :mod:`pmdyn.report` (``"< 1e-12 ✓"``): it agrees when the check
  passes (or, with ``negate = true``, when it fails: the thesis's statement is the opposite of what is checked);
  ``thesis_value`` is not used and ``tol`` is the check's own bound.

Examples
--------
>>> rows = [Row(id="Fig. 9.9", kind="figure", item="x", thesis="1.0 s", thesis_value=1.0,
...             ours="{ch:t} s", value="ch:t", compare="diff", tol=0.1, tol_why="the output step",
...             verdict="reproduced", link="sec-x", where="Ch. 9")]
>>> [r.status for r in evaluate(rows, {"ch": {"t": "1.02"}})]
['reproduced']
>>> tally(evaluate(rows, {"ch": {"t": "1.02"}}))["measured"]
1
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from importlib.resources import files
from pathlib import Path

VERDICTS = ("reproduced", "agrees in kind", "differs", "no thesis value", "cannot")
COMPARES = ("diff", "ratio", "order", "at_most", "at_least", "check", "spread")
#: How the tally groups the statuses: a measured verdict compares a computed number with the thesis's.
KINDS = ("measured", "judged", "unmatched")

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

#: The verdict as the page shows it (a mark and a word).
MARKS = {"reproduced": "✓ reproduced", "agrees in kind": "≈ agrees in kind", "differs": "≠ differs",
         "no thesis value": "○ no thesis value", "cannot": "– cannot be compared"}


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
    tol_why: str = ""              # why the tolerance is what it is (required when the row compares)
    negate: bool = False           # "check": the thesis's statement is the opposite of what the check verifies
    unit: str = ""
    because: str = ""              # the reason of a verdict other than "reproduced", or a note to a "reproduced"
    timing: bool = False           # the row shows a wall-clock time (changes from run to run)
    lo: str | None = None          # "notebook:key": smallest value over the repeated runs (timing rows)
    hi: str | None = None          # "notebook:key": largest value over the repeated runs (timing rows)
    max_spread: float = 2.0        # timing rows: a spread wider than this factor (hi/lo) cannot confirm a verdict


@dataclasses.dataclass(frozen=True)
class Result:
    """A row with its glued values filled in, its comparison and its computed status."""

    row: Row
    ours: str
    difference: str
    status: str
    because: str = ""
    tolerance: str = ""            # the tolerance as text ("±0.01 s", "a factor 1.5", ...), "" when nothing compared
    spread: str = ""               # the run-to-run spread of a timing row ("7.6–8.4")
    tol_why: str = ""
    value_text: str = ""           # the compared value as the chapter prints it
    unconfirmed: bool = False      # a timing whose spread this run was too wide to confirm (or refute) the verdict

    @property
    def measured(self) -> bool:
        """Whether the verdict compares a computed number with the thesis's under a tolerance."""
        return self.row.compare is not None

    @property
    def kind(self) -> str:
        """"measured", "judged" (a judgement: agrees in kind, or differs without numbers) or "unmatched"."""
        if self.measured:
            return "measured"
        if self.status in ("agrees in kind", "differs"):
            return "judged"
        return "unmatched"

    @property
    def verdict(self) -> str:
        """The verdict word with its mark, and whether it is measured or judged."""
        mark = MARKS[self.status]
        if self.status == "differs":
            mark += " (measured)" if self.measured else " (judged)"
        if self.unconfirmed:
            mark += ", unconfirmed in this run"
        return mark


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


def check_passed(text: str) -> bool | None:
    """Whether a verdict text of :mod:`pmdyn.report` passes (``"< 1e-12 ✓"``) or fails (``✗``); None if neither."""
    if "✓" in text:
        return True
    if "✗" in text:
        return False
    return None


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


def _number_of(ref: str, values, row: Row) -> float:
    x = number(_lookup(ref, values, row))
    if x is None:
        raise LedgerError(f"ledger row {row.id!r}: {ref} holds no number")
    return x


def _agrees(row: Row, x: float) -> bool:
    """Whether ours (x) agrees with the thesis's value under the row's comparison and tolerance."""
    thesis, tol = float(row.thesis_value), float(row.tol)
    slack = 1e-12 * max(abs(thesis), abs(tol), 1e-300)
    if row.compare == "diff":
        return abs(x - thesis) <= tol + slack
    if row.compare == "at_most":
        return x <= thesis + tol + slack
    if row.compare == "at_least":
        return x >= thesis - tol - slack
    if x <= 0 or thesis <= 0:
        raise LedgerError(f"ledger row {row.id!r}: a {row.compare} comparison needs positive values")
    if row.compare == "ratio":
        return 1 / tol <= x / thesis <= tol
    if row.compare == "spread":
        raise AssertionError("a spread comparison needs the range, see _agrees_spread")
    return abs(math.log10(x / thesis)) <= tol + 1e-12


def _agrees_spread(row: Row, lo: float, hi: float) -> bool:
    thesis, tol = float(row.thesis_value), float(row.tol)
    return lo / tol * (1 - 1e-12) <= thesis <= hi * tol * (1 + 1e-12)


def _difference(row: Row, x: float) -> str:
    thesis = float(row.thesis_value)
    unit = f" {row.unit}" if row.unit else ""
    if row.compare in ("at_most", "at_least"):
        return "within the bound" if _agrees(row, x) else "beyond the bound"
    if row.compare == "diff":
        d = x - thesis
        return f"{d:+.3g}{unit}" if d != 0 else f"a difference of 0{unit}"
    ratio = x / thesis
    if row.compare in ("ratio", "spread"):
        return f"×{ratio:.3g}"
    return f"×{ratio:.2g} ({math.log10(ratio):+.1f} decades)"


def _tolerance(row: Row) -> str:
    """The tolerance as the page states it."""
    unit = f" {row.unit}" if row.unit else ""
    tol = f"{row.tol:g}"
    if row.compare == "check":
        return f"a check at {tol}" + (", which the thesis's statement expects to fail" if row.negate else "")
    if row.compare == "spread":
        return ("the thesis's value within the range of our repeated runs" if row.tol == 1 else
                f"the thesis's value within a factor {tol} of the range of our repeated runs")
    thesis = f"{row.thesis_value:g}{unit}"
    if row.compare == "diff" and row.tol == 0:
        return "equal to the thesis's value"
    return {"diff": f"within ±{tol}{unit} of the thesis's {thesis}",
            "ratio": f"within a factor {tol} of the thesis's {thesis}",
            "order": f"within {tol} decades of the thesis's {thesis}",
            "at_most": f"at most the thesis's {thesis}" + (f" + {tol}{unit}" if row.tol else " (a bound)"),
            "at_least": f"at least {thesis}" + (f" − {tol}{unit}" if row.tol else " (a bound)"),
            }[row.compare]


def _fail(row: Row, why: str):
    raise LedgerError(f"ledger row {row.id!r}: {why}")


def _validate(row: Row) -> None:
    """The rules a row must obey before any value is looked at."""
    if row.verdict not in VERDICTS:
        _fail(row, f"verdict {row.verdict!r} is not one of {VERDICTS}")
    if row.verdict != "reproduced" and not row.because.strip():
        _fail(row, f"a {row.verdict!r} verdict must say why (because)")
    if row.compare is None:
        if row.verdict == "reproduced":
            _fail(row, "a 'reproduced' row must compare a computed value with the thesis's within a stated tolerance "
                       "(value, thesis_value, compare, tol, tol_why); a judgement is 'agrees in kind'")
        for name in ("value", "tol", "lo", "hi"):
            if getattr(row, name) is not None:
                _fail(row, f"{name} is set but the row compares nothing (compare)")
        if row.verdict in ("no thesis value", "cannot") and row.thesis_value is not None:
            _fail(row, f"a {row.verdict!r} row has no thesis value to compare, but thesis_value is set")
        if row.verdict == "cannot" and _REF.search(row.ours):
            _fail(row, "a 'cannot' row shows a computed value: the book has something to compare, so the verdict "
                       "is 'no thesis value', 'agrees in kind', 'differs' or 'reproduced'")
        return
    if row.compare not in COMPARES:
        _fail(row, f"compare {row.compare!r} is not one of {COMPARES}")
    if row.verdict not in ("reproduced", "differs"):
        _fail(row, f"a row that compares numbers is 'reproduced' or 'differs', not {row.verdict!r}")
    if row.value is None or row.tol is None or (row.thesis_value is None and row.compare != "check"):
        _fail(row, "a comparison needs value, thesis_value and tol")
    if not row.tol_why.strip():
        _fail(row, "a comparison must say why its tolerance is what it is (tol_why)")
    if row.compare == "ratio" and row.tol <= 1:
        _fail(row, f"a ratio tolerance is a factor above 1, got {row.tol:g}")
    if row.compare == "spread" and (row.tol < 1 or row.lo is None):
        _fail(row, "a spread comparison needs lo and hi, and a factor tol >= 1")
    if row.compare in ("diff", "order", "at_most", "at_least") and row.tol < 0:
        _fail(row, f"a tolerance cannot be negative, got {row.tol:g}")
    if row.timing and (row.lo is None or row.hi is None):
        _fail(row, "a timing comparison must show its run-to-run spread (lo and hi over the repeated runs)")
    if (row.lo is None) != (row.hi is None):
        _fail(row, "lo and hi go together")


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
        _validate(row)
        ours, because, tol_why = (_REF.sub(lambda m: _lookup(f"{m.group(1)}:{m.group(2)}", values, row), text)
                                  for text in (row.ours, row.because, row.tol_why))
        status, difference, tolerance, spread, value_text, unconfirmed = row.verdict, "—", "", "", "", False
        if row.compare is not None:
            value_text = _lookup(row.value, values, row)
        if row.compare == "check":
            text = value_text
            passed = check_passed(text)
            if passed is None:
                _fail(row, f"{row.value} holds no verdict (✓ or ✗): {text!r}")
            agree = passed != row.negate
            difference = text
        elif row.compare is not None:
            x = _number_of(row.value, values, row)
            difference = _difference(row, x)
            agree = None if row.compare == "spread" else _agrees(row, x)
            if row.lo is not None:
                lo, hi = _number_of(row.lo, values, row), _number_of(row.hi, values, row)
                if not lo <= x <= hi:
                    _fail(row, f"the value {x:g} lies outside its spread {lo:g}–{hi:g}")
                spread = f"{lo:.3g}–{hi:.3g}"
                if row.compare == "spread":
                    agree = _agrees_spread(row, lo, hi)
                    ends = {agree}
                else:
                    ends = {_agrees(row, lo), _agrees(row, hi)}
                settled = len(ends) == 1 and agree in ends and agree == (row.verdict == "reproduced")
                if not settled and lo > 0 and hi / lo > row.max_spread:
                    # the machine was too busy to measure: keep the stated verdict, and say so on the page
                    unconfirmed, agree = True, row.verdict == "reproduced"
                elif len(ends) > 1 or agree not in ends:
                    _fail(row, f"the verdict depends on the run: over the repeats ours spans {spread}, which "
                               f"straddles the tolerance ({_tolerance(row)}); widen the tolerance only with a reason, "
                               "or the verdict is not measured")
        if row.compare is not None:
            status = "reproduced" if agree else "differs"
            tolerance = _tolerance(row)
            if status != row.verdict:
                _fail(row, f"says {row.verdict!r}, but ours ({difference}) is "
                           f"{'within' if agree else 'outside'} the tolerance ({tolerance}): the verdict must be "
                           "reviewed")
        results.append(Result(row=row, ours=ours, difference=difference, status=status, because=because,
                              tolerance=tolerance, spread=spread, tol_why=tol_why,
                              value_text=value_text, unconfirmed=unconfirmed))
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


def _css(status: str) -> str:
    return "ledger-" + status.replace(" ", "-")


def table(results: list[Result]) -> str:
    """The ledger's summary as a narrow MyST table that leads with the item and its verdict."""
    lines = ["| item | verdict |", "|---|---|"]
    for r in results:
        lines.append(f"| **{_cell(r.row.id)}** {_cell(r.row.item)} | {r.verdict} |")
    return "\n".join(lines)


_PART = re.compile(r"(?:Fig\.|Table|§|App\.)\s*([0-9]+|[A-E])")
_PART_NAMES = {"A": "Appendix A", "B": "Appendix B", "C": "Appendix C", "D": "Appendix D", "E": "Appendix E"}


def part(row: Row) -> str:
    """The chapter or appendix of the thesis a row belongs to, from its id: "Fig. 4.1" -> "Chapter 4"."""
    m = _PART.search(row.id)
    if m is None:
        return "Other"
    key = m.group(1)
    return _PART_NAMES.get(key, f"Chapter {key}")


def _part_order(name: str) -> tuple:
    kind, _, key = name.partition(" ")
    return (0, int(key), "") if kind == "Chapter" else (1, 0, key) if kind == "Appendix" else (2, 0, name)


def entries(results: list[Result], *, grouped: bool = False) -> str:
    """The ledger as MyST: one unfolding entry per row whose title is the item and its verdict.

    Its body gives the thesis's value, ours, the comparison (difference, tolerance and why that tolerance, the
    spread over the repeated runs for a timing) or the reason of a judgement, and where the book shows it.
    ``grouped=True`` puts a heading (a rubric) before each chapter's or appendix's rows (:func:`part`).
    """
    blocks, current = [], None
    if grouped:                                  # chapters in order, then the appendices; rows keep their order
        results = sorted(results, key=lambda r: _part_order(part(r.row)))
    for r in results:
        if grouped and part(r.row) != current:
            current = part(r.row)
            blocks.append(f"```{{rubric}} {current}\n```")
        title = f"{r.row.id} — {r.verdict}: {r.row.item}"
        body = [f"Thesis{f' ({r.row.source})' if r.row.source else ''}\n: {r.row.thesis}",
                f"This book\n: {r.ours}"]
        if r.measured:
            unit = f" {r.row.unit}" if r.row.unit else ""
            if r.row.compare == "check":
                comparison = f"{r.value_text}"
            else:
                comparison = f"ours {r.value_text}{'' if r.value_text.endswith(unit.strip()) else unit}"
                if r.spread:
                    comparison += f" (median; {r.spread} over the repeated runs)"
                comparison += f" against the thesis's {r.row.thesis_value:g}{unit}: {r.difference}"
            body.append(f"Comparison\n: {comparison}")
            body.append(f"Tolerance\n: {r.tolerance}")
            body.append(f"Why this tolerance\n: {r.tol_why}")
            if r.unconfirmed:
                body.append(f"Unconfirmed in this run\n: the spread over the repeats ({r.spread}) is wider than a factor "
                            f"{r.row.max_spread:g}: the machine was too busy for this run to confirm or refute the "
                            "verdict, which is that of runs with a narrower spread")
        if r.because:
            body.append(("Note" if r.status == "reproduced" else "Why") + f"\n: {r.because}")
        body.append(f"Shown in\n: {_link(r.row)}")
        blocks.append(f":::{{admonition}} {title}\n:class: dropdown ledger-entry {_css(r.status)}\n\n"
                      + "\n\n".join(s.replace("\n\n", " ") for s in body) + "\n:::")
    return "\n\n".join(blocks)


def tally(results: list[Result]) -> dict[str, int]:
    """How many rows have each status, and how many verdicts are measured, judged or unmatched.

    Keys: every verdict of :data:`VERDICTS`; ``"measured"``, ``"judged"``, ``"unmatched"`` (no thesis value, or
    cannot be compared); ``"measured reproduced"``, ``"measured differs"``, ``"judged differs"``; ``"rows"``.
    """
    out = {v: sum(r.status == v for r in results) for v in VERDICTS}
    out.update({k: sum(r.kind == k for r in results) for k in KINDS})
    out["measured reproduced"] = sum(r.kind == "measured" and r.status == "reproduced" for r in results)
    out["measured differs"] = sum(r.kind == "measured" and r.status == "differs" for r in results)
    out["judged differs"] = sum(r.kind == "judged" and r.status == "differs" for r in results)
    out["unconfirmed"] = sum(r.unconfirmed for r in results)
    out["rows"] = len(results)
    return out
