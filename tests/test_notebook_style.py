"""The notebooks keep the book's teaching style: computations visible and short, bookkeeping hidden, prose computed.

Four rules, read from the stored notebooks (nothing is executed, so this runs in a second):

* ``glue(...)`` is bookkeeping for the prose. A reader sees the computation and the object it made; the glue sits
  in a hidden cell right after it (tag ``remove-input`` or ``remove-cell``), never in a visible code cell.
* A code cell is one derivation or computation step: at most ``MAX_LINES`` lines. Longer cells hide the step a
  reader should see; a helper that long belongs in ``src/pmdyn`` (with a test), not in a notebook.
* A set-up cell, one that is mostly imports, is collapsed (tag ``hide-input``) or hidden, so that a page opens on
  its idea rather than on a list of imports; a reader can still unfold it.
* A number in the prose is computed and glued (``{glue:md}`name```), not typed. Exempt: math, roles, code, section,
  equation, figure and table numbers, years, and numbers quoted from the thesis, the companion code or the cited
  literature in the same sentence (the sentence names its source). A typed number outside those needs a line in
  ``TYPED_OK`` with the reason. Vague quantities ("roughly", "a few", "about" before a number, "much faster")
  are flagged the same way: say what was measured, or compute it.
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parents[1]
BOOK = TOP / "book"
MAX_LINES = 40
HIDDEN = {"remove-input", "remove-cell"}
COLLAPSED = HIDDEN | {"hide-input"}
#: a set-up cell: at least this many import statements, and at least half of its top-level statements imports
SETUP_IMPORTS = 3

# Chapters, appendices and pages whose prose this check reads.
PROSE = ["01-introduction", "02-lagrangian-formulation", "03-kinematics", "04-configuration-actuator-task-space",
         "05-extended-configuration-space", "06-comparison-of-formulations", "06b-six-rss", "06c-describing-a-mechanism",
         "07-trajectory-tracking-control", "08-conclusion", "09-beyond-control", "10-identification", "a-parameters",
         "b-compilers-and-engines", "c-integrators", "e-ledger"]
# (d-conventions.md transcribes the companion code's conventions and values: a static page with no kernel to glue from.)
PAGES = ["index.md", "glossary.md"]

# Code cells of notebooks rewritten on other open branches (cell id -> reason). An entry goes when its branch lands;
# a stale entry fails `test_pending_entries_are_still_needed`, so the list cannot outlive its reason.
PENDING: dict = {}

# Typed numbers in prose that are right as typed (notebook stem, number as typed) -> reason.
TYPED_OK = {
    ("01-introduction", "0.2"): "the literature review quotes the cited work's settling-time requirement",
    ("01-introduction", "0.66"): "the literature review quotes the cited work's sampling time",
    ("01-introduction", "464.2"): "the literature review quotes the cited work's inverse-dynamics time",
    ("01-introduction", "0.15"): "the literature review quotes the cited work's control-action time",
    ("01-introduction", "0.5"): "the literature review quotes the cited work's sampling period",
    ("01-introduction", "50 %"): "the literature review quotes the cited work's 20–50 % share of leg inertia",
    ("03-kinematics", "0.8"): "Exercise 3.1 proposes a stroke for the reader to try (0.8–1.5 m)",
    ("03-kinematics", "1.5"): "Exercise 3.1 proposes a stroke for the reader to try (0.8–1.5 m)",
    ("07-trajectory-tracking-control", "2 %"): "the definition of the 2 % settling time",
}


def notebook(stem: str) -> dict:
    return json.loads((BOOK / f"{stem}.ipynb").read_text(encoding="utf-8"))


def notebooks() -> list[str]:
    return sorted(p.stem for p in BOOK.glob("*.ipynb"))


def code_cells(nb: dict):
    for k, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            yield k, cell, "".join(cell["source"])


def hidden(cell: dict) -> bool:
    return bool(HIDDEN.intersection(cell.get("metadata", {}).get("tags", [])))


GLUE_CALL = re.compile(r"(?<![\w.])glue\(")


def glue_wrappers(nb: dict) -> set[str]:
    """names of the notebook's own functions that glue (e.g. ``put``/``gl``): calling them is glue too"""
    names, changed = {"glue"}, True
    while changed:            # a wrapper of a wrapper counts as well
        changed = False
        for _, _, src in code_cells(nb):
            for m in re.finditer(r"^def (\w+)\(.*?(?=^\S|\Z)", src, re.M | re.S):
                if m.group(1) not in names and any(re.search(rf"(?<![\w.]){n}\(", m.group(0)[4:]) for n in names):
                    names.add(m.group(1))
                    changed = True
    return names


