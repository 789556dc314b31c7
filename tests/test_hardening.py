"""Bad input never gives wrong numbers, and no failure loses work (issue 13).

Table-driven: each case is an input and the error class and message fragment it must give, or the recovery
it must make. The kernels come from the default cache (as in the other tests); the cache-healing cases
corrupt only private temporary caches (PMDYN_CACHE_DIR), each in a child process, so a crash would fail the
test instead of killing the run.
"""

from __future__ import annotations

import errno
import json
import math
import os
import pty
import select
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.extra import numpy as hnp

import pmdyn
from pmdyn import cli, validation
from pmdyn.codegen import cache
from pmdyn.codegen.progress import ticker
from pmdyn.control.tracking import ComputedTorque, circle, simulate_tracking
from pmdyn.errors import (CacheError, InputError, IntegrationError, Interrupted, KinematicsError, ParameterError,
                          PmdynError, PmdynWarning, PoseError, SimulationError)
from pmdyn.files import check_output, write_atomic
from pmdyn.mechanisms.srspm.specification import ExtendedTask
from pmdyn.mechanisms.srspm.kinematics import ik, ik_acceleration, ik_velocity, leg_jacobian
from pmdyn.simulation import integrators
from pmdyn.simulation.integrators import dop853, integrate, rkf45
from pmdyn.simulation.simulate import Trajectory, csv_header, make_formulation, read_csv

