"""The whole book as one PDF: `make pdf` (after `make book`), or `python tools/pdf.py` for another build.

1. The single-page HTML build (``jupyter-book build . --builder singlehtml``, strict like `make book`) with the
   same configuration and the same doctree folder as the HTML build before it: Sphinx reuses that build's
   environment, so no notebook is executed again (the pages carry that build's outputs, run times and figure
   data links). A page whose source changed since is read (and executed) again, as in any build.
2. Debian's chromium (driven by Playwright, never a downloaded browser) opens that page from a local server,
   puts a note in place of each interactive 3D scene (never loaded), waits for MathJax to typeset every formula
   and for every image, and prints the page to A4 with page numbers (about 2 minutes for the whole book on
   2 cores; the single-page build before it about 1 minute).

Output: ``<build>/pdf/pmdyn-book.pdf``. Options: ``--config``/``--toc``/``--path-output`` as for jupyter-book
(tools/chapter.py's copy: ``--config _build/chapter/_config.yml --toc _build/chapter/_toc.yml --path-output
_build/chapter``), ``--no-build`` to print an existing single-page build.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import http.server
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

TOP = Path(__file__).resolve().parents[1]
PDF_NAME = "pmdyn-book.pdf"

# The flags of the browser check (tests/conftest.py): headless Debian chromium, no request off the machine.
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--disable-quic", "--no-first-run",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1",
]
REDIRECT = re.compile(r'<meta http-equiv="refresh" content="0; url=([^"]+)"', re.IGNORECASE)

# As soon as the page's HTML is parsed, each 3D scene (an iframe) becomes a framed note naming the scene page of the
# HTML edition (software WebGL in nine scenes would only slow the print); then every image loads now (not lazily).
_SCENES_JS = r"""
() => {
  const frames = [...document.querySelectorAll('iframe')];
  for (const frame of frames) {
    const note = document.createElement('div');
    note.className = 'pmdyn-scene-still';
    const src = frame.getAttribute('src') || '';
    note.textContent = 'Interactive 3D scene: open ' + src.replace(/^(\.\.\/)+/, '') +
      ' in the HTML edition of this book to turn and play it.';
    frame.replaceWith(note);
  }
  return frames.length;
}
"""

#: every image of the page loaded eagerly and awaited; returns those that did not load (also the browser check's)
IMAGES_JS = r"""
async () => {
  const images = [...document.images];
  images.forEach(img => { img.loading = 'eager'; });
  await Promise.all(images.map(img => img.complete ? null : new Promise(done => {
    img.addEventListener('load', done); img.addEventListener('error', done); setTimeout(done, 60000);
  })));
  return images.filter(img => !(img.complete && img.naturalWidth > 0)).map(img => img.currentSrc || img.src);
}
"""

_STYLE = """
.pmdyn-scene-still { border: 1px solid #999; border-radius: 4px; padding: 1.5em; margin: 0.5em 0;
                     color: #444; font-style: italic; text-align: center; }
"""

FOOTER = ('<div style="font-size:8px; width:100%; text-align:center; color:#555;">'
          '<span class="pageNumber"></span> / <span class="totalPages"></span></div>')


def chromium() -> str:
    """Debian's chromium, or PMDYN_CHROMIUM."""
    for candidate in (os.environ.get("PMDYN_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium")):
        if candidate and os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    raise SystemExit("Debian's chromium is needed to print the book: `apt-get install chromium` "
                     "(or point PMDYN_CHROMIUM at a chromium binary)")


def build_singlehtml(args) -> int:
    command = [str(Path(sys.executable).with_name("jupyter-book")), "build", str(TOP), "--builder", "singlehtml",
               "-W", "-n", "--keep-going"]
    for option in ("config", "toc", "path_output"):
        value = getattr(args, option)
        if value:
            # absolute, as tools/chapter.py gives them: the toc's path is part of the configuration, and a
            # different spelling of it would make Sphinx read (and execute) every page again
            command += [f"--{option.replace('_', '-')}", str(Path(value).resolve())]
    return subprocess.call(command, cwd=TOP)


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the signature of the base class
        pass


@contextlib.contextmanager
def serve(directory: Path):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(directory)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def entry_page(html: Path) -> str:
    """The single page, copied to the top of the build as ``pmdyn-book.html``.

    The root document is ``book/index``, so Sphinx writes the page to ``book/index.html`` (``index.html`` only
    redirects there) but links its style sheets, scripts, images and downloads relative to the top folder
    (``_static/...``); from the top folder they resolve."""
    index = html / "index.html"
    if not index.is_file():
        raise SystemExit(f"{index} does not exist: the single-page build failed")
    redirect = REDIRECT.search(index.read_text(encoding="utf-8", errors="replace"))
    page = html / (redirect.group(1) if redirect else "index.html")
    top = html / "pmdyn-book.html"
    top.write_bytes(page.read_bytes())
    return top.name


def print_pdf(html: Path, out: Path, timeout_s: float = 600.0) -> dict:
    """Print the single page of ``html`` to ``out``; returns what was waited for (seconds, counts)."""
    from playwright.sync_api import sync_playwright

    started = time.monotonic()
    report = {}

    def step(what):
        print(f"[pdf] {time.monotonic() - started:6.1f} s  {what}", flush=True)

    with serve(html) as url, tempfile.TemporaryDirectory(prefix="pmdyn-pdf-") as profile, \
            sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            profile, executable_path=chromium(), headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1100, "height": 1400}, service_workers="block")
        try:
            # only the local server; and not the scene pages, which are replaced by notes (loading them would run
            # nine software-WebGL viewers while the page is typeset)
            context.route("**/*", lambda route, request: route.continue_()
                          if (request.url.startswith(url) and "/scenes/" not in request.url)
                          or request.url.startswith(("data:", "blob:", "about:"))
                          else route.abort("blockedbyclient"))
            page = context.new_page()
            page.emulate_media(reduced_motion="reduce")
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            step("opening the single page")
            page.goto(f"{url}/{entry_page(html)}", wait_until="domcontentloaded", timeout=int(timeout_s * 1000))
            report["scenes"] = page.evaluate(_SCENES_JS)
            step(f"parsed; {report['scenes']} 3D scenes replaced by notes; waiting for MathJax")
            page.wait_for_function("() => window.MathJax && window.MathJax.startup && window.MathJax.startup.promise",
                                   timeout=int(timeout_s * 1000))
            page.evaluate("() => window.MathJax.startup.promise.then(() => true)")
            report["math"] = page.locator("mjx-container").count()
            report["math_errors"] = page.locator("mjx-merror").count()
            step(f"MathJax typeset {report['math']} formulas; loading every image")
            missing = page.evaluate(IMAGES_JS)
            report["images"] = page.evaluate("() => document.images.length")
            report["images_missing"] = missing
            page.add_style_tag(content=_STYLE)
            page.emulate_media(media="print")
            page.wait_for_timeout(500)
            out.parent.mkdir(parents=True, exist_ok=True)
            partial = out.with_suffix(".pdf.part")
            step("printing")
            page.pdf(path=str(partial), format="A4", print_background=True, display_header_footer=True,
                     header_template="<div></div>", footer_template=FOOTER,
                     margin={"top": "16mm", "bottom": "16mm", "left": "14mm", "right": "14mm"})
            os.replace(partial, out)
            report["page_errors"] = errors
        finally:
            context.close()
    report["seconds"] = round(time.monotonic() - started, 1)
    return report


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config")
    parser.add_argument("--toc")
    parser.add_argument("--path-output", dest="path_output")
    parser.add_argument("--no-build", action="store_true", help="print the existing single-page build")
    args = parser.parse_args(argv)
    build = Path(args.path_output).resolve() / "_build" if args.path_output else TOP / "_build"
    if not args.no_build:
        if not (build / ".doctrees" / "environment.pickle").is_file():
            print(f"no HTML build in {build}: run `make book` first (the PDF reuses its executed notebooks)",
                  file=sys.stderr)
            return 2
        status = build_singlehtml(args)
        if status:
            return status
    out = build / "pdf" / PDF_NAME
    report = print_pdf(build / "singlehtml", out)
    print(f"PDF: {out} ({out.stat().st_size / 1e6:.1f} MB, printed in {report['seconds']} s; "
          f"{report['math']} formulas, {report['images']} images)")
    problems = []
    if report["math_errors"]:
        problems.append(f"{report['math_errors']} formulas MathJax could not typeset")
    problems += [f"image did not load: {src}" for src in report["images_missing"]]
    problems += [f"page error: {text}" for text in report["page_errors"]]
    for problem in problems:
        print(problem, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
