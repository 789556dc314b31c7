"""The reproduction ledger (pmdyn.ledger): verdicts are computed, measured and judged apart, and every gap raises."""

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


def measured(**kw):
    """a row that compares ch:t with the thesis's 1.0 within 0.1"""
    base = dict(value="ch:t", thesis_value=1.0, compare="diff", tol=0.1, tol_why="the output step")
    base.update(kw)
    return row(**base)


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
    ("at_most", 0.0, "0.17", "reproduced"), ("at_most", 0.0, "0.21", "differs"),
    ("at_least", 0.0, "2.5", "reproduced"), ("at_least", 0.0, "0.9", "differs"),
])
def test_the_verdict_is_computed_from_the_numbers(compare, tol, ours, status):
    thesis = {"diff": 0.48, "ratio": 1.0, "order": 1e-7, "at_most": 0.2, "at_least": 1.0}[compare]
    r = measured(thesis_value=thesis, compare=compare, tol=tol, verdict=status,
                 because="" if status == "reproduced" else "why")
    result = evaluate([r], {"ch": {"t": ours}})[0]
    assert result.status == status and result.measured and result.kind == "measured"
    assert result.tolerance                                   # the row shows its tolerance
    other = "differs" if status == "reproduced" else "reproduced"
    with pytest.raises(LedgerError, match="verdict must be reviewed"):
        evaluate([measured(thesis_value=thesis, compare=compare, tol=tol, verdict=other, because="why")],
                 {"ch": {"t": ours}})


def test_reproduced_needs_a_value_a_tolerance_and_its_reason():
    values = {"ch": {"t": "1.0"}}
    with pytest.raises(LedgerError, match="must compare a computed value"):
        evaluate([row()], values)                                      # a judgement called "reproduced"
    with pytest.raises(LedgerError, match="tol_why"):
        evaluate([measured(tol_why="")], values)
    with pytest.raises(LedgerError, match="needs value, thesis_value and tol"):
        evaluate([measured(tol=None)], values)
    with pytest.raises(LedgerError, match="needs value, thesis_value and tol"):
        evaluate([measured(thesis_value=None)], values)
    assert evaluate([measured()], values)[0].status == "reproduced"


def test_judged_and_unmatched_verdicts_keep_their_place():
    values = {"ch": {"t": "1.0"}}
    with pytest.raises(LedgerError, match="'reproduced' or 'differs'"):
        evaluate([measured(verdict="agrees in kind", because="a drawing")], values)
    with pytest.raises(LedgerError, match="shows a computed value"):
        evaluate([row(verdict="cannot", because="no Mathematica")], values)     # ours = "{ch:t} s"
    with pytest.raises(LedgerError, match="no thesis value to compare"):
        evaluate([row(verdict="no thesis value", because="plot only", thesis_value=1.0)], values)
    with pytest.raises(LedgerError, match="compares nothing"):
        evaluate([row(verdict="agrees in kind", because="x", tol=0.1)], values)
    judged = evaluate([row(verdict="agrees in kind", because="a drawing"),
                       row(id="b", verdict="differs", because="a statement"),
                       row(id="c", verdict="no thesis value", because="plot only"),
                       row(id="d", verdict="cannot", ours="no run", because="no software"),
                       measured(id="e")], values)
    assert [r.kind for r in judged] == ["judged", "judged", "unmatched", "unmatched", "measured"]
    counts = ledger.tally(judged)
    assert (counts["measured"], counts["judged"], counts["unmatched"], counts["rows"]) == (1, 2, 2, 5)
    assert counts["measured reproduced"] == 1 and counts["judged differs"] == 1 and counts["measured differs"] == 0
    assert "(judged)" in judged[1].verdict


