"""The reproduction ledger (pmdyn.ledger): verdicts are computed, and every gap raises."""

from pathlib import Path

import pytest

from pmdyn import ledger
from pmdyn.ledger import LedgerError, Row, evaluate, load, number

BOOK = Path(__file__).resolve().parents[1] / "book"


def row(**kw):
    base = dict(id="Fig. 9.9", kind="figure", item="x", thesis="1.0 s", ours="{ch:t} s", verdict="reproduced",
                link="sec-x", where="Ch. 9")
    base.update(kw)
    return Row(**base)


def test_number_reads_glued_texts():
    assert number("2.7e-07") == pytest.approx(2.7e-7)
    assert number("454,305") == 454305
    assert number("−2.134 m") == pytest.approx(-2.134)
    assert number("< 1e-12 ✓") is None          # a verdict states a bound, not a value
    assert number("all") is None


@pytest.mark.parametrize("compare, tol, ours, status", [
    ("diff", 0.01, "0.4876", "reproduced"), ("diff", 0.005, "0.4876", "differs"),
    ("ratio", 2.0, "0.9", "reproduced"), ("ratio", 2.0, "0.2", "differs"),
    ("order", 1.0, "2.7e-07", "reproduced"), ("order", 1.0, "3e-09", "differs"),
])
def test_the_verdict_is_computed_from_the_numbers(compare, tol, ours, status):
    thesis = 0.48 if compare == "diff" else (1.0 if compare == "ratio" else 1e-7)
    r = row(value="ch:t", thesis_value=thesis, compare=compare, tol=tol, verdict=status,
            because="" if status == "reproduced" else "why")
    assert evaluate([r], {"ch": {"t": ours}})[0].status == status
    other = "differs" if status == "reproduced" else "reproduced"
    with pytest.raises(LedgerError, match="verdict must be reviewed"):
        evaluate([row(value="ch:t", thesis_value=thesis, compare=compare, tol=tol, verdict=other, because="why")],
                 {"ch": {"t": ours}})


def test_gaps_raise():
    values = {"ch": {"t": "1.0"}}
    with pytest.raises(LedgerError, match="no verdict"):
        ledger.load_rows([{"id": "Fig. 9.9", "kind": "figure", "item": "x", "thesis": "t", "ours": "o",
                           "link": "l", "where": "w"}])
    with pytest.raises(LedgerError, match="not one of"):
        evaluate([row(verdict="maybe")], values)
    with pytest.raises(LedgerError, match="must say why"):
        evaluate([row(verdict="differs")], values)
    with pytest.raises(LedgerError, match="glues no 'u'"):
        evaluate([row(ours="{ch:u}")], values)
    with pytest.raises(LedgerError, match="no notebook"):
        evaluate([row(ours="{zz:t}")], values)
    with pytest.raises(LedgerError, match="twice"):
        evaluate([row(), row()], values)
    with pytest.raises(LedgerError, match="without a ledger row"):
        evaluate([row()], values, complete=True)


def test_the_committed_ledger_covers_the_thesis_and_resolves():
    rows = load()
    ids = {r.id for r in rows}
    assert len(ledger.THESIS_FIGURES) == 28 and len(ledger.THESIS_TABLES) == 11
    assert set(ledger.THESIS_FIGURES + ledger.THESIS_TABLES) <= ids
    results = evaluate(rows, ledger.notebooks(BOOK), complete=True)
    assert all(r.status in ledger.VERDICTS for r in results)
    text = ledger.table(results)
    assert text.count("\n") == len(results) + 1
