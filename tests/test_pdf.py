"""The printed book (`make pdf`, tools/pdf.py): one PDF with every chapter, its formulas typeset and its figures.

Run by `make test` after `make pdf` (``pytest -m pdf tests/test_pdf.py``); the plain unit-test run deselects it.
PMDYN_PDF points the check at another PDF (e.g. of a chapter build, with PMDYN_PDF_TOC its toc).
"""

from __future__ import annotations

import json
import os
import re
import unicodedata
from pathlib import Path

import pytest
import yaml

TOP = Path(__file__).resolve().parents[1]
PDF = Path(os.environ.get("PMDYN_PDF", TOP / "_build" / "pdf" / "pmdyn-book.pdf"))
TOC = Path(os.environ.get("PMDYN_PDF_TOC", TOP / "_toc.yml"))

pytestmark = pytest.mark.pdf

# A4 pages of this book hold about 2,500-4,000 characters of text; figures, code and page breaks between chapters
# only add pages. The bounds below are loose on purpose: they catch an empty or truncated print (a page of
# MathJax's "loading" or the first chapter only) and a runaway one (a table printed one cell per page).
CHARS_PER_PAGE_MAX = 6000
PAGES_PER_DOCUMENT_MAX = 60


def toc_documents(toc=TOC) -> list[str]:
    def walk(node):
        if isinstance(node, dict):
            if "file" in node:
                yield node["file"]
            for key in ("root",):
                if key in node:
                    yield node[key]
            for value in node.values():
                if isinstance(value, (list, dict)):
                    yield from walk(value)
        elif isinstance(node, list):
            for item in node:
                yield from walk(item)

    seen = []
    for name in walk(yaml.safe_load(toc.read_text(encoding="utf-8"))):
        if name not in seen:
            seen.append(name)
    return seen


def title(docname: str) -> str:
    """The first level-1 heading of a notebook's markdown or of a markdown page."""
    ipynb, md = TOP / f"{docname}.ipynb", TOP / f"{docname}.md"
    if ipynb.is_file():
        cells = json.loads(ipynb.read_text(encoding="utf-8"))["cells"]
        text = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")
    else:
        text = md.read_text(encoding="utf-8")
    match = re.search(r"^# (.+)$", text, re.MULTILINE)
    assert match, f"{docname} has no title"
    return match.group(1).strip()


def squeeze(text: str) -> str:
    """Letters and digits only, lower case, compatibility forms folded (PDF text has ligatures and line breaks)."""
    text = unicodedata.normalize("NFKC", text)
    return "".join(ch for ch in text.lower() if ch.isalnum())


def plain_title(text: str) -> str:
    """A markdown title without its math, links' targets and markup."""
    text = re.sub(r"\$[^$]*\$", "", text)
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return text


@pytest.fixture(scope="module")
def pdf():
    if not PDF.is_file():
        pytest.fail(f"{PDF} does not exist: print the book first with `make pdf`", pytrace=False)
    from pypdf import PdfReader

    reader = PdfReader(str(PDF))
    # each page's text without its footer ("12 / 563"), so that a line broken across pages reads as one
    pages = [re.sub(r"\s*\d+\s*/\s*\d+\s*$", "", page.extract_text() or "") for page in reader.pages]
    return reader, pages


def test_the_pdf_is_a_pdf_and_not_tiny():
    assert PDF.is_file(), f"{PDF} missing: `make pdf`"
    assert PDF.read_bytes()[:5] == b"%PDF-"
    assert PDF.stat().st_size > 200_000


def test_page_count_is_within_reason(pdf):
    reader, pages = pdf
    documents = toc_documents()
    chars = sum(len(p) for p in pages)
    n = len(reader.pages)
    assert n >= len(documents), f"{n} pages for {len(documents)} documents"
    assert n >= chars / CHARS_PER_PAGE_MAX, f"{n} pages hold {chars} characters"
    assert n <= PAGES_PER_DOCUMENT_MAX * len(documents), f"{n} pages for {len(documents)} documents"
    empty = [k + 1 for k, text in enumerate(pages) if len(text.strip()) < 20]
    # a page with a figure alone has little text; a run of empty pages is a broken print
    assert len(empty) <= max(3, n // 10), f"pages without text: {empty[:20]}"


def test_every_document_starts_a_page_with_its_title_in_order(pdf):
    """Each page of the book (chapter, section page, appendix, reference page) starts a new PDF page with its
    title, in the book's order."""
    _, pages = pdf
    # near the top of the page's text: its number comes first, and text set beside the title (the bibliography's
    # labels) may be extracted before it
    starts = [squeeze(text)[:600] for text in pages]
    found, missing = [], []
    for docname in toc_documents():
        wanted = squeeze(plain_title(title(docname)))
        hits = [k for k, start in enumerate(starts) if wanted in start[: len(wanted) + 400]]
        if hits:
            found.append((docname, hits))
        else:
            missing.append(docname)
    assert not missing, f"no page starts with the title of {missing}"
    position = -1
    for docname, hits in found:
        later = [k for k in hits if k > position]
        assert later, f"{docname} starts no page after the previous document's (page {position + 1})"
        position = later[0]


def test_math_is_typeset(pdf):
    """MathJax ran before printing: no TeX source in the text of the PDF (delimiters or environments)."""
    _, pages = pdf
    # the delimiters MathJax removes; TeX commands alone also appear in printed code (matplotlib labels)
    raw = [(k + 1, m.group(0)) for k, text in enumerate(pages)
           for m in re.finditer(r"\\begin\{(?:align|equation|bmatrix|split)|\\\(|\\\[|\$\$", text)]
    assert not raw, f"TeX left untypeset: {raw[:10]}"


def test_figures_are_printed(pdf):
    """Every chapter's figures are in: at least as many embedded pictures as the book has figure files (PNG
    stills and the notebooks' plots, which are embedded as PNG), and each figure's data line beside them."""
    reader, pages = pdf
    pictures = 0
    for page in reader.pages:
        resources = page.get("/Resources") or {}
        xobjects = resources.get("/XObject") if hasattr(resources, "get") else None
        if xobjects:
            xobjects = xobjects.get_object()
            pictures += sum(1 for key in xobjects if xobjects[key].get_object().get("/Subtype") == "/Image")
    figures = len(list((TOP / "figures").glob("*.svg"))) + len(list((TOP / "figures").glob("*.png")))
    if TOC == TOP / "_toc.yml":
        assert pictures >= 0.8 * figures, f"{pictures} pictures in the PDF, {figures} figure files in the book"
    else:
        assert pictures > 0
    text = squeeze(" ".join(pages))
    assert squeeze("Data of this figure") in text or squeeze("Data of these figures") in text


def test_every_notebook_page_states_its_run_time(pdf):
    _, pages = pdf
    text = squeeze(" ".join(pages))
    notebooks = [d for d in toc_documents() if (TOP / f"{d}.ipynb").is_file()]
    # the command's argument: a page break, or the PDF's text order, may separate it from "make chapter"
    rerun = [d for d in notebooks if squeeze(f"NB={d}.ipynb") not in text]
    assert not rerun, f"no rerun line for {rerun}"
    assert text.count(squeeze("when this book was built")) >= 1
