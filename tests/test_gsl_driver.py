"""GSL's own rkf45 driver in C (pmdyn.codegen.driver, pmdyn.simulation.compiled) against the Python port
pmdyn.ode.rkf45 and against the numpy path: same step sequence, same outputs, same errors."""

import re
import sys

import numpy as np
import pytest

from pmdyn.codegen import driver
from pmdyn.errors import KinematicsError, SimulationError, SingularityError
from pmdyn.kinematics.tracking import ILL_CONDITIONED
from pmdyn.ode import rkf45
from pmdyn.simulation import compiled, make_formulation, simulate

SRSPM_HOME = [0, 0, 1.1, 0, 0, 0]
SIX_RSS_HOME = [0, 0, 0.3, 0, 0, 0]

needs_gsl = pytest.mark.skipif(driver.library() is None, reason=f"no GSL driver: {driver.unavailable()}")
pytestmark = needs_gsl


def _python_path(monkeypatch):
    """simulate() with the same compiled right-hand side but the Python integrator and numpy samples."""
    monkeypatch.setattr(sys.modules["pmdyn.simulation.simulate"], "in_gsl", lambda form: False)


FORCES = [40.0, -30.0, 25.0, 10.0, -20.0, 35.0]
CASES = [("srspm", "ecs-task", SRSPM_HOME, 1.0, None), ("srspm", "ecs-task", SRSPM_HOME, 0.5, FORCES),
         ("six-rss", "ecs-task", SIX_RSS_HOME, 0.2, None),
         ("six-rss", "ecs-task", SIX_RSS_HOME, 0.2, [0.3, -0.2, 0.1, 0.25, -0.15, 0.05]),
         ("srspm", "ecs-actuator", SRSPM_HOME, 0.3, None), ("srspm", "ecs-actuator", SRSPM_HOME, 0.2, FORCES),
         ("srspm", "actuator", SRSPM_HOME, 0.3, None), ("srspm", "configuration", SRSPM_HOME, 0.5, None),
         ("srspm", "task", SRSPM_HOME, 0.5, None)]


@pytest.mark.parametrize("model, formulation, x0, t_end, inputs", CASES,
                         ids=["srspm-free", "srspm-forced", "6rss-free", "6rss-forced", "srspm-act-free",
                              "srspm-act-forced", "actuator-free", "configuration-free", "task-free"])
def test_c_driver_equals_the_python_rkf45_and_the_numpy_path(model, formulation, x0, t_end, inputs, monkeypatch):
    kw = dict(model=model, formulation=formulation, t_end=t_end, samples=50, rtol=1e-6, atol=1e-6, inputs=inputs)
    form = make_formulation(formulation, model=model)
    form.initial_state(x0)
    assert compiled.available(form)
    c = simulate(x0, **kw)
    ref = simulate(x0, compiled=False, **kw)                 # numpy right-hand side, Python rkf45, numpy samples
    with monkeypatch.context() as m:
        _python_path(m)
        py = simulate(x0, **kw)                              # compiled right-hand side, Python rkf45
    for other in (py, ref) if formulation == "ecs-task" else (ref,):
        assert (c.nfev, c.nsteps, c.nrejected) == (other.nfev, other.nsteps, other.nrejected)
        assert np.abs(c.state - other.state).max() < 1e-10
        assert np.abs(c.pose - other.pose).max() < 1e-10
        assert np.abs(c.legs - other.legs).max() < 1e-10
        assert np.abs(c.energy - other.energy).max() < 1e-10 * max(1.0, np.abs(other.energy).max())
    assert c.nfev == 1 + 6 * (c.nsteps + c.nrejected)        # GSL 2.x: dydt_out reused as the next k1
    if inputs is None:                                       # a free fall moves: the test can fail
        assert c.pose[-1, 2] < x0[2] - 0.01


