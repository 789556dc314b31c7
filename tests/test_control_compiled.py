"""The compiled control laws and closed loop (issue 15, point 6) against the Python/numpy paths."""

import math

import numpy as np
import pytest

from pmdyn.codegen.kernel import compiler
from pmdyn.control import (ComputedTorque, ModelPredictive, OperationalSpace, circle, perturb, rectangle,
                           run_loop)
from pmdyn.control.compiled import compile_law, model_side
from pmdyn.control.tracking import task_trajectory
from pmdyn.errors import KinematicsError, ParameterError, SingularityError
from pmdyn.formulations.extended import TaskSpace
from pmdyn.mechanisms.srspm.control import FORCE_LIMIT
from pmdyn.mechanisms.six_rss.specification import SixRSSTask
from pmdyn.mechanisms.srspm.specification import ExtendedTask

pytestmark = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")

LAWS = (ComputedTorque, OperationalSpace)


@pytest.fixture(scope="module")
def srspm():
    return ExtendedTask()


def _planar(t):
    w = 2.0
    c = np.array([0.05, -0.05, 0.1])
    a = np.array([0.02, 0.02, 0.05])
    s = np.array([math.sin(w * t), math.cos(w * t), math.sin(w * t)])
    d = np.array([math.cos(w * t), -math.sin(w * t), math.cos(w * t)])
    return c + a * s, a * w * d, -a * w * w * s


def _models():
    return {"srspm": (ExtendedTask, circle()), "six-rss": (SixRSSTask, circle(radius=0.05, height=0.35)),
            "3rpr": (lambda: TaskSpace("3rpr"), task_trajectory("planar", 1.0, _planar))}


def _rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


@pytest.mark.parametrize("model", ["srspm", "six-rss", "3rpr"])
@pytest.mark.parametrize("Law", LAWS, ids=["ctc", "osc"])
def test_step_agrees_with_numpy(model, Law):
    """At sampled states around the reference, the compiled step equals the numpy control law to 1e-10."""
    make, ref = _models()[model]
    task = make()
    ctl = Law(task, ref)
    law = compile_law(ctl)
    assert law is not None
    rng = np.random.default_rng(7)
    n = task.n_indep
    worst = 0.0
    for t in np.linspace(0.0, 0.9, 12):
        x, xd, _ = ref(t)
        x = x + rng.normal(0.0, 2e-3, n)
        xd = xd + rng.normal(0.0, 2e-2, n)
        a, b = law.forces_unchecked(t, x, xd), ctl.forces_unchecked(t, x, xd)
        worst = max(worst, _rel(a, b))
    assert worst < 1e-10


@pytest.mark.parametrize("Law", LAWS, ids=["ctc", "osc"])
def test_step_agrees_with_pure_numpy_model(Law):
    """Also against the controller on the model's numpy path (compiled=False: no generated C at all in the
    inverse dynamics), to rounding of the two evaluation orders."""
    ref = circle()
    ctl = Law(ExtendedTask(compiled=False), ref)
    law = compile_law(Law(ExtendedTask(), ref))
    for t in (0.0, 0.4, 1.3):
        x, xd, _ = ref(t)
        x = x + 1e-3
        assert _rel(law.forces_unchecked(t, x, xd), ctl.forces_unchecked(t, x, xd)) < 1e-10


def _pair(ctl, **kw):
    a = run_loop(ctl, compiled=True, **kw)
    b = run_loop(ctl, compiled=False, **kw)
    return a, b


@pytest.mark.parametrize("Law", LAWS, ids=["ctc", "osc"])
def test_loop_equals_python_ideal(srspm, Law):
    a, b = _pair(Law(srspm, circle()), t_end=0.6)
    assert a.t.shape == b.t.shape
    assert np.abs(a.pose - b.pose).max() < 1e-9 and np.abs(a.velocity - b.velocity).max() < 1e-9
    assert _rel(a.forces, b.forces) < 1e-9 and _rel(a.demand, b.demand) < 1e-9
    assert np.array_equal(a.desired, b.desired) or np.abs(a.desired - b.desired).max() < 1e-12
    assert np.isfinite(a.solve_s).all() and np.isnan(a.cpu_s).all()