def visible_glue(nb: dict) -> list[str]:
    """cells (index and id) that call glue( or one of the notebook's glue wrappers without being hidden"""
    call = re.compile(r"(?<![\w.])(?:" + "|".join(sorted(glue_wrappers(nb))) + r")\(")
    return [f"cell {k} ({cell.get('id')})" for k, cell, src in code_cells(nb)
            if not hidden(cell) and any(call.search(line) and not line.lstrip().startswith(("def ", "#"))
                                        for line in src.splitlines())]


def hidden_results(nb: dict) -> list[str]:
    """hidden cells that print or return a value: nbval compares it, a reader never sees it, and a float's
    last digits differ between machines (assign the last call: `_ = put(...)`; nbval ignores a trailing ';')"""
    return [f"cell {k} ({cell.get('id')})" for k, cell, _ in code_cells(nb)
            if hidden(cell) and any(o.get("output_type") in ("execute_result", "stream") for o in cell.get("outputs", []))]


def long_cells(nb: dict, limit: int = MAX_LINES) -> list[str]:
    return [f"cell {k} ({cell.get('id')}): {len(src.splitlines())} lines" for k, cell, src in code_cells(nb)
            if len(src.splitlines()) > limit]


def setup_cells(nb: dict) -> list[str]:
    """code cells that are mostly imports (a set-up cell) but shown open: they should be collapsed (hide-input)"""
    bad = []
    for k, cell, src in code_cells(nb):
        try:
            body = ast.parse(src).body
        except SyntaxError:
            continue
        imports = sum(isinstance(s, (ast.Import, ast.ImportFrom)) for s in body)
        if imports >= SETUP_IMPORTS and 2 * imports >= len(body) and \
                not COLLAPSED.intersection(cell.get("metadata", {}).get("tags", [])):
            bad.append(f"cell {k} ({cell.get('id')}): {imports} imports of {len(body)} statements")
    return bad


# --- typed numbers in prose -------------------------------------------------------------------------------------

REFERENCE = re.compile(
    r"(?:Tables?|Figs?\.|Figures?|Eqs?\.|Equations?|§+|Sec(?:tions?|s?\.)|Chapters?|Ch\.|Appendix|App\.|Algorithm|"
    r"Exercises?|Steps?)\s*\(?(?:[A-Z]\.?)?\d+(?:[.–-]\d+[a-z]?)*\)?"
    r"(?:\s*(?:,|and|–|-|or)\s*\(?(?:[A-Z]\.?)?\d+(?:[.–-]\d+[a-z]?)*\)?)*")
ATTRIBUTED = re.compile(r"thesis|companion|TREF|the table's|CITE|Mathematica|et al\.|\"|“|”")
NUMBER = re.compile(r"(?<![\w.,])\d+\.\d+(?:e[-+]?\d+)?(?![\w.])|(?<![\w.,])\d+(?:\.\d+)?\s?(?:%|per cent|times\b)"
                    r"|(?<![\w.])\d+e-?\d+\b")
VAGUE = re.compile(r"\b(?:roughly|approximately|a few|(?:much|far) (?:faster|slower|cheaper|dearer)|fourfold|"
                   r"several times|(?:about|around) (?=\d|GLUE|one\b|two\b|three\b|four\b|five\b|ten\b|half\b))", re.I)