@pytest.mark.parametrize("formulation", ["actuator", "configuration", "task"])
def test_classical_forced_run_in_c_equals_the_numpy_path(formulation):
    # the classical formulations take no inputs in simulate(): their leg forces are set on the object
    T = np.linspace(0, 0.2, 21)
    runs = []
    for in_c in (True, False):
        form = make_formulation(formulation)
        form.forces[:] = FORCES
        y0 = form.initial_state(SRSPM_HOME)
        if in_c:
            sol, out = compiled.integrate(form, y0, T, rtol=1e-6, atol=1e-6, h0=1e-6)
            assert out.shape == (21, 13)
        else:
            sol = rkf45(form.rhs_unchecked, (0.0, 0.2), y0, t_eval=T, rtol=1e-6, atol=1e-6, h0=1e-6)
        runs.append(sol)
    c, ref = runs
    assert c.nfev == ref.nfev and np.abs(c.y - ref.y).max() < 1e-10
    free = make_formulation(formulation)
    y0 = free.initial_state(SRSPM_HOME)
    fall, _ = compiled.integrate(free, y0, T, rtol=1e-6, atol=1e-6, h0=1e-6)
    assert np.abs(fall.y - c.y).max() > 1e-6                 # the forces act: the test can fail


def test_driver_counts_calls_like_gsl_and_the_python_port():
    form = make_formulation("ecs-task")
    y0 = form.initial_state(SRSPM_HOME)
    T = np.linspace(0, 0.3, 11)
    sol, out = compiled.integrate(form, y0, T, rtol=0.0, atol=1e-6, h0=1e-6)
    calls = []

    def f(t, y):
        calls.append(t)
        return form.rhs_unchecked(t, y)

    ref = rkf45(f, (0.0, 0.3), y0, t_eval=T, rtol=0.0, atol=1e-6, h0=1e-6)
    assert sol.nfev == ref.nfev == len(calls)
    assert np.abs(sol.y - ref.y).max() < 1e-10
    assert out.shape == (11, 13) and np.abs(out[:, :6] - sol.y[:, :6]).max() == 0.0


def test_a_failure_in_c_raises_the_named_error_at_the_same_time_and_state(monkeypatch):
    # the 6-RSS falls out of its workspace at t ~ 0.59 s: a leg cannot reach the pose (KinematicsError). The fall
    # from the home pose is symmetric (the couplers' spin free), so every leg reaches its edge at the same step;
    # both paths must name the same one
    kw = dict(model="six-rss", t_end=1.0, samples=100)
    with pytest.raises(SimulationError) as c:
        simulate(SIX_RSS_HOME, **kw)
    with monkeypatch.context() as m:
        _python_path(m)
        with pytest.raises(SimulationError) as py:
            simulate(SIX_RSS_HOME, **kw)
    assert isinstance(c.value.cause, KinematicsError) and isinstance(py.value.cause, KinematicsError)
    times = [float(re.search(r"raised KinematicsError at t = ([-0-9.e]+)", str(e.value)).group(1)) for e in (c, py)]
    assert abs(times[0] - times[1]) < 1e-10 and 0.5 < times[0] < 0.7
    legs = [re.search(r"leg (\d) cannot reach the pose", str(e.value)) for e in (c, py)]
    assert all(legs) and legs[0].group(1) == legs[1].group(1)
    a, b = c.value.partial, py.value.partial
    assert a.status == b.status == "stopped" and len(a.t) == len(b.t) > 50
    assert np.abs(a.state - b.state).max() < 1e-10 and np.abs(a.energy - b.energy).max() < 1e-9
    assert (a.nfev, a.nsteps, a.nrejected) == (b.nfev, b.nsteps, b.nrejected)


def test_a_tracking_failure_in_c_is_the_numpy_paths_error(monkeypatch):
    # ECS -> actuator free fall: the root tracking fails near the singular pose at t ~ 0.4876 s (thesis Sec. 6.1)
    kw = dict(formulation="ecs-actuator", t_end=0.6, samples=100)
    errors = []
    for compiled_path in (True, False):
        with pytest.raises(SimulationError) as exc:
            simulate(SRSPM_HOME, compiled=compiled_path, **kw)
        errors.append(exc.value)
    c, ref = errors
    # the same failure at the same time on both paths. Whether it is worded as a singularity depends on the
    # condition number at the last of the 25 Newton iterates, which wander at the singular pose and so follow
    # round-off (1.3e3 and 3.8e4 have been seen here): each cause must agree with its own condition number
    for err in (c, ref):
        assert "Newton-Raphson root tracking did not converge" in str(err)
        cond = float(str(err.cause).split("condition number ")[1].split(",")[0])
        assert isinstance(err.cause, SingularityError if cond > ILL_CONDITIONED else KinematicsError)
    assert str(c.cause).split(" (max")[0] == str(ref.cause).split(" (max")[0]      # "... at t = 0.48758 s"
    assert len(c.partial.t) == len(ref.partial.t) > 50 and c.partial.nfev == ref.partial.nfev
    assert abs(c.partial.t[-1] - ref.partial.t[-1]) == 0.0
    assert np.abs(c.partial.state - ref.partial.state).max() < 1e-9


