"""The browser check: every page of the built book, opened in headless chromium, works offline.

Run by `make test` after the strict book build (`pytest -m browser tests/test_browser.py`); the plain unit-test
run deselects it (`-m "not browser"`). Per page it asserts:

* no console error and no uncaught exception, except the exact strings in CONSOLE_ALLOWLIST;
* every request goes to 127.0.0.1/localhost (others are aborted and reported) and no local request fails;
* on pages with math: MathJax rendered it (``mjx-container`` elements, no ``mjx-merror``) and no raw TeX
  delimiters are left in the text;
* every ``<img>`` loaded (``naturalWidth > 0``);
* every embedded 3D scene (an iframe of class ``pmdyn-scene`` or whose src lies under ``_extra/``/``scenes/``)
  has a canvas with a WebGL context and, scrolled into view, its picture changes between two screenshots about
  1 s apart. The page check itself asks for reduced motion (the scenes then hold their first frame), so that
  software WebGL does not slow the rest of the check on a small machine.
"""

from __future__ import annotations

import html.parser
import io
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urljoin, urlsplit

import pytest
from playwright.sync_api import Error as PlaywrightError

from conftest import HTML_DIR, PDF_TOOL

pytestmark = pytest.mark.browser

#: Console errors that are not the book's fault and cannot be switched off from the configuration.
#: Exact strings, each with the reason. Keep this list short; anything else fails the page.
CONSOLE_ALLOWLIST: dict[str, str] = {}

LOCAL_HOSTS = {"127.0.0.1", "localhost"}
# Sphinx marks math with class "math" (inline spans, display divs, and sympy's text/latex outputs via myst-nb).
HAS_MATH = re.compile(r'<(?:span|div)\b[^>]*\bclass="[^"]*\bmath\b')
SCENE_SRC = re.compile(r"(^|/)(_extra|scenes)/")
# The top-level index.html that sphinx-external-toc writes is a redirect to the root page.
REDIRECT = re.compile(r'<meta http-equiv="refresh" content="0; url=([^"]+)"', re.IGNORECASE)


def _pages() -> list[str]:
    if not HTML_DIR.is_dir():
        return []
    return sorted(
        p.relative_to(HTML_DIR).as_posix()
        for p in HTML_DIR.rglob("*.html")
        if not p.relative_to(HTML_DIR).parts[0].startswith(("_static", "_sources", "_images"))
    )