def prose(text: str) -> str:
    """markdown with math, code, roles, references, labels and years taken out; glue roles left as GLUE"""
    t = re.sub(r"```.*?```", " ", text, flags=re.S)
    t = re.sub(r"\$\$.*?\$\$", " ", t, flags=re.S)
    t = re.sub(r"\$[^$]*\$", " ", t)
    t = re.sub(r"\{glue(?::[a-z]+)?\}`[^`]*`", "GLUE", t)
    t = re.sub(r"\{cite(?::[a-z]+)?\}`[^`]*`", "CITE", t)
    t = re.sub(r"\{[a-z:-]+\}`[^`]*`", "REF", t)
    t = re.sub(r"`[^`]*`", " ", t)
    t = re.sub(r"\]\([^)]*\)", "]", t)
    t = re.sub(r"<[^>]+>", " ", t)
    t = re.sub(r"^\s*#+ .*$", " ", t, flags=re.M)
    t = re.sub(r"^\s*\(.*\)=\s*$", " ", t, flags=re.M)
    t = re.sub(r"^\s*:[a-z-]+:.*$", " ", t, flags=re.M)
    # a table, figure or equation of the thesis names the source of the numbers beside it
    t = REFERENCE.sub(lambda m: "TREF" if m.group(0)[0] in "TFE§" else "REF", t)
    t = re.sub(r"\b(?:Python|Mathematica|gcc|clang|GCC) \d+(?:\.\d+)*", "VERSION", t)
    t = re.sub(r"\b(?:1[89]|20)\d\d[a-z]?\b", "YEAR", t)
    return t


def sentences(text: str) -> list[str]:
    return [s for s in re.split(r"(?<=[.!?])\s+(?=[A-Z*(])|\n\s*\n|\n\s*(?:[-*]|\d+\.)\s", text) if s.strip()]


def typed_numbers(text: str, stem: str = "") -> list[str]:
    """typed numbers (and vague quantities) in a markdown text, each with its sentence"""
    found = []
    for s in sentences(prose(text)):
        flat = " ".join(s.split())
        hits = [m.group(0) for m in NUMBER.finditer(s)]
        if ATTRIBUTED.search(s):
            hits = []
        hits = [h for h in hits if (stem, " ".join(h.split())) not in TYPED_OK]
        unquoted = re.sub(r"\"[^\"]*\"|“[^”]*”", "QUOTE", s)         # a quotation keeps its source's words
        hits += [f"vague '{m.group(0).strip()}'" for m in VAGUE.finditer(unquoted)]
        found += [f"{h!r} in: {flat[:160]}" for h in hits]
    return found


def markdown_texts():
    for stem in PROSE:
        for k, cell in enumerate(notebook(stem)["cells"]):
            if cell["cell_type"] == "markdown":
                yield stem, f"{stem} cell {k} ({cell.get('id')})", "".join(cell["source"])
    for page in PAGES:
        yield page, page, (BOOK / page).read_text(encoding="utf-8")


# --- the checks on the book ---------------------------------------------------------------------------------------

def assert_none_unless_pending(stem, kind, bad, problem):
    """No ``bad`` cells in ``stem``, unless the (stem, kind) rule is still pending (PENDING): then skip, saying why."""
    if bad and (stem, kind) in PENDING:
        pytest.skip(PENDING[stem, kind])
    assert not bad, f"{stem}: {problem}: {bad}"


@pytest.mark.parametrize("stem", notebooks())
def test_glue_only_in_hidden_cells(stem):
    assert_none_unless_pending(stem, "glue", visible_glue(notebook(stem)),
                               "glue( in a visible code cell (move it to a remove-input cell after it)")


@pytest.mark.parametrize("stem", notebooks())
def test_hidden_cells_show_nothing(stem):
    bad = hidden_results(notebook(stem))
    assert not bad, f"{stem}: hidden cells with a printed or returned value (assign the last call: _ = ...): {bad}"


@pytest.mark.parametrize("stem", notebooks())
def test_code_cells_are_short(stem):
    assert_none_unless_pending(stem, "long", long_cells(notebook(stem)),
                               f"code cells longer than {MAX_LINES} lines (split them into steps)")


@pytest.mark.parametrize("stem", notebooks())
def test_setup_cells_are_collapsed(stem):
    assert_none_unless_pending(stem, "setup", setup_cells(notebook(stem)),
                               "set-up cells (mostly imports) shown open (tag them hide-input)")


def figure_cells(nb: dict) -> list[str]:
    """problems with the numbered-figure metadata (mystnb.figure): a name on two cells, or on a cell that draws none"""
    seen, bad = {}, []
    for k, cell, _ in code_cells(nb):
        figure = cell.get("metadata", {}).get("mystnb", {}).get("figure")
        if not figure:
            continue
        name = figure.get("name")
        if name in seen:
            bad.append(f"{name} on cells {seen[name]} and {k}")
        seen[name] = k
        if not any({"image/png", "image/svg+xml"} & set(out.get("data", {})) for out in cell.get("outputs", [])):
            bad.append(f"{name} on cell {k} ({cell.get('id')}), which draws no figure")
    return bad