def test_timings_show_their_spread_and_hold_over_it():
    values = {"ch": {"t": "2.5", "lo": "2.3", "hi": "2.8", "low": "0.8"}}
    timed = dict(timing=True, compare="at_least", thesis_value=1.0, tol=0.0, tol_why="faster means above 1")
    with pytest.raises(LedgerError, match="run-to-run spread"):
        evaluate([measured(**timed)], values)                          # no lo/hi
    ok = evaluate([measured(lo="ch:lo", hi="ch:hi", **timed)], values)[0]
    assert ok.status == "reproduced" and ok.spread == "2.3–2.8"
    with pytest.raises(LedgerError, match="depends on the run"):
        evaluate([measured(lo="ch:low", hi="ch:hi", max_spread=5.0, **timed)], values)  # straddles the bound
    with pytest.raises(LedgerError, match="outside its spread"):
        evaluate([measured(lo="ch:lo", hi="ch:lo", **timed)], values)
    # "spread": the thesis's value within the range of the repeats (times a factor for another machine)
    spread = dict(timing=True, compare="spread", tol=1.0, tol_why="one machine", lo="ch:lo", hi="ch:hi")
    assert evaluate([measured(thesis_value=2.6, **spread)], values)[0].status == "reproduced"
    assert evaluate([measured(thesis_value=2.0, verdict="differs", because="b", **spread)], values)[0].status == "differs"
    assert evaluate([measured(thesis_value=2.0, **dict(spread, tol=1.2))], values)[0].status == "reproduced"
    with pytest.raises(LedgerError, match="verdict must be reviewed"):
        evaluate([measured(thesis_value=2.0, **spread)], values)


def test_a_check_is_a_measured_verdict():
    values = {"ch": {"t": "1.0", "ok": "< 1e-12 ✓", "bad": "3e-05 ✗", "plain": "0.3"}}
    check = dict(value="ch:ok", compare="check", tol=1e-12, tol_why="rounding", thesis_value=None)
    assert evaluate([measured(**check)], values)[0].status == "reproduced"
    assert evaluate([measured(negate=True, verdict="differs", because="b", **check)], values)[0].status == "differs"
    with pytest.raises(LedgerError, match="verdict must be reviewed"):
        evaluate([measured(**dict(check, value="ch:bad"))], values)
    with pytest.raises(LedgerError, match="holds no verdict"):
        evaluate([measured(**dict(check, value="ch:plain"))], values)


def test_gaps_raise():
    values = {"ch": {"t": "1.0"}}
    with pytest.raises(LedgerError, match="no verdict"):
        ledger.load_rows([{"id": "Fig. 9.9", "kind": "figure", "item": "x", "thesis": "t", "ours": "o",
                           "link": "l", "where": "w"}])
    with pytest.raises(LedgerError, match="unknown fields"):
        ledger.load_rows([{"id": "Fig. 9.9", "kind": "figure", "item": "x", "thesis": "t", "ours": "o",
                           "link": "l", "where": "w", "verdict": "differs", "tolerance": 1}])
    with pytest.raises(LedgerError, match="not one of"):
        evaluate([row(verdict="maybe")], values)
    with pytest.raises(LedgerError, match="must say why"):
        evaluate([row(verdict="differs")], values)
    with pytest.raises(LedgerError, match="glues no 'u'"):
        evaluate([measured(ours="{ch:u}")], values)
    with pytest.raises(LedgerError, match="no notebook"):
        evaluate([measured(ours="{zz:t}")], values)
    with pytest.raises(LedgerError, match="twice"):
        evaluate([measured(), measured()], values)
    with pytest.raises(LedgerError, match="without a ledger row"):
        evaluate([measured()], values, complete=True)


def test_entries_lead_with_item_and_verdict():
    values = {"ch": {"t": "1.02"}}
    results = evaluate([measured(), row(id="Fig. 9.8", verdict="agrees in kind", because="a drawing")], values)
    text = ledger.entries(results)
    blocks = text.split("\n\n:::{admonition}")
    assert len(blocks) == 2
    title = text.splitlines()[0]
    assert title == ":::{admonition} Fig. 9.9 — ✓ reproduced: x"                 # the verdict comes first
    assert ":class: dropdown ledger-entry ledger-reproduced" in text and "ledger-agrees-in-kind" in text
    assert "Comparison\n: ours 1.02 against the thesis's 1: +0.02" in text
    assert "Tolerance\n: within ±0.1 of the thesis's 1" in text and "Why this tolerance\n: the output step" in text
    assert ledger.table(results).count("\n") == 3