X0 = [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
TOP = Path(__file__).resolve().parents[1]
NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def task():
    return ExtendedTask()


def _sim(**kw):
    base = dict(t_end=0.2, samples=2)
    base.update(kw)
    x0 = base.pop("x0", X0)
    xdot0 = base.pop("xdot0", None)
    return lambda task: pmdyn.simulate(x0, xdot0, **base)


def _inv(x=X0, xdot=(0.0,) * 6, xddot=(0.0,) * 6, t=None):
    return lambda task: task.inverse_dynamics(x=x, xdot=xdot, xddot=xddot, t=t)


# ---- wrong numbers, no error: every public entry refuses the input, naming the argument ----------------
API_CASES = {
    # the pose took a value from the rates
    "simulate: x0 of 5, xdot0 of 7": (_sim(x0=[0, 0, 1.1, 0, 0], xdot0=[0.3, 0, 0, 0, 0, 0, 0]), PoseError,
                                      "x0 must be 6 numbers"),
    "simulate: xdot0 of 7": (_sim(xdot0=[0.3] + [0] * 6), PoseError, "xdot0 must be 6 numbers"),
    "simulate: xdot0 nan names xdot0[2]": (_sim(xdot0=[0, 0, NAN, 0, 0, 0]), PoseError, "xdot0[2] (dz/dt) must be finite"),
    "simulate: x0 scalar": (_sim(x0=1.1), PoseError, "got a single number"),
    "simulate: x0 strings": (_sim(x0=["a"] * 6), PoseError, "real numbers"),
    "simulate: samples 2.7": (_sim(samples=2.7), InputError, "samples must be a whole number"),
    "simulate: samples 0": (_sim(samples=0), InputError, "samples must be a whole number >= 1"),
    "simulate: samples True": (_sim(samples=True), InputError, "samples"),
    "simulate: samples 1e9 (gigabytes)": (_sim(samples=1e9), InputError, "samples must be at most 10000000"),
    "simulate: t_end nan": (_sim(t_end=NAN), ParameterError, "t_end must be finite"),
    "simulate: t_end 0": (_sim(t_end=0), ParameterError, "t_end must be > 0"),
    "simulate: rtol inf": (_sim(rtol=INF), InputError, "rtol must be finite"),
    "simulate: atol nan (dop853)": (_sim(method="dop853", atol=NAN), InputError, "atol must be finite"),
    "simulate: rtol negative": (_sim(rtol=-1e-6), InputError, "rtol must be >= 0"),
    "simulate: tolerance below double precision": (_sim(rtol=1e-300, atol=1e-300), InputError,
                                                   "more than double precision can give"),
    "simulate: dt with rkf45": (_sim(dt=0.01), InputError, "dt applies only to method 'rk4'"),
    "simulate: h0 with dop853": (_sim(method="dop853", h0=1e-3), InputError, "h0 applies only to method 'rkf45'"),
    "simulate: rk4 without dt": (_sim(method="rk4"), ParameterError, "needs a fixed step dt"),
    "simulate: rk4 dt nan": (_sim(method="rk4", dt=NAN), InputError, "dt must be finite"),
    "simulate: unknown method": (_sim(method="euler"), ParameterError, "unknown method"),
    "simulate: unknown formulation": (_sim(formulation="nonsense"), ParameterError, "unknown formulation"),
    "simulate: params not parameters": (_sim(params={"gravity": 9.8}), ParameterError, "params must be SRSPMParameters"),
    # the inverse dynamics: broadcast, truncated or NaN arguments
    "inverse_dynamics: x of 5, xdot of 7": (_inv(x=[0, 0, 1.1, 0, 0], xdot=[0.3] + [0] * 6), PoseError,
                                            "x must be 6 numbers"),
    "inverse_dynamics: xdot of 7": (_inv(xdot=[0.3] + [0] * 6), PoseError, "xdot must be 6 numbers"),
    "inverse_dynamics: xddot [1.0] not broadcast": (_inv(xddot=[1.0]), PoseError, "xddot must be 6 numbers"),
    "inverse_dynamics: xddot nan": (_inv(xddot=[0, 0, NAN, 0, 0, 0]), PoseError, "xddot[2] (d2z/dt2) must be finite"),
    "inverse_dynamics: x scalar (was 'zero-dimensional arrays')": (_inv(x=1.0), PoseError, "got a single number"),
    "inverse_dynamics: xdot (6, 1)": (_inv(xdot=np.zeros((6, 1))), PoseError, "got shape (6, 1)"),
    "inverse_dynamics_reference: xddot of 3": (lambda task: task.inverse_dynamics_reference(None, X0, [0] * 6, [0] * 3),
                                               PoseError, "xddot must be 6 numbers"),
    "inverse_dynamics: huge rates overflow": (_inv(xdot=[1e200] * 6), InputError, "is not finite"),
    "rhs: state of 6": (lambda task: task.rhs(0.0, X0), InputError, "y must be 12 numbers"),
    "rhs: state with nan names y[8]": (lambda task: task.rhs(0.0, X0 + [0, 0, NAN, 0, 0, 0]), InputError, "y[8]"),
    "rhs: time nan": (lambda task: task.rhs(NAN, X0 + [0] * 6), InputError, "t must be finite"),
    "accelerations: forces of 5 (was a matmul mismatch)": (lambda task: task.accelerations(0.0, X0 + [0] * 6, [1.0] * 5),
                                                           InputError, "forces must be 6 numbers"),
    "initial_state: xdot0 of 3": (lambda task: task.initial_state(X0, [0, 0, 1]), PoseError, "xdot0 must be 6"),
    "kinematics: ik of 5": (lambda task: ik(task.params, X0[:5]), KinematicsError, "shape"),
    "kinematics: ik overflow is an error, not NaN": (lambda task: ik(task.params, [0, 0, 1e200, 0, 0, 0]),
                                                     KinematicsError, "ik overflows"),
    "kinematics: leg_jacobian at c = 1e154": (lambda task: leg_jacobian(task.params, [0, 0, 1.1, 1e154, 1e154, 0]),
                                              KinematicsError, "leg_jacobian overflows"),
    "kinematics: ik_velocity overflow names the sample": (
        lambda task: ik_velocity(task.params, [X0, X0], [[0] * 6, [1e308] * 6]), KinematicsError, "sample 1:"),
    "control: forces at a nan pose": (lambda task: ComputedTorque(task, circle()).forces(0.0, [NAN, 0, 1, 0, 0, 0],
                                                                                        np.zeros(6)),
                                      KinematicsError, "x[0] (x) must be finite"),
    "control: forces with xdot of 5": (lambda task: ComputedTorque(task, circle()).forces(0.0, X0, np.zeros(5)),
                                       PoseError, "xdot must be 6 numbers"),
    "control: tracking samples 1.5": (lambda task: simulate_tracking(ComputedTorque(task, circle()), X0, samples=1.5),
                                      InputError, "samples must be a whole number >= 1"),
    "control: tracking rtol nan": (lambda task: simulate_tracking(ComputedTorque(task, circle()), X0, rtol=NAN),
                                   InputError, "rtol must be finite"),
    "integrators: rkf45 atol nan": (lambda task: rkf45(lambda t, y: -y, (0, 1), [1.0], atol=NAN), ValueError,
                                    "atol must be finite"),
    "integrators: dop853 rtol below precision": (lambda task: dop853(lambda t, y: -y, (0, 1), [1.0], rtol=1e-300,
                                                                     atol=1e-300), ValueError, "double precision"),
}


@pytest.mark.filterwarnings("ignore::RuntimeWarning")        # numpy's overflow on the way to the refusal
@pytest.mark.parametrize("case", list(API_CASES), ids=list(API_CASES))
def test_bad_input_is_refused_naming_the_argument(case, task):
    call, error, fragment = API_CASES[case]
    with pytest.raises(error) as info:
        call(task)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_valid_input_is_unchanged(task):
    """The checks return what the numerics used before: same trajectory from lists, tuples or arrays."""
    a = pmdyn.simulate(X0, [0.1, 0, 0, 0, 0.05, 0], t_end=0.2, samples=2)
    b = pmdyn.simulate(np.array(X0), (0.1, 0, 0, 0, 0.05, 0), t_end=0.2, samples=2.0)
    assert np.array_equal(a.state, b.state) and a.status == "ok"
    y = task.initial_state(X0)
    assert np.array_equal(task.rhs(0.0, y), task.rhs_unchecked(0.0, y))
    f1, q1 = task.inverse_dynamics(None, X0, [0] * 6, [0, 0, 1.0, 0, 0, 0])
    f2, q2 = task.inverse_unchecked(None, y, np.array([0, 0, 1.0, 0, 0, 0]))
    assert np.array_equal(f1, f2) and np.array_equal(q1, q2)


# ---- stall detection: hopeless integrations stop early, with the reason --------------------------------
def test_a_run_that_cannot_progress_stops_early_with_the_reason():
    t0 = time.perf_counter()
    with pytest.raises(IntegrationError) as info:       # took 215 s to max_steps = 1000000 before
        pmdyn.simulate([0, 0, 1.1, 1e8, 0, 0])
    err = info.value
    assert time.perf_counter() - t0 < 60
    assert "no progress" in str(err) and "max_steps" in str(err) and "rtol = 1e-06" in str(err)
    assert err.time is not None and err.step > 0 and err.tolerance == (1e-6, 1e-6)
    assert err.partial is not None and err.partial.status == "stopped"


def test_a_collapsing_step_size_stops_the_integration(monkeypatch):
    # y' = 1 / (1 - t)^2 blows up at t = 1: the step size collapses on the way (and stays collapsed for more
    # than COLLAPSE_STEPS, lowered here to keep the test short)
    monkeypatch.setattr(integrators, "COLLAPSE_STEPS", 2000)

    def blow_up(t, y):
        return np.array([1.0 / (1.0 - t) ** 2])

    with pytest.raises(IntegrationError, match="step size underflow at t = 0.99999") as info:   # GSL's own test
        rkf45(blow_up, (0.0, 2.0), [0.0], t_eval=[2.0])
    assert info.value.partial is not None
    with pytest.raises(IntegrationError, match=r"step size collapsed to h = .* at t = 0\.99999.*rtol = 1e-12") as info:
        dop853(blow_up, (0.0, 2.0), [0.0], t_eval=[2.0])
    err = info.value
    assert 0.999 < err.time < 1.0 and err.step < 2e-12 and err.tolerance == (1e-12, 1e-12)


def test_the_watch_is_conservative():
    """A stiff but valid problem takes thousands of steps and is not stopped."""
    sol = rkf45(lambda t, y: np.array([-2000.0 * (y[0] - math.cos(t))]), (0.0, 10.0), [0.0], rtol=1e-8, atol=1e-8)
    assert sol.success and sol.nsteps > integrators.WATCH_EVERY


class _Terminal:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


@pytest.mark.parametrize("tty", [True, False], ids=["terminal", "file"])
def test_progress_line_only_on_a_terminal(tty, monkeypatch):
    monkeypatch.delenv("PMDYN_PROGRESS", raising=False)
    stream = _Terminal(tty)
    tick = ticker("rkf45: integrating", every=0.0, after=0.0, stream=stream)
    tick("1000 steps, t = 0.25 of 1 s")
    tick("2000 steps, t = 0.5 of 1 s")
    tick.close()
    if tty:
        assert stream.text.startswith("\rpmdyn: rkf45: integrating: 1000 steps, t = 0.25 of 1 s")
        assert "2000 steps" in stream.text and stream.text.endswith("\r") and "\n" not in stream.text
    else:
        assert stream.text == ""


# ---- output files: checked before computing, written atomically ----------------------------------------
def _traj(status="ok", message="reached the last output time"):
    t = np.linspace(0, 0.1, 3)
    z = np.zeros((3, 6))
    return Trajectory(t, z + 1.0, z + 1.2, np.full(3, 297.0), np.zeros((3, 12)), "ecs-task", "rkf45", status,
                      message, settings={"samples": 4})


def test_a_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    out = tmp_path / "a.csv"
    _traj().to_csv(out)
    good = out.read_bytes()

    def half_then_fail(self, fh):                         # like a write hitting `ulimit -f`
        fh.write("t,x,y\n0.0,")
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(Trajectory, "write_csv", half_then_fail)
    with pytest.raises(OSError, match="File too large"):
        _traj().to_csv(out)
    assert out.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.csv.json"]   # no temporary file left


def test_atomic_write_keeps_the_file_mode(tmp_path):
    out = tmp_path / "p.json"
    out.write_text("old")
    out.chmod(0o640)
    write_atomic(out, lambda fh: fh.write("new"))
    assert out.read_text() == "new" and (out.stat().st_mode & 0o777) == 0o640


def _three_readers(path):
    """The rows of a CSV as read by csv.DictReader, numpy.genfromtxt(names=True) and pandas.read_csv, each with
    its default options (pandas skipped, saying why, where it is not installed)."""
    import csv
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    table = np.genfromtxt(path, delimiter=",", names=True)
    try:
        import pandas
    except ImportError:                                   # pragma: no cover - pandas is pinned in requirements.txt
        frame = None
    else:
        frame = pandas.read_csv(path)
    return rows, table, frame


def _check_plain(path, n_rows, columns):
    rows, table, frame = _three_readers(path)
    assert len(rows) == n_rows and list(rows[0]) == columns
    assert table.shape == (n_rows,) and list(table.dtype.names) == columns
    assert np.isfinite(table["t"]).all() and not np.isnan(table.view((float, len(columns)))).any()
    if frame is None:
        pytest.skip("pandas is not installed: pandas.read_csv not checked")
    assert list(frame.columns) == columns and frame.shape == (n_rows, len(columns))
    assert (frame["t"].to_numpy() == table["t"]).all()


def test_partial_csv_is_plain_and_its_provenance_says_why(tmp_path):
    out = tmp_path / "p.csv"
    _traj("interrupted", "rkf45: interrupted at t = 0.1").to_csv(out)
    assert out.read_text().splitlines()[0].startswith("t,x,y,z")
    assert len(read_csv(out)["t"]) == 3
    record = json.loads((tmp_path / "p.csv.json").read_text())
    assert record["status"] == "interrupted" and record["stop_reason"] == "rkf45: interrupted at t = 0.1"
    assert record["rows"] == 3 and record["rows_requested"] == 5 and record["versions"]["numpy"]
    _check_plain(out, 3, csv_header("srspm"))


def test_the_readme_stopped_run_reads_in_every_reader(tmp_path, capsys, monkeypatch):
    """The README's ecs-actuator free fall stops at the singular pose near t = 0.488 s: exit 1, a plain CSV of
    the rows so far that the three readers read, and the stop in its provenance."""
    code, _, err = _main(["simulate", "--formulation", "ecs-actuator", "--x0", "0", "0", "1.1", "0", "0", "0",
                          "-o", "act.csv"], capsys, monkeypatch, tmp_path)
    assert code == 1 and "simulation stopped" in err
    record = json.loads((tmp_path / "act.csv.json").read_text())
    assert record["status"] == "stopped" and "condition number" in record["stop_reason"]
    assert record["command"][:2] == ["pmdyn", "simulate"] and record["parameters"]["sha256"]
    assert 0.45 < record["t_last"] < 0.5 and record["rows"] < record["rows_requested"]
    _check_plain(tmp_path / "act.csv", record["rows"], record["columns"])


@pytest.mark.parametrize("path,fragment", [("missing/a.csv", "does not exist"), ("", "is a folder"),
                                           (".", "is a folder")])
def test_output_paths_are_checked_before_computing(tmp_path, path, fragment):
    with pytest.raises(InputError, match=fragment):
        check_output(path if path in ("", ".") else tmp_path / path)


# ---- the command line: exit codes, messages, nothing lost ------------------------------------------------
def _main(args, capsys, monkeypatch, cwd):
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("PMDYN_PROGRESS", "0")
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


SIM = ["simulate", "--x0", "0", "0", "1.1", "0.1", "0", "0", "--t-end", "0.1", "--samples", "2"]
CLI_CASES = {
    "rtol inf (was 2338 J, exit 0)": (SIM + ["--rtol", "inf", "-o", "a.csv"], 2, "rtol must be finite"),
    "atol nan, dop853 (was 'KinematicsError at t = nan')": (SIM + ["--method", "dop853", "--atol", "nan", "-o", "a.csv"],
                                                             2, "atol must be finite"),
    "xdot0 nan names xdot0[2] (was 'y0 component 8')": (SIM + ["--xdot0", "0", "0", "nan", "0", "0", "0", "-o", "a.csv"],
                                                        2, "xdot0[2]"),
    "dt with rkf45 (was ignored)": (SIM + ["--dt", "0.01", "-o", "a.csv"], 2, "dt applies only to method 'rk4'"),
    "missing folder (was [Errno 2] after the run)": (SIM + ["-o", "nodir/a.csv"], 2, "'nodir' does not exist"),
    "tolerance below precision (was 66 s)": (SIM + ["--rtol", "1e-300", "--atol", "1e-300", "-o", "a.csv"], 2,
                                             "double precision"),
    "bad JSON names the file": (SIM + ["--params", "bad.json", "-o", "a.csv"], 2, "bad.json: SRSPM parameter JSON"),
    "samples 2.7": (SIM + ["--samples", "2.7", "-o", "a.csv"], 2, "--samples must be a whole number >= 1, got 2.7"),
    "t-end -1, worded as the library does": (SIM[:-4] + ["--t-end", "-1", "-o", "a.csv"], 2,
                                              "--t-end must be > 0 s, got -1.0"),
}


@pytest.mark.parametrize("case", list(CLI_CASES), ids=list(CLI_CASES))
def test_cli_bad_input_exits_2_with_a_message(case, tmp_path, capsys, monkeypatch):
    args, code, fragment = CLI_CASES[case]
    (tmp_path / "bad.json").write_text('{"x": ')
    t0 = time.perf_counter()
    got, _, err = _main(args, capsys, monkeypatch, tmp_path)   # the parser's validators and the library's alike
    assert got == code and fragment in err, err
    assert "Traceback" not in err and not (tmp_path / "a.csv").exists()
    assert time.perf_counter() - t0 < 30                  # refused before any integration


def test_cli_dash_writes_csv_to_stdout(tmp_path, capsys, monkeypatch):
    code, out, err = _main(SIM + ["-o", "-"], capsys, monkeypatch, tmp_path)
    assert code == 0 and out.splitlines()[0].startswith("t,x,y,z") and len(out.splitlines()) == 4
    assert not (tmp_path / "-").exists() and "standard output" in err


def test_cli_stopped_run_reports_the_stop_even_if_the_write_fails(tmp_path, capsys, monkeypatch):
    partial = _traj("stopped", "J_eta is singular at t = 0.488 s: condition number 1.2e12")

    def stopped(*args, **kwargs):
        raise SimulationError(partial.message, partial=partial)

    def failing(self, fh):
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(sys.modules["pmdyn.simulation.simulate"], "simulate", stopped)
    monkeypatch.setattr(Trajectory, "write_csv", failing)
    code, _, err = _main(SIM + ["-o", "a.csv"], capsys, monkeypatch, tmp_path)
    assert code == 1                                      # a stopped run, not bad input (was exit 2)
    assert "condition number" in err and "could not write the 3 samples" in err and "File too large" in err
    assert not (tmp_path / "a.csv").exists()


def test_cli_failed_final_write_keeps_the_previous_file(tmp_path, capsys, monkeypatch):
    (tmp_path / "a.csv").write_text("previous\n")

    def failing(self, fh):
        fh.write("t,x")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Trajectory, "write_csv", failing)
    code, _, err = _main(SIM + ["-o", "a.csv"], capsys, monkeypatch, tmp_path)
    assert code == 2 and "could not write the 3 samples to a.csv" in err and "No space left" in err
    assert (tmp_path / "a.csv").read_text() == "previous\n" and [p.name for p in tmp_path.iterdir()] == ["a.csv"]
    # (the provenance is written after the table, so a failed table leaves no provenance either)