def test_step_budget_raises_an_integration_error():
    from pmdyn.errors import IntegrationError
    form = make_formulation("ecs-task")
    y0 = form.initial_state(SRSPM_HOME)
    with pytest.raises(IntegrationError, match="GSL_EMAXITER") as exc:
        compiled.integrate(form, y0, np.linspace(0, 0.5, 3), rtol=1e-10, atol=1e-10, h0=1e-6, max_steps=5)
    assert len(exc.value.partial.t) == 1 and exc.value.partial.samples.shape == (1, 13)


def test_the_c_loop_times_the_right_hand_side():
    form = make_formulation("ecs-task")
    address, ctx = form.driver_rhs()
    y0 = form.initial_state(SRSPM_HOME)
    assert 0.0 < driver.loop_seconds(driver.library(), address, ctx, y0, 100) < 1.0


ACT_CASES = [(0.48, 48, None), (0.2, 40, FORCES)]


@pytest.mark.parametrize("t_end, samples, inputs", ACT_CASES, ids=["free-0.48", "forced"])
def test_ecs_actuator_by_blocks_equals_the_numpy_path_and_the_tracked_c_path(t_end, samples, inputs, monkeypatch):
    # the default compiled ECS -> actuator right-hand side: the pose by Newton on the 6 task coordinates, the
    # compiled ECS -> task right-hand side, thetadd = J xdd + Jdot xd (codegen/actuated.c)
    from pmdyn.formulations.extended import ActuatorSpace
    kw = dict(formulation="ecs-actuator", t_end=t_end, samples=samples, rtol=1e-6, atol=1e-6, inputs=inputs)
    form = make_formulation("ecs-actuator")
    form.initial_state(SRSPM_HOME)
    assert form.driver_rhs()[0] == driver.library().actuated_rhs
    c = simulate(SRSPM_HOME, **kw)
    ref = simulate(SRSPM_HOME, compiled=False, **kw)
    monkeypatch.setattr(ActuatorSpace, "driver_path", "tracked")    # the 18-dim tracking in C, still reachable
    tr = simulate(SRSPM_HOME, **kw)
    assert make_formulation("ecs-actuator").driver_rhs()[0] == driver.library().tracked_rhs
    for other in (ref, tr):
        assert (c.nfev, c.nsteps, c.nrejected) == (other.nfev, other.nsteps, other.nrejected)
        assert np.abs(c.state - other.state).max() < 1e-10
        assert np.abs(c.pose - other.pose).max() < 1e-10
        assert np.abs(c.legs - other.legs).max() < 1e-10
        assert np.abs(c.energy - other.energy).max() < 1e-10 * max(1.0, np.abs(other.energy).max())
    assert c.nfev == 1 + 6 * (c.nsteps + c.nrejected)
    free = simulate(SRSPM_HOME, **dict(kw, inputs=None))
    if inputs is None:
        assert c.pose[-1, 2] < SRSPM_HOME[2] - 0.05          # it falls: the test can fail
    else:
        assert np.abs(free.state - c.state).max() > 1e-4     # the forces act: the test can fail


