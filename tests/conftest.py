"""Fixtures for the browser check (tests/test_browser.py): a local server for the built book and headless chromium;
helpers of the peer tests; and, for every test session, one symbolic derivation per mechanism (below).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

TOP = Path(__file__).resolve().parents[1]
#: The built book; PMDYN_HTML_DIR points the check at another build (e.g. a throwaway one).
HTML_DIR = Path(os.environ.get("PMDYN_HTML_DIR", TOP / "_build" / "html")).resolve()

# Flags verified on Debian's chromium 156 (headless, software WebGL). Playwright adds --user-data-dir itself
# (a fresh temporary profile, see the `browser` fixture). --enable-unsafe-swiftshader alone hangs; with
# --use-angle=swiftshader WebGL runs on the CPU. The host-resolver rule makes any name but localhost
# unresolvable, so even a request that slipped past the route handler could not leave the machine.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-dev-shm-usage",  # containers often give /dev/shm 64 MB; chromium then uses /tmp instead
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--no-first-run",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1",
]

INSTALL_HINT = (
    "Debian's chromium is needed for the browser check: install it with "
    "`sudo apt-get install chromium` (or point PMDYN_CHROMIUM at a chromium binary)."
)


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "browser: opens the built book (_build/html) in headless chromium; `make test` runs it after the book build",
    )
    config.addinivalue_line(
        "markers",
        "executed: compares the book build's executed notebooks (_build/jupyter_execute) with the stored outputs",
    )
    config.addinivalue_line(
        "markers",
        "pdf: checks the printed book (_build/pdf/pmdyn-book.pdf); `make test` runs it after `make pdf`",
    )


@pytest.fixture(scope="session", autouse=True)
def shared_derivations():
    """One symbolic derivation per mechanism and session (per pytest-xdist worker).

    Generated kernels are cached on disk by content (pmdyn.codegen.cache), so a kernel is generated once per
    cache whichever test asks first. Its derivation is not: each :class:`~pmdyn.codegen.model.Model` derives
    on first use (``Model.dynamics``), so the C and the Python kernels of one mechanism, and every test that
    builds a new model of it (e.g. the twist-organised inverse dynamics), derived it again: about 30 s for the
    SRSPM each time on a cold cache. Here the derivations are memoised by the mechanism's content hash.
    """
    from pmdyn.codegen import model

    original = model.derive
    memo = {}

    def derive(mech, angular="rotation", simplify_mass=True):
        key = (mech.fingerprint(), angular, simplify_mass)
        if key not in memo:
            memo[key] = original(mech, angular=angular, simplify_mass=simplify_mass)
        return memo[key]

    model.derive = derive
    try:
        yield memo
    finally:
        model.derive = original


def _build_srspm_ecs():
    from pmdyn.mechanisms.srspm.specification import ExtendedTask

    ExtendedTask()


def _build_twist_inverse():
    from pmdyn.mechanisms.srspm.inverse_ne import TwistInverse
    from pmdyn.mechanisms.srspm.specification import ExtendedTask

    TwistInverse(ExtendedTask(compiled=False))


def _build_srspm_configuration():
    from pmdyn.mechanisms.srspm.classical import configuration_model

    configuration_model()


def _build_six_rss():
    from pmdyn.mechanisms.six_rss.specification import SixRSSTask
    from pmdyn.mechanisms.six_rss.description import SixRSSParameters

    task = SixRSSTask(SixRSSParameters.thesis())
    SixRSSTask(task.params, compiled=False, coupler="companion")


#: the expensive generated models (minutes each on a cold cache), the test modules that need them, and the
#: share of the work each pytest-xdist worker generates first (about equal halves for two workers)
PREBUILD = [
    ("the SRSPM's ECS kernels", _build_srspm_ecs, None),
    ("the SRSPM's twist-organised inverse dynamics", _build_twist_inverse, ("test_inverse_twist",)),
    ("the SRSPM's configuration-space kernels", _build_srspm_configuration, ("test_srspm_classical",)),
    ("the 6-RSS kernels (consistent and companion coupler)", _build_six_rss, ("test_six_rss",)),
]
PREBUILD_SHARE = {2: [[3], [0, 1, 2]]}


@pytest.fixture(scope="session", autouse=True)
def balanced_generation(request, shared_derivations):
    """On a cold kernel cache, each pytest-xdist worker first generates its share of the expensive models.

    The cache (pmdyn.codegen.cache) already makes a kernel be generated once, by whichever worker asks first,
    while the other waits on its lock; but which worker asks first is up to the scheduler, and in practice one
    worker generated nearly all of them in sequence (465 of 537 s of generation on a cold run) while the other
    ran out of tests. Here worker k generates its share (PREBUILD_SHARE) before its first test, so the two
    halves are generated side by side; a warm cache makes this a few cache look-ups. Only models needed by the
    collected tests are built, and only under xdist (a serial run generates lazily, as before). A failure here
    is left to the tests that need the model to report."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if not worker.startswith("gw") or count not in PREBUILD_SHARE:
        return
    modules = {Path(str(item.fspath)).stem for item in request.session.items}
    if not modules & {"test_reduced", "test_srspm_extended", "test_six_rss", "test_srspm_classical",
                      "test_inverse_twist", "test_control", "test_hardening"}:
        return                      # e.g. the browser check: nothing to generate
    for index in PREBUILD_SHARE[count][int(worker[2:]) % count]:
        _, build, needed_by = PREBUILD[index]
        if needed_by is not None and not modules & set(needed_by):
            continue
        try:
            build()
        except Exception:           # noqa: BLE001 - only an optimisation; the tests report the failure
            pass