def _default_sigint():
    """Run in the child before exec: SIGINT back to its default action.

    A child inherits an ignored SIGINT (a background job of a non-interactive shell, e.g. ``.ci/run &``),
    and Python installs its KeyboardInterrupt handler only when SIGINT is not ignored at start-up: the
    interrupt below would then be lost and the run go on to its end. ``restore_signals`` resets only the signals
    Python itself ignores (SIGPIPE, SIGXFSZ), so the disposition is set here explicitly.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_a_child_gets_the_default_sigint_even_when_ours_is_ignored():
    """The helper above does what the Ctrl-C test needs, however the test run was started."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        probe = [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)"]
        inherited = subprocess.run(probe, capture_output=True, text=True, check=True).stdout.strip()
        restored = subprocess.run(probe, capture_output=True, text=True, check=True,
                                  preexec_fn=_default_sigint).stdout.strip()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert inherited == "True", "an ignored SIGINT is inherited (else this check proves nothing)"
    assert restored == "False", "the child still ignores SIGINT: Ctrl-C would not interrupt it"


def test_cli_ctrl_c_writes_the_samples_so_far_and_exits_130(tmp_path):
    """A real interrupt (SIGINT) of a run in progress, on a terminal: one line, the samples marked partial."""
    out = tmp_path / "run.csv"
    env = dict(os.environ, PYTHONPATH=str(TOP / "src"))
    env.pop("PMDYN_PROGRESS", None)
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "pmdyn.cli", "simulate", "--formulation", "ecs-task",
                             "--x0", *map(str, X0), "--method", "rk4", "--dt", "2e-6", "--t-end", "1",
                             "--samples", "1000", "-o", str(out)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave, env=env, cwd=tmp_path,
                            preexec_fn=_default_sigint)
    os.close(slave)
    text = b""
    deadline = time.time() + 120
    try:
        while b"integrating" not in text and time.time() < deadline and proc.poll() is None:
            if select.select([master], [], [], 0.2)[0]:
                text += os.read(master, 4096)
        assert b"integrating" in text, text               # the progress line: steps and simulated time
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        while select.select([master], [], [], 0.2)[0]:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            text += chunk
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    lines = [ln for ln in text.decode().replace("\r\n", "\n").split("\n") if ln.strip()]
    assert proc.returncode == 130, text
    assert len(lines) == 1 and "interrupted" in lines[0] and "status interrupted" in lines[0], lines
    assert "Traceback" not in text.decode()
    assert out.read_text().startswith("t,x,y,z")
    assert json.loads((tmp_path / "run.csv.json").read_text())["status"] == "interrupted"
    data = read_csv(out)
    assert len(data["t"]) >= 2 and np.all(np.diff(data["t"]) > 0) and data["t"][-1] < 1.0