def test_ecs_actuator_by_blocks_right_hand_side_equals_the_numpy_one():
    form = make_formulation("ecs-actuator")
    form.inputs = FORCES
    x0, xd0 = np.array([0.02, -0.01, 1.05, 0.03, -0.02, 0.04]), np.array([0.1, 0.05, -0.2, 0.3, -0.1, 0.2])
    y = form.initial_state(x0, xd0)
    ref = form.rhs_unchecked(0.0, y)                          # numpy: Newton over the 18 dependent coordinates
    address, ctx = form.driver_rhs()
    ac = form._actuated()
    out = np.zeros_like(y)
    lib = driver.library()
    f = ctypes_rhs(address)
    assert f(y.ctypes.data, out.ctypes.data, ctx.ctypes.data) == 0
    assert np.abs(out - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())
    assert np.abs(ac.guess - x0).max() < 1e-12               # the pose it found (and warm-starts from)
    assert np.abs(ref[6:]).max() > 1.0                       # a state that accelerates: the test can fail
    assert 0.0 < driver.loop_seconds(lib, address, ctx, y, 100) < 1.0
    # a second formulation shares the loaded ECS -> task kernel but not its inputs (each has its own context)
    free = make_formulation("ecs-actuator")
    y_free = free.initial_state(x0, xd0)
    a_free, c_free = free.driver_rhs()
    assert free._actuated().task is ac.task
    out_free = np.zeros_like(y)
    assert f(y_free.ctypes.data, out_free.ctypes.data, c_free.ctypes.data) == 0
    assert np.abs(out_free - free.rhs_unchecked(0.0, y_free)).max() < 1e-10 * max(1.0, np.abs(ref).max())
    assert np.abs(out_free - out).max() > 1e-3
    assert f(y.ctypes.data, out.ctypes.data, ctx.ctypes.data) == 0
    assert np.abs(out - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())


def ctypes_rhs(address):
    import ctypes
    proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
    return proto(address)


def test_ecs_actuator_by_blocks_stops_at_the_singular_pose_like_the_tracked_path():
    # both C paths stop in the same step attempt near the singular pose (t ~ 0.4876 s): the 6-dim Newton on the
    # pose and the 18-dim one on every dependent coordinate do not converge there; the numpy path words the error
    from pmdyn.errors import SingularityError
    T = np.linspace(0, 0.6, 61)
    runs = {}
    for path in ("blocks", "tracked"):
        form = make_formulation("ecs-actuator")
        form.driver_path = path
        y0 = form.initial_state(SRSPM_HOME)
        with pytest.raises(SimulationError) as exc:
            compiled.integrate(form, y0, T, rtol=1e-6, atol=1e-6, h0=1e-6)
        runs[path] = exc.value
    a, b = runs["blocks"], runs["tracked"]
    assert isinstance(a.cause, SingularityError) and isinstance(b.cause, SingularityError)
    assert "Newton-Raphson root tracking did not converge" in str(a)
    ta, tb = (float(re.search(r"at t = ([-0-9.e]+)", str(e)).group(1)) for e in (a, b))
    assert abs(ta - tb) < 1e-9 and 0.48 < ta < 0.49
    assert (a.partial.nfev, a.partial.nsteps) == (b.partial.nfev, b.partial.nsteps)
    assert len(a.partial.t) == len(b.partial.t) == 49
    assert np.abs(a.partial.y - b.partial.y).max() < 1e-9


def test_ecs_actuator_by_blocks_serves_any_specification_with_actuator_kinematics():
    # the 6-RSS (actuated: crank angles) takes the same path: its generated kinematics and ECS -> task kernel
    kw = dict(model="six-rss", formulation="ecs-actuator", t_end=0.2, samples=20, rtol=1e-6, atol=1e-6)
    form = make_formulation("ecs-actuator", model="six-rss")
    form.initial_state(SIX_RSS_HOME)
    assert form.driver_rhs()[0] == driver.library().actuated_rhs
    c = simulate(SIX_RSS_HOME, **kw)
    ref = simulate(SIX_RSS_HOME, compiled=False, **kw)
    assert (c.nfev, c.nsteps, c.nrejected) == (ref.nfev, ref.nsteps, ref.nrejected)
    assert np.abs(c.state - ref.state).max() < 1e-10 and np.abs(c.pose - ref.pose).max() < 1e-10
    assert np.abs(c.energy - ref.energy).max() < 1e-10 * max(1.0, np.abs(ref.energy).max())
    assert np.abs(c.pose[-1] - c.pose[0]).max() > 1e-3       # it moves: the test can fail