@pytest.mark.parametrize("Law", LAWS, ids=["ctc", "osc"])
def test_loop_equals_python_realistic(srspm, Law):
    """Delay, noise from the seed, saturation (the 2 s square saturates), a perturbed plant: same results."""
    plant = ExtendedTask(perturb(srspm.params, 1.2, 3.0, reading="table-labels"))
    kw = dict(plant=plant, delay=1, noise=1e-5, seed=11, force_limit=FORCE_LIMIT, t_end=0.8, substeps=2)
    a, b = _pair(Law(srspm, rectangle(0.5)), **kw)
    assert a.saturated.any() and np.array_equal(a.saturated, b.saturated)
    assert np.abs(a.pose - b.pose).max() < 1e-9 and _rel(a.forces, b.forces) < 1e-9
    assert np.abs(a.forces).max() <= FORCE_LIMIT
    c = run_loop(Law(srspm, rectangle(0.5)), compiled=True, **kw)
    assert np.array_equal(c.pose, a.pose)                  # reproducible from the seed
    d = run_loop(Law(srspm, rectangle(0.5)), compiled=True, **{**kw, "seed": 12})
    assert np.abs(d.pose - a.pose).max() > 0               # and the seed matters


def test_six_rss_loop():
    ref = circle(radius=0.05, height=0.35)
    a, b = _pair(OperationalSpace(SixRSSTask(), ref), t_end=0.3, noise=1e-4, seed=1, delay=1)
    assert np.abs(a.pose - b.pose).max() < 1e-9 and _rel(a.forces, b.forces) < 1e-9


def test_default_is_compiled_where_it_applies(srspm):
    res = run_loop(OperationalSpace(srspm, circle()), t_end=0.05)
    assert np.isnan(res.cpu_s).all()                      # the compiled loop's signature
    mpc = ModelPredictive(srspm, rectangle(0.5), FORCE_LIMIT)
    assert compile_law(mpc) is None
    with pytest.raises(ParameterError, match="compiled=True"):
        run_loop(mpc, compiled=True, t_end=0.01)
    res = run_loop(mpc, t_end=0.01)                       # the MPC runs the Python loop
    assert np.isfinite(res.cpu_s).all()


def test_singular_step_raises_the_numpy_error(srspm):
    """A pose where the IK fails (legs too short, platform in the base plane) raises the numpy path's error."""
    for Law in LAWS:
        law = compile_law(Law(srspm, circle()))
        with pytest.raises((KinematicsError, SingularityError)):
            law.forces_unchecked(0.0, np.array([0.0, 0.0, 0.0, 0, 0, 0]), np.zeros(6))


def test_loop_failure_raises_a_named_error(srspm):
    """A run started in the base plane (singular): the compiled loop raises what the Python loop raises."""
    far = task_trajectory("base", 1.0, lambda t: (np.zeros(6), np.zeros(6), np.zeros(6)))
    errors = []
    for compiled in (False, True):
        with pytest.raises((KinematicsError, SingularityError)) as info:
            run_loop(OperationalSpace(srspm, far), compiled=compiled)
        errors.append(type(info.value))
    assert errors[0] is errors[1]


def test_model_side_needs_compiled_kernels():
    assert model_side(ExtendedTask(compiled=False)) is None
    assert compile_law(ComputedTorque(ExtendedTask(compiled=False), circle())) is None


def test_compiled_input_map_equals_python(srspm):
    """The MPC's linearisation in one compiled call: the same generated inverse dynamics, the same numbers."""
    from pmdyn.control.compiled import compile_input_map
    from pmdyn.control.operational import input_map
    imap = compile_input_map(srspm)
    ref = rectangle(0.5)
    for t in (0.1, 0.7, 1.6):
        x, xd, _ = ref(t)
        x = x + 1e-3
        G, g = imap(x, xd, t)
        G0, g0 = input_map(srspm, x, xd, t)
        assert _rel(G, G0) < 1e-12 and _rel(g, g0) < 1e-12
    with pytest.raises((KinematicsError, SingularityError)):
        imap(np.zeros(6), np.zeros(6), 0.0)