def test_api_interrupt_keeps_the_partial_trajectory(monkeypatch):
    calls = [0]
    form = make_formulation("ecs-task")
    real = type(form).rhs_unchecked

    def interrupted_later(self, t, y):
        calls[0] += 1
        if calls[0] == 400:
            raise KeyboardInterrupt
        return real(self, t, y)

    monkeypatch.setattr(type(form), "rhs_unchecked", interrupted_later)
    # the Python integrator (GSL's driver in C calls the compiled right-hand side without Python in between)
    monkeypatch.setattr(sys.modules["pmdyn.simulation.simulate"], "in_gsl", lambda form: False)
    with pytest.raises(Interrupted) as info:
        pmdyn.simulate(X0, t_end=1.0, samples=100)
    traj = info.value.partial
    assert isinstance(info.value, KeyboardInterrupt) and traj.status == "interrupted"
    assert 1 < len(traj.t) < 101 and traj.pose.shape == (len(traj.t), 6)


def test_a_failing_compiler_for_the_reduced_rhs_falls_back_to_the_numpy_path(task, monkeypatch):
    from pmdyn.codegen import kernel, reduced
    from pmdyn.errors import CompilerError
    from pmdyn.mechanisms.srspm.specification import reduced_task_kernel

    def failing(*args, **kwargs):
        raise CompilerError("compiling the reduced right-hand side failed (cc exit status 1):\ncc: internal error")

    monkeypatch.setattr(kernel, "_BROKEN", {})
    monkeypatch.setattr(kernel, "_NOTICES", set())
    monkeypatch.setattr(reduced.cache, "load", failing)
    with pytest.warns(PmdynWarning, match="failed .*cc: internal error.*numpy path"):
        fast = reduced_task_kernel(task.model, task.projection, cond_limit=0.5e12)   # a new key: generated
    assert fast is None