def chromium_executable() -> str | None:
    """Debian's chromium (never a browser downloaded by `playwright install`)."""
    candidates = [os.environ.get("PMDYN_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium")]
    for candidate in candidates:
        if candidate and os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    return None


@pytest.fixture(scope="session")
def html_dir() -> Path:
    if not (HTML_DIR / "index.html").is_file():
        pytest.fail(f"{HTML_DIR / 'index.html'} does not exist: build the book first with `make book`", pytrace=False)
    return HTML_DIR


def _load_tool(name):
    """A module of tools/ (not a package), loaded from its file."""
    spec = importlib.util.spec_from_file_location(f"pmdyn_tools_{name}", TOP / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: Serve a directory on 127.0.0.1 (a free port) from a background thread, yielding its URL: the server that prints
#: the book (tools/pdf.py), so the browser check reads the pages as the printed book does.
PDF_TOOL = _load_tool("pdf")
serve_directory = PDF_TOOL.serve


@pytest.fixture(scope="session")
def local_server():
    """The :func:`serve_directory` context manager, for test modules."""
    return serve_directory


@pytest.fixture(scope="session")
def book_url(html_dir: Path):
    """Serves the built book on 127.0.0.1."""
    with serve_directory(html_dir) as url:
        yield url


@pytest.fixture(scope="session")
def browser():
    """A Playwright browser context on Debian's chromium with a fresh, temporary profile.

    Missing chromium skips the check, except under PMDYN_REQUIRE_BROWSER=1 (set by .ci/run), where it fails.
    """
    executable = chromium_executable()
    if executable is None:
        if os.environ.get("PMDYN_REQUIRE_BROWSER") == "1":
            pytest.fail(f"chromium not found and PMDYN_REQUIRE_BROWSER=1. {INSTALL_HINT}", pytrace=False)
        pytest.skip(f"chromium not found. {INSTALL_HINT}")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="pmdyn-chromium-") as profile, sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=executable,
            headless=True,
            args=CHROMIUM_FLAGS,
            viewport={"width": 1280, "height": 900},
            service_workers="block",
        )
        try:
            yield context
        finally:
            context.close()


# --- the optional peer engines (test_peers.py, test_peers_mujoco.py) ---------------------------------------
#: the home pose of the SRSPM and the constant leg forces (N) of the peers' forced run: asymmetric, so the
#: platform translates and rotates
PEER_X0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
PEER_FORCES = np.array([80.0, 120.0, 60.0, 100.0, 90.0, 70.0])


def require_peer(module, label, pypi):
    """Import an optional peer engine, or skip the calling test module saying why; with PMDYN_REQUIRE_PEERS=1
    (CI) a missing peer is a failure instead."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if os.environ.get("PMDYN_REQUIRE_PEERS") == "1":
            raise ImportError(f"PMDYN_REQUIRE_PEERS=1 but {label} is not importable ({exc}); "
                              "install the extras: pip install -e '.[peers]'") from exc
        pytest.skip(f"{label} not importable ({exc}); install the peers extra: pip install -e '.[peers]' "
                    f"(PyPI '{pypi}'), or set PMDYN_REQUIRE_PEERS=1 to make this a failure", allow_module_level=True)


def random_peer_states(n, seed):
    """Random consistent (pose, rate) pairs around the home pose (pose via pmdyn's IK must exist)."""
    from pmdyn.mechanisms.srspm.kinematics import ik
    from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

    rng = np.random.default_rng(seed)
    P = SRSPMParameters.thesis()
    out = []
    while len(out) < n:
        x = PEER_X0 + np.concatenate([rng.uniform(-0.15, 0.15, 3), rng.uniform(-0.15, 0.15, 3)])
        ik(P, x)
        out.append((x, rng.normal(scale=0.5, size=6)))
    return out


def assert_kernel_equals_reference(model, p, offset, n_inputs, *, spread=1.0, energy=False, seed=7):
    """A generated model's jointly CSE'd kernel against its plain symbolic expressions (graph evaluation, no CSE).

    Three random states q = offset + U(-spread, spread), qd = U(-1, 1), u = U(-100, 100) (``n_inputs`` values):
    M, h, G, Q, J and gamma agree to 1e-12 (relative, and absolute to 1e-12 of the largest entry), and with
    ``energy`` the kinetic and potential energies to 1e-12 too.
    """
    rng = np.random.default_rng(seed)
    offset = np.asarray(offset, dtype=float)
    for _ in range(3):
        q = rng.uniform(-spread, spread, offset.size) + offset
        qd = rng.uniform(-1, 1, offset.size)
        u = rng.uniform(-100, 100, n_inputs)
        a, b = model.evaluate(q, qd, u, p), model.reference(q, qd, u, p)
        for name in ("M", "h", "G", "Q", "J", "gamma"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * max(1, np.abs(y).max())), name
        if energy:
            (T1, V1), (T2, V2) = model.energy(q, qd, p), model.reference_energy(q, qd, p)
            assert np.isclose(T1, T2, rtol=1e-12) and np.isclose(V1, V2, rtol=1e-12)


@pytest.fixture(scope="module")
def params(request):
    """The thesis's parameters of the mechanism a test module is about: its ``PARAMETERS`` class's ``.thesis()``
    (a module that defines its own ``params`` fixture keeps it)."""
    return request.module.PARAMETERS.thesis()


@pytest.fixture(scope="module")
def task(request, params):
    """The task-space formulation a test module is about: its ``TASK`` class at :func:`params`."""
    return request.module.TASK(params)