class _IframeFinder(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.scenes: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag != "iframe":
            return
        attributes = dict(attrs)
        src = attributes.get("src") or ""
        if "pmdyn-scene" in (attributes.get("class") or "").split() or SCENE_SRC.search(src):
            self.scenes.append(src)


def _scene_iframes(rel: str) -> list[str]:
    finder = _IframeFinder()
    finder.feed((HTML_DIR / rel).read_text(encoding="utf-8", errors="replace"))
    return finder.scenes


PAGES = _pages()
SCENE_PAGES = [rel for rel in PAGES if _scene_iframes(rel)]
NO_BUILD = pytest.param(None, id="no-build")


@dataclass
class Record:
    """What one page did in the browser."""

    console_errors: list[str] = field(default_factory=list)
    external: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    #: requests made and not yet finished or failed (keyed by the Request object)
    pending: dict = field(default_factory=dict)

    def problems(self) -> list[str]:
        out = [f"console error: {text}" for text in self.console_errors if text not in CONSOLE_ALLOWLIST]
        out += [f"request outside localhost (aborted): {url}" for url in self.external]
        out += [f"failed local request: {what}" for what in self.failed]
        return out


def _is_local(url: str) -> bool:
    parts = urlsplit(url)
    if parts.scheme in ("data", "blob", "about", "javascript"):
        return True
    return parts.hostname in LOCAL_HOSTS


@pytest.fixture(scope="module")
def guarded(browser):
    """The browser context with every non-local request aborted and recorded on the current Record."""
    state = {"record": Record()}

    def route(route, request):
        if _is_local(request.url):
            route.continue_()
        else:
            state["record"].external.append(request.url)
            route.abort("blockedbyclient")

    browser.route("**/*", route)
    yield browser, state
    browser.unroute("**/*")


def _open(guarded, book_url: str, rel: str, *, motion: bool = False):
    """Open a page with every request checked. Without `motion` the page is asked for reduced motion, so its
    scenes load (their requests are checked) but draw one frame instead of animating in software WebGL."""
    context, state = guarded
    record = state["record"] = Record()
    page = context.new_page()
    page.emulate_media(reduced_motion="no-preference" if motion else "reduce")
    page.on("console", lambda msg: msg.type == "error" and record.console_errors.append(msg.text))
    page.on("pageerror", lambda exc: record.console_errors.append(f"uncaught: {exc.message}"))
    page.on(
        "response",
        lambda r: r.status >= 400 and _is_local(r.url) and record.failed.append(f"HTTP {r.status} {r.url}"),
    )
    page.on(
        "requestfailed",
        lambda r: _is_local(r.url)
        and r.failure != "net::ERR_ABORTED"
        and record.failed.append(f"{r.failure} {r.url}"),
    )
    page.on("websocket", lambda ws: _is_local(ws.url) or record.external.append(ws.url))
    page.on("request", lambda r: record.pending.__setitem__(r, r.url))
    page.on("requestfinished", lambda r: record.pending.pop(r, None))
    page.on("requestfailed", lambda r: record.pending.pop(r, None))
    url = f"{book_url}/{rel}"
    redirect = REDIRECT.search((HTML_DIR / rel).read_text(encoding="utf-8", errors="replace"))
    if redirect:
        target = urljoin(url, redirect.group(1))
        with page.expect_navigation(url=target, wait_until="load", timeout=60_000):
            page.goto(url, wait_until="commit", timeout=60_000)
    else:
        page.goto(url, wait_until="load", timeout=60_000)
    return page, record


def _settle(page, record: Record, quiet_ms: int = 500, timeout_s: float = 240.0) -> list[str]:
    """Wait until no request has been in flight for `quiet_ms`; the problems if that does not happen in time.

    Playwright's "networkidle" state is not used: it is an exception without a cause when it does not come, and on a
    slow machine the software-WebGL scenes of a page keep the renderer so busy that it can take minutes. Counting
    the page's own requests says which one is outstanding, and every request is checked by the handlers of `_open`.
    """
    deadline = time.monotonic() + timeout_s
    quiet_since = None
    while time.monotonic() < deadline:
        if record.pending:
            quiet_since = None
        elif quiet_since is None:
            quiet_since = time.monotonic()
        elif (time.monotonic() - quiet_since) * 1000 >= quiet_ms:
            return []
        page.wait_for_timeout(100)
    urls = sorted(set(record.pending.values()))
    return [f"requests still in flight after {timeout_s:.0f} s: {', '.join(urls) or '(none)'}"]


def _report(rel: str, problems: list[str]) -> None:
    if problems:
        pytest.fail(f"{rel}:\n  " + "\n  ".join(problems), pytrace=False)


_RAW_TEX_JS = r"""
() => {
  const skip = new Set(['SCRIPT', 'STYLE', 'PRE', 'CODE', 'TEXTAREA', 'NOSCRIPT', 'MJX-CONTAINER']);
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {
    acceptNode(node) {
      for (let e = node.parentElement; e; e = e.parentElement) {
        if (skip.has(e.tagName) || e.classList.contains('highlight')) return NodeFilter.FILTER_REJECT;
      }
      return NodeFilter.FILTER_ACCEPT;
    }
  });
  const raw = [];
  while (walker.nextNode()) {
    const text = walker.currentNode.nodeValue;
    if (/\\\(|\\\[|\$\$|\\begin\{/.test(text)) raw.push(text.trim().slice(0, 120));
  }
  return raw;
}
"""

_IMAGES_JS = PDF_TOOL.IMAGES_JS           # the printed book waits for its images the same way


@pytest.mark.parametrize("rel", PAGES or [NO_BUILD])
def test_page(rel, html_dir, book_url, guarded):
    source = (html_dir / rel).read_text(encoding="utf-8", errors="replace")
    page, record = _open(guarded, book_url, rel)
    problems: list[str] = []
    try:
        if HAS_MATH.search(source):
            try:
                page.wait_for_function(
                    "() => window.MathJax && window.MathJax.startup && window.MathJax.startup.promise",
                    timeout=60_000,
                )
                page.evaluate("() => window.MathJax.startup.promise.then(() => true)")
            except PlaywrightError as exc:
                problems.append(f"the page has math but MathJax did not start: {exc.message.splitlines()[0]}")
            rendered = page.locator("mjx-container").count()
            if rendered == 0:
                problems.append("the page has math but MathJax rendered none (no mjx-container)")
            errors = page.locator("mjx-merror").all_inner_texts()
            problems += [f"MathJax error: {text}" for text in errors]
            problems += [f"raw TeX left in the text: {text!r}" for text in page.evaluate(_RAW_TEX_JS)]
        problems += [f"image did not load: {src}" for src in page.evaluate(_IMAGES_JS)]
        problems += _settle(page, record)
    finally:
        page.close()
    _report(rel, record.problems() + problems)


_WEBGL_JS = """
() => [...document.querySelectorAll('canvas')].some(c => {
  try { return !!(c.getContext('webgl2') || c.getContext('webgl')); } catch (e) { return false; }
})
"""


def _differs(png_a: bytes, png_b: bytes) -> bool:
    from PIL import Image, ImageChops

    a = Image.open(io.BytesIO(png_a)).convert("RGB")
    b = Image.open(io.BytesIO(png_b)).convert("RGB")
    return a.size != b.size or ImageChops.difference(a, b).getbbox() is not None


@pytest.mark.parametrize(
    "rel",
    SCENE_PAGES
    or [pytest.param(None, id="no-scene", marks=pytest.mark.skip(reason="no 3D scene in the built book yet"))],
)
def test_scenes(rel, html_dir, book_url, guarded):
    page, record = _open(guarded, book_url, rel, motion=True)
    problems: list[str] = []
    try:
        iframes = [
            el
            for el in page.locator("iframe").element_handles()
            if "pmdyn-scene" in (el.get_attribute("class") or "").split()
            or SCENE_SRC.search(el.get_attribute("src") or "")
        ]
        if not iframes:
            problems.append("the built HTML has scene iframes but the page shows none")
        for el in iframes:
            src = el.get_attribute("src")
            frame = el.content_frame()
            if frame is None:
                problems.append(f"scene {src}: the iframe has no document")
                continue
            try:
                frame.wait_for_selector("canvas", state="attached", timeout=60_000)
            except PlaywrightError:
                problems.append(f"scene {src}: no canvas after 30 s")
                continue
            if not frame.evaluate(_WEBGL_JS):
                problems.append(f"scene {src}: no canvas with a WebGL context")
                continue
            el.scroll_into_view_if_needed()
            page.wait_for_timeout(1500)  # let the first frames render
            first = el.screenshot()
            page.wait_for_timeout(1000)
            second = el.screenshot()
            if not _differs(first, second):
                problems.append(f"scene {src}: the picture did not change in 1 s (animation not playing?)")
    finally:
        page.close()
    _report(rel, record.problems() + problems)


_LEDGER_JS = """
() => {
  const width = document.documentElement.clientWidth;
  const titles = [...document.querySelectorAll('div.ledger-entry > .admonition-title')];
  const marks = ['✓ reproduced', '≈ agrees in kind', '≠ differs', '○ no thesis value', '– cannot be compared'];
  const off = titles.filter(t => t.getBoundingClientRect().right > width + 1).map(t => t.textContent.slice(0, 60));
  const unmarked = titles.filter(t => !marks.some(m => t.textContent.includes(m))).map(t => t.textContent.slice(0, 60));
  const wide = [...document.querySelectorAll('main table, main .bd-article > *')]
    .filter(e => e.getBoundingClientRect().right > width + 1).map(e => e.tagName + ' ' + e.className);
  return {count: titles.length, off, unmarked, wide, scroll: document.documentElement.scrollWidth - width};
}
"""


@pytest.mark.skipif("book/e-ledger.html" not in PAGES, reason="the ledger page is not in the built book")
def test_ledger_verdicts_are_on_screen_at_1280_px(html_dir, book_url, guarded):
    """In a 1280 x 800 window every ledger entry shows its verdict in its title, inside the window (no column of
    verdicts off-screen, no horizontal scrolling)."""
    page, record = _open(guarded, book_url, "book/e-ledger.html")
    try:
        page.set_viewport_size({"width": 1280, "height": 800})
        page.wait_for_timeout(300)
        found = page.evaluate(_LEDGER_JS)
    finally:
        page.close()
    problems = []
    if found["count"] < 30:
        problems.append(f"only {found['count']} ledger entries found")
    problems += [f"verdict off-screen: {t!r}" for t in found["off"]]
    problems += [f"title without a verdict: {t!r}" for t in found["unmarked"]]
    problems += [f"wider than the window: {w}" for w in found["wide"]]
    if found["scroll"] > 0:
        problems.append(f"the page scrolls sideways by {found['scroll']} px")
    _report("book/e-ledger.html", record.problems() + problems)