# ---- the cache heals: each case in a child process with a private cache ---------------------------------
_CHILD = textwrap.dedent("""
    import sys, warnings
    sys.path.insert(0, {tests!r})
    from test_engine import _pendulum
    from pmdyn.codegen.model import Model
    warnings.simplefilter("always")
    m = Model(_pendulum(-1))
    print("G", m.evaluate([0.4], [0.0], None, [9.81, 1.0, 2.0]).G[0], m.kernel.kind, flush=True)
""")
G_EXPECTED = 2.0 * 9.81 * math.cos(0.4)


def _child(cache_dir, **env_extra):
    env = dict(os.environ, PMDYN_CACHE_DIR=str(cache_dir), PMDYN_PROGRESS="0", PYTHONPATH=str(TOP / "src"))
    env.update(env_extra)
    res = subprocess.run([sys.executable, "-c", _CHILD.format(tests=str(TOP / "tests"))], env=env,
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("G ")), None)
    return res, (float(line.split()[1]), line.split()[2]) if line else (None, None)


def _entries(cache_dir):
    # the kernels' entries (the cache also keeps the pendulum's derivation, which loading them does not read)
    return [d for d in Path(cache_dir).iterdir() if d.is_dir() and (d / "meta.json").is_file()
            and (d / "kernel.so").is_file()]


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A private cache with the pendulum's three C kernels (built once; each test corrupts a copy)."""
    d = tmp_path_factory.mktemp("warm-cache")
    res, (G, kind) = _child(d)
    assert res.returncode == 0 and kind == "c", res.stderr
    return d