def test_the_committed_ledger_covers_the_thesis_and_resolves():
    rows = load()
    ids = {r.id for r in rows}
    assert len(ledger.THESIS_FIGURES) == 28 and len(ledger.THESIS_TABLES) == 11
    assert set(ledger.THESIS_FIGURES + ledger.THESIS_TABLES) <= ids
    results = evaluate(rows, ledger.notebooks(BOOK), complete=True)
    assert all(r.status in ledger.VERDICTS for r in results)
    for r in results:
        if r.status == "reproduced":                     # every "reproduced" shows its number and tolerance
            assert r.measured and r.tolerance and r.tol_why and r.difference != "—", r.row.id
        if r.row.timing and r.measured:
            assert r.spread, r.row.id
    counts = ledger.tally(results)
    assert counts["measured"] + counts["judged"] + counts["unmatched"] == len(results)
    assert ledger.entries(results).count(":::{admonition}") == len(results)


def test_a_busy_machine_leaves_a_timing_unconfirmed_not_flipped():
    values = {"ch": {"t": "2.0", "lo": "0.9", "hi": "4.0", "nlo": "0.95", "nhi": "1.1"}}
    timed = dict(timing=True, compare="at_least", thesis_value=1.0, tol=0.0, tol_why="faster means above 1")
    busy = evaluate([measured(lo="ch:lo", hi="ch:hi", **timed)], values)[0]      # 0.9–4.0: a factor 4.4
    assert busy.status == "reproduced" and busy.unconfirmed and "unconfirmed" in busy.verdict
    assert ledger.tally([busy])["unconfirmed"] == 1
    assert "Unconfirmed in this run" in ledger.entries([busy])
    with pytest.raises(LedgerError, match="depends on the run"):                 # a narrow spread must decide
        evaluate([measured(lo="ch:nlo", hi="ch:nhi", **dict(timed, thesis_value=1.0))],
                 {"ch": {"t": "1.0", "nlo": "0.95", "nhi": "1.1"}})
    with pytest.raises(LedgerError, match="depends on the run"):
        evaluate([measured(lo="ch:lo", hi="ch:hi", max_spread=5.0, **timed)], values)


def test_entries_can_be_grouped_by_chapter():
    values = {"ch": {"t": "1.0"}}
    rs = evaluate([measured(id="Fig. C.1"), measured(id="Fig. 4.1"), measured(id="Table A.1"), measured(id="§4.2 x"),
                   measured(id="Fig. 10.1")], values)
    assert [ledger.part(r.row) for r in rs] == ["Appendix C", "Chapter 4", "Appendix A", "Chapter 4", "Chapter 10"]
    text = ledger.entries(rs, grouped=True)
    order = [line for line in text.splitlines() if line.startswith("```{rubric}") or line.startswith(":::{admonition}")]
    assert [o.split("}")[1].split(" —")[0].strip() for o in order] == [
        "Chapter 4", "Fig. 4.1", "§4.2 x", "Chapter 10", "Fig. 10.1", "Appendix A", "Table A.1", "Appendix C", "Fig. C.1"]


def test_wall_clock_comparisons_are_measured_with_their_spread():
    # the run-time rows that once were judged (medians without a spread, or a different span of motion) compare a
    # number under a tolerance, over the spread of repeated runs; the 6-RSS heave is timed over the thesis's span
    rows = {r.id: r for r in load()}
    for id_ in ("§6.3.2 inverse-dynamics time", "§8.2 OSC and execution time", "§6.1.2 LU vs inverse, here",
                "§6.1.2 LU vs inverse, here, 24×24"):
        r = rows[id_]
        assert r.timing and r.compare and r.lo and r.hi and r.tol_why.strip(), id_
    assert "one stroke" in rows["§6.3.2 inverse-dynamics time"].ours