@pytest.mark.parametrize("stem", notebooks())
def test_figure_captions_sit_on_the_cell_that_draws(stem):
    # splitting a cell must move its caption to the part that draws; the label is lost otherwise
    bad = figure_cells(notebook(stem))
    assert not bad, f"{stem}: {bad}"


def test_pending_entries_are_still_needed():
    check = {"glue": visible_glue, "long": long_cells, "setup": setup_cells}
    stale = [key for key in PENDING if not check[key[1]](notebook(key[0]))]
    assert not stale, f"these PENDING entries no longer apply, remove them: {stale}"


def test_prose_numbers_are_computed():
    bad = [f"{where}: {hit}" for stem, where, text in markdown_texts() for hit in typed_numbers(text, stem)]
    assert not bad, "typed numbers or vague quantities in prose (glue them, or say what is meant):\n" + "\n".join(bad)


def test_typed_ok_entries_are_used():
    texts = {}
    for stem, _, text in markdown_texts():
        texts[stem] = texts.get(stem, "") + "\n\n" + prose(text)
    unused = [key for key in TYPED_OK if key[1] not in " ".join(texts.get(key[0], "").split())]
    assert not unused, f"TYPED_OK entries whose number is no longer in the prose, remove them: {unused}"


# --- the checks can fail ------------------------------------------------------------------------------------------

def fake(cells):
    return {"cells": [dict(cell_type=kind, id=f"c{k}", metadata={"tags": tags}, source=src)
                      for k, (kind, src, tags) in enumerate(cells)]}


def test_the_checks_catch_what_they_should():
    nb = fake([("code", "x = 1\nglue('x', Markdown(f'{x}'), display=False)\n", []),
               ("code", "glue('x', Markdown('1'), display=False)\n", ["remove-input"]),
               ("code", "\n".join(f"y{k} = {k}" for k in range(MAX_LINES + 1)), []),
               ("code", "def gl(n, v):\n    glue(n, v)\n", ["hide-input"]),
               ("code", "def put(n, v):\n    gl(n, f'{v}')\n", ["remove-input"]),
               ("code", "x = 2\nput('x', x)\n", [])])
    assert visible_glue(nb) == ["cell 0 (c0)", "cell 3 (c3)", "cell 5 (c5)"]
    assert long_cells(nb) == [f"cell 2 (c2): {MAX_LINES + 1} lines"]
    setup = fake([("code", "import numpy as np\nimport sympy as sp\nfrom pmdyn import x\nparams = x()\n", []),
                  ("code", "import numpy as np\nimport sympy as sp\nfrom pmdyn import x\n", ["hide-input"]),
                  ("code", "import numpy as np\na = 1\nb = 2\nc = 3\n", [])])
    assert setup_cells(setup) == ["cell 0 (c0): 3 imports of 4 statements"]
    shown = fake([("code", "put('x', 1.5)\n", ["remove-input"]), ("code", "put('x', 1.5);\n", ["remove-input"])])
    shown["cells"][0]["outputs"] = [{"output_type": "execute_result", "data": {"text/plain": "1.5"}}]
    shown["cells"][1]["outputs"] = []
    assert hidden_results(shown) == ["cell 0 (c0)"]
    nb["cells"][2]["metadata"]["mystnb"] = {"figure": {"name": "fig-x", "caption": "x"}}
    assert figure_cells(nb) == ["fig-x on cell 2 (c2), which draws no figure"]
    assert typed_numbers("The platform falls 0.47 m in 0.3 s.") != []
    assert typed_numbers("It takes roughly a second.") != []
    assert typed_numbers("The run takes about {glue:md}`t_run` s.") != []
    assert typed_numbers("It is 35 times faster.") != []
    for fine in ("The platform falls {glue:md}`dz` m, as Fig. 4.5 and Table 6.2 show (§6.1.2, Eq. (2.4)).",
                 "The thesis prints 0.1764 for it.", "We solve $x = 0.5$ in 2019.", "Use `tol=0.005` here.",
                 "Chapter 5.2 and Section 3.1 derive it.", "A quote: \"0.3 g\".",
                 "The rod weighs 11.34 kg in Table A.1."):
        assert typed_numbers(fine) == [], fine