def _flip_byte(p: Path):
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0xFF
    p.write_bytes(bytes(data))


CORRUPTIONS = {
    "truncated .so (was 'file too short' forever)": lambda e: (e / "kernel.so").write_bytes((e / "kernel.so").read_bytes()[:100]),
    "flipped byte in .so (was SIGILL, exit 132)": lambda e: _flip_byte(e / "kernel.so"),
    "garbage meta.json (was 'Expecting value')": lambda e: (e / "meta.json").write_text("garbage"),
    "missing .so": lambda e: (e / "kernel.so").unlink(),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS), ids=list(CORRUPTIONS))
def test_a_corrupt_cache_entry_is_rebuilt_once_with_a_notice(case, warm_cache, tmp_path):
    d = tmp_path / "cache"
    shutil.copytree(warm_cache, d)
    for entry in _entries(d):
        CORRUPTIONS[case](entry)
    res, (G, kind) = _child(d)
    assert res.returncode == 0, res.stderr                # never a crash of the interpreter
    assert G == pytest.approx(G_EXPECTED, rel=1e-12) and kind == "c"
    assert res.stderr.count("PmdynWarning") == 3 and "rebuilding it" in res.stderr
    if case == next(iter(CORRUPTIONS)):                   # healed: the next run is silent (checked once: each
        res2, (G2, _) = _child(d)                         # child process costs seconds)
        assert res2.returncode == 0 and "PmdynWarning" not in res2.stderr and G2 == G


