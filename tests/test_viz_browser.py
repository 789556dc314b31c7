"""Browser check of an exported 3D scene: pmdyn.viz.export_html + write_bundle, opened in headless chromium.

Serves a temporary folder (one scene page and the shared meshcat bundle) on 127.0.0.1 and loads the page with
Playwright driving Debian's chromium (never a browser fetched by `playwright install`). Asserts: a canvas with a
WebGL context, no console error or uncaught exception, no request off 127.0.0.1 (such requests are aborted and
reported), and that the picture changes between two screenshots about 1 s apart (the animation plays).

Skipped with a message when chromium or playwright is missing, unless PMDYN_REQUIRE_BROWSER=1 (CI): then it fails.
"""

from __future__ import annotations

import os
import tempfile
from urllib.parse import urlsplit

import numpy as np
import pytest

from conftest import CHROMIUM_FLAGS, chromium_executable
from pmdyn import viz
from pmdyn.mechanisms.srspm.viz import srspm_frames, srspm_scene
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

pytestmark = pytest.mark.browser

CHROMIUM = chromium_executable() or "/usr/bin/chromium"
FLAGS = CHROMIUM_FLAGS
LOCAL_HOSTS = {"127.0.0.1", "localhost"}
DURATION = 1.6               # s, the test motion's length (one loop)


def _missing(reason):
    if os.environ.get("PMDYN_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, and PMDYN_REQUIRE_BROWSER=1", pytrace=False)
    pytest.skip(f"{reason}: the browser check of exported scenes needs Debian's chromium "
                "(apt-get install chromium) and playwright for Python (pip install playwright)")


@pytest.fixture(scope="module")
def sync_playwright():
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        _missing(f"{CHROMIUM} not found")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright is not installed")
    return sync_playwright


@pytest.fixture(scope="module")
def scene_site(tmp_path_factory):
    """A folder with the shared bundle and one animated SRSPM scene (101 samples over 1.6 s, looping).

    The loop is not 1 s long, so two screenshots 1 s apart cannot catch the same phase.
    """
    root = tmp_path_factory.mktemp("site")
    params = SRSPMParameters.thesis()
    t = np.linspace(0.0, DURATION, 101)
    w = 2 * np.pi * t / DURATION
    pose = np.column_stack([0.2 * np.sin(w), 0.1 * np.sin(2 * w), 1.1 + 0.25 * np.sin(w),
                            0.12 * np.sin(w), 0.1 * np.cos(w), 0.2 * np.sin(2 * w)])
    scene = srspm_scene(params)
    viz.write_bundle(root / "scenes")
    viz.export_html(scene, viz.animate(scene, t, srspm_frames(params, pose)), root / "scenes" / "motion.html")
    # a chapter-like page: the scene far below the first screen
    (root / "scenes" / "host.html").write_text(
        '<!DOCTYPE html><html><head><link rel="icon" href="data:,"></head><body><div style="height: 3000px"></div>'
        '<iframe id="scene" src="motion.html" style="width: 640px; height: 400px; border: 0"></iframe></body></html>')
    return root


@pytest.fixture(scope="module")
def base_url(scene_site, local_server):
    with local_server(scene_site) as url:
        yield url


def test_exported_scene_renders_and_plays(sync_playwright, base_url):
    errors, foreign, failed = [], [], []
    with tempfile.TemporaryDirectory(prefix="pmdyn-viz-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=FLAGS, viewport={"width": 640, "height": 480},
            service_workers="block")
        try:
            def route(r):
                if urlsplit(r.request.url).hostname in LOCAL_HOSTS or r.request.url.startswith("data:"):
                    r.continue_()
                else:
                    foreign.append(r.request.url)
                    r.abort()

            context.route("**/*", route)
            page = context.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
            page.on("requestfailed", lambda r: failed.append(r.url))
            page.on("response", lambda r: failed.append(f"{r.status} {r.url}") if r.status >= 400 else None)
            page.goto(f"{base_url}/scenes/motion.html", wait_until="load")
            page.wait_for_function("() => window.pmdynViewer !== undefined", timeout=10_000)
            webgl = page.evaluate("""() => {
                const c = document.querySelector('#meshcat-pane canvas');
                return !!c && !!(c.getContext('webgl2') || c.getContext('webgl')) && c.width > 0 && c.height > 0;
            }""")
            assert webgl, "no canvas with a WebGL context"
            state = page.evaluate("() => [pmdynViewer.animator.playing, pmdynViewer.animator.duration, "
                                  "pmdynViewer.animator.actions.length]")
            assert state[0] is True and abs(state[1] - DURATION) < 1e-6 and state[2] == 13, state
            page.wait_for_timeout(300)
            first = page.screenshot()
            page.wait_for_timeout(1000)
            second = page.screenshot()
            assert first != second, "the picture did not change in 1 s: the animation does not play"
        finally:
            context.close()
    assert errors == [], f"console errors: {errors}"
    assert foreign == [], f"requests off 127.0.0.1: {foreign}"
    assert failed == [], f"failed requests: {failed}"


def _viewer_state(frame):
    return frame.evaluate("() => window.pmdynViewer && pmdynViewer.animator.playing")


def test_scene_pauses_out_of_view_and_under_reduced_motion(sync_playwright, base_url):
    """The shared player draws an animation only while it is on screen, and never under reduced motion."""
    with tempfile.TemporaryDirectory(prefix="pmdyn-viz-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=FLAGS, viewport={"width": 800, "height": 600},
            service_workers="block")
        try:
            page = context.new_page()
            page.goto(f"{base_url}/scenes/host.html", wait_until="load")
            frame = page.frame_locator("#scene")
            handle = page.locator("#scene").element_handle().content_frame()
            handle.wait_for_function("() => window.pmdynViewer !== undefined", timeout=10_000)
            page.wait_for_timeout(500)
            assert _viewer_state(handle) is False, "a scene out of view keeps animating"
            page.locator("#scene").scroll_into_view_if_needed()
            handle.wait_for_function("() => pmdynViewer.animator.playing === true", timeout=10_000)
            assert frame.locator("canvas").count() == 1
            page.close()

            still = context.new_page()
            still.emulate_media(reduced_motion="reduce")
            still.goto(f"{base_url}/scenes/motion.html", wait_until="load")
            still.wait_for_function("() => window.pmdynViewer !== undefined", timeout=10_000)
            still.wait_for_timeout(500)
            assert _viewer_state(still) is False, "the scene animates although reduced motion is asked for"
            first = still.screenshot()
            still.wait_for_timeout(1000)
            assert still.screenshot() == first, "the picture changes under reduced motion"
        finally:
            context.close()