def test_a_failing_compiler_falls_back_to_python_with_a_notice(tmp_path):
    res, (G, kind) = _child(tmp_path, CC=shutil.which("false") or "/bin/false")
    assert res.returncode == 0, res.stderr
    assert kind == "python" and G == pytest.approx(G_EXPECTED, rel=1e-12)
    assert res.stderr.count("PmdynWarning") == 1 and "failed" in res.stderr and "pure-Python" in res.stderr
    assert "Traceback" not in res.stderr


def test_no_compiler_says_so_and_how_much_slower(tmp_path):
    empty = tmp_path / "bin"
    empty.mkdir()
    env = {"PATH": str(empty), "CC": ""}
    res, (G, kind) = _child(tmp_path / "cache", **env)
    assert res.returncode == 0, res.stderr
    assert kind == "python" and G == pytest.approx(G_EXPECTED, rel=1e-12)
    assert res.stderr.count("PmdynWarning") == 1 and "no C compiler found" in res.stderr and "slower" in res.stderr


def test_a_read_only_cold_cache_falls_back_to_a_temporary_one(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    immutable = os.geteuid() == 0 and shutil.which("chattr") is not None
    if immutable:                                         # root ignores permission bits
        if subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode != 0:
            pytest.skip("cannot make a read-only directory here (chattr +i failed)")
    else:
        ro.chmod(0o555)
    try:
        res, (G, kind) = _child(ro)
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(ro)], check=True)
        else:
            ro.chmod(0o755)
    assert res.returncode == 0, res.stderr
    assert G == pytest.approx(G_EXPECTED, rel=1e-12) and kind == "c"
    assert "cannot be written" in res.stderr and "PMDYN_CACHE_DIR" in res.stderr
    assert res.stderr.count("PmdynWarning") == 1 and not list(ro.iterdir())


def test_cache_load_rebuilds_once_then_names_the_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("PMDYN_CACHE_DIR", str(tmp_path))
    builds = []

    def build(tmp):
        builds.append(1)
        (tmp / "x.bin").write_bytes(b"abc")
        return {"name": "x"}

    def broken(entry, meta):
        raise OSError("cannot load")

    with pytest.warns(PmdynWarning, match="rebuilding it"), pytest.raises(CacheError, match="cannot be loaded either"):
        cache.load("k" * 64, build, broken, "test artefact")
    assert len(builds) == 2
    assert cache.load("k" * 64, build, lambda e, m: m["checksums"], "test artefact") == {
        "x.bin": "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"}


# ---- property: whatever arrays come in, no NaN goes out and only pmdyn's errors are raised ---------------

EXTREMES = st.sampled_from([0.0, -0.0, 1.0, -1.0, 1.1, 0.3, 1e-300, 5e-324, 1e8, -1e8, 1e300, -1e300, 1.8e308,
                            NAN, INF, -INF])
ELEMENT = st.one_of(EXTREMES, st.floats(-2.0, 2.0), st.floats(allow_nan=True, allow_infinity=True))
SHAPES = st.one_of(st.just((6,)), st.just((12,)), hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=7))


def arrays(shape=SHAPES):
    return hnp.arrays(np.float64, shape, elements=ELEMENT)


def near_home():
    """Mostly valid poses around the home pose, with some entries replaced by extremes."""
    base = hnp.arrays(np.float64, (6,), elements=st.floats(-0.1, 0.1)).map(lambda v: v + np.array(X0))
    return st.one_of(base, base.flatmap(lambda v: st.tuples(st.integers(0, 5), EXTREMES).map(
        lambda ie: np.where(np.arange(6) == ie[0], ie[1], v))), arrays())


def _no_nan_out(call):
    try:
        out = call()
    except PmdynError:
        return
    for arr in out if isinstance(out, tuple) else (out,):
        assert np.all(np.isfinite(arr)), out


PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@PROPERTY
@given(x=near_home(), xdot=arrays(), xddot=arrays())
def test_property_inverse_dynamics_never_returns_nan(task, x, xdot, xddot):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # overflow on the way to a refused result is fine
        _no_nan_out(lambda: task.inverse_dynamics(None, x, xdot, xddot))


@PROPERTY
@given(x=near_home(), xdot=arrays(), t=st.one_of(EXTREMES, st.floats(0, 10)))
def test_property_rhs_never_returns_nan(task, x, xdot, t):
    y = np.concatenate([np.ravel(x)[:6], np.ravel(xdot)[:6]]) if np.size(x) >= 6 and np.size(xdot) >= 6 else x
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _no_nan_out(lambda: task.rhs(t, y))
        _no_nan_out(lambda: task.accelerations(t, y)[0])


KIN_SHAPES = st.one_of(st.just((6,)), st.just((3, 6)), hnp.array_shapes(min_dims=0, max_dims=3, max_side=7))


@PROPERTY
@given(data=st.data())
def test_property_kinematics_and_control_never_return_nan(task, data):
    x = data.draw(st.one_of(near_home(), arrays(KIN_SHAPES)), label="x")
    shape = np.shape(x) if data.draw(st.booleans(), label="same shape") else data.draw(KIN_SHAPES, label="shape")
    xdot, xddot = (data.draw(arrays(st.just(shape)), label=n) for n in ("xdot", "xddot"))
    P = task.params
    ctl = ComputedTorque(task, circle())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for call in (lambda: ik(P, x), lambda: ik_velocity(P, x, xdot), lambda: ik_acceleration(P, x, xdot, xddot),
                     lambda: leg_jacobian(P, x), lambda: ctl.forces(0.1, x, xdot)):
            _no_nan_out(call)


OPTION = st.sampled_from([NAN, INF, -INF, -1.0, 0.0, 1e-300, 1e-3, 2.7, True, "1", None, 1e300])


@settings(max_examples=100, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(x0=near_home().filter(lambda v: np.shape(v) != (6,) or not np.any(np.abs(np.asarray(v)[3:]) == 1e8)),
       xdot0=st.one_of(st.none(), arrays()), t_end=st.one_of(st.just(1e-3), OPTION),
       samples=st.one_of(st.integers(-2, 3), OPTION), method=st.sampled_from(["rkf45", "dop853", "rk4", "euler"]),
       rtol=st.one_of(st.just(1e-6), OPTION), atol=st.one_of(st.just(1e-6), OPTION),
       dt=st.one_of(st.none(), st.just(1e-4), OPTION), h0=st.one_of(st.none(), OPTION))
def test_property_simulate_never_returns_nan(x0, xdot0, t_end, samples, method, rtol, atol, dt, h0):
    if isinstance(t_end, float) and t_end > 1e-3:
        t_end = 1e-3                                      # keep the valid runs short
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            traj = pmdyn.simulate(x0, xdot0, t_end=t_end, samples=samples, method=method, rtol=rtol, atol=atol,
                                  dt=dt, h0=h0)
        except PmdynError:
            return
    for arr in (traj.t, traj.pose, traj.legs, traj.energy, traj.state):
        assert np.all(np.isfinite(arr))


@PROPERTY
@given(value=st.one_of(arrays(), EXTREMES, st.text(max_size=3), st.none(), st.lists(ELEMENT, max_size=8)),
       n=st.integers(0, 13))
def test_property_the_validation_layer_returns_finite_or_raises_input_error(value, n):
    try:
        v = validation.vector(value, "v", n)
    except InputError:
        pass
    else:
        assert v.shape == (n,) and np.all(np.isfinite(v))
    for fn in (lambda: validation.number(value, "v"), lambda: validation.count(value, "v"),
               lambda: validation.tolerances(value, 1e-6)):
        try:
            out = fn()
        except InputError:
            continue
        assert all(math.isfinite(o) for o in (out if isinstance(out, tuple) else (out,)))
