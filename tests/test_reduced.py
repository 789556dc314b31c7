"""The compiled ECS -> task-space right-hand side (pmdyn.codegen.reduced) against the numpy path, the
symbolic IK it is generated from against the numpy IK, gamma by forward-mode differentiation against
d(J qd)/dq qd, and the error paths of the compiled call."""

import dataclasses

import numpy as np
import pytest
import sympy as sp

from pmdyn.codegen.kernel import compiler
from pmdyn.errors import KinematicsError, ParameterError
from pmdyn.mechanisms.srspm.specification import ExtendedTask
from pmdyn.mechanisms.srspm.kinematics import ik
from pmdyn.mechanisms.chains import four_bar
from pmdyn.mechanisms.srspm.description import extended_mechanism, inverse_kinematics, parameter_values
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
from pmdyn.symbolic.lagrange import acceleration_bias

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler: the compiled path is not built")


@pytest.fixture(scope="module")
def params():
    return SRSPMParameters.thesis()


@pytest.fixture(scope="module")
def task(params):
    t = ExtendedTask(params)
    if t.reduced is None:
        pytest.skip("no C compiler: the compiled path is not built")
    return t


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.9, 1.3), rng.uniform(-0.15, 0.15, 3)]
        yield np.r_[x, rng.normal(0, 0.5, 6)], rng.normal(0, 50, 6)


@needs_cc
def test_compiled_rhs_equals_numpy_path(task):
    # both evaluate the same kernels; they differ only in the order of floating-point operations
    worst = 0.0
    for y, f in _states(20, 0):
        task.inputs = f
        fast = task.rhs(0.0, y)
        ref = task.accelerations(0.0, y)[0]
        assert np.array_equal(fast[:6], y[6:])
        worst = max(worst, np.max(np.abs(fast[6:] - ref)) / np.max(np.abs(ref)))
    task.inputs = np.zeros(6)
    assert worst < 1e-12


@needs_cc
def test_compiled_inverse_dynamics_equals_reference_and_inverts_rhs(task):
    rng = np.random.default_rng(1)
    for y, _ in _states(10, 2):
        xdd = rng.normal(0, 2, 6)
        f, Qx = task.inverse_dynamics(None, y[:6], y[6:], xdd)
        f_ref, Qx_ref = task.inverse_dynamics_reference(None, y[:6], y[6:], xdd)
        assert np.allclose(f, f_ref, rtol=1e-11, atol=1e-9)
        assert np.allclose(Qx, Qx_ref, rtol=1e-11, atol=1e-9)
        task.inputs = f
        assert np.allclose(task.rhs(0.0, y)[6:], xdd, rtol=1e-10, atol=1e-10)
    task.inputs = np.zeros(6)


def test_symbolic_ik_equals_numpy_ik_and_closes_the_loops(params):
    values, guards = inverse_kinematics()
    mech = extended_mechanism()
    pose = mech.coordinates[:6]
    vals = parameter_values(params)
    psyms = {s: vals[s.name] for s in mech.parameters}
    eta = sp.lambdify([mech.coordinates], list(sp.Matrix(mech.constraints).xreplace(psyms)), modules="numpy")
    rng = np.random.default_rng(3)
    for _ in range(30):
        x = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.9, 1.3), rng.uniform(-0.3, 0.3, 3)]
        sym = np.array([float(values[c].xreplace(psyms).xreplace(dict(zip(pose, x)))) for c in mech.coordinates[6:]])
        theta, phi, psi = ik(params, x)
        assert np.allclose(sym, np.r_[phi, psi, theta], rtol=0, atol=1e-13)
        assert np.max(np.abs(eta(np.r_[x, sym]))) < 1e-13
    assert len(guards) == 24 and {why for _, why, _ in guards} == {"length", "stroke_min", "stroke_max", "gimbal"}


@pytest.mark.parametrize("build", [four_bar, lambda: (extended_mechanism(), None)], ids=["four-bar", "srspm"])
def test_acceleration_bias_equals_dJdt_qd(build):
    mech = build()[0]
    q, qd = list(mech.coordinates), list(mech.speeds())
    eta = sp.Matrix(mech.constraints)
    fast = acceleration_bias(eta, q, qd)
    ref = (eta.jacobian(q) * sp.Matrix(qd)).jacobian(q) * sp.Matrix(qd)
    rng = np.random.default_rng(4)
    syms = list(mech.parameters) + q + qd
    for _ in range(5):
        v = dict(zip(syms, rng.uniform(-1, 1, len(syms))))
        a = np.array([float(e.xreplace(v)) for e in fast])
        b = np.array([float(e.xreplace(v)) for e in ref])
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


@needs_cc
def test_compiled_path_raises_the_errors_of_the_numpy_path(params):
    t = ExtendedTask(dataclasses.replace(params, stroke=(0.5, 1.0)))
    y = np.r_[0, 0, 1.6, 0, 0, 0, np.zeros(6)]          # every leg longer than 1.0 m
    with pytest.raises(KinematicsError, match="stroke"):
        t.rhs(0.3, y)
    with pytest.raises(KinematicsError, match="stroke"):
        t.inverse_dynamics(None, y[:6], y[6:], np.zeros(6))
    ok = ExtendedTask(params)
    with pytest.raises(ParameterError, match="forces"):
        ok.inputs = [1.0, np.nan, 0, 0, 0, 0]


@needs_cc
def test_instances_keep_their_own_parameters(params):
    heavy = SRSPMParameters.thesis(gravity=20.0)
    a, b = ExtendedTask(params), ExtendedTask(heavy)
    y = np.r_[0, 0, 1.1, 0, 0, 0, np.zeros(6)]
    za, zb = a.rhs(0.0, y)[8], b.rhs(0.0, y)[8]
    assert za < 0 and zb < 0 and abs(zb / za - 20.0 / params.gravity) < 1e-9


def test_jets_equal_direct_time_derivatives():
    from pmdyn.symbolic.inverse import jets
    a, b, c = sp.symbols("a b c", real=True)
    ad, bd, cd, add, bdd, cdd = sp.symbols("ad bd cd add bdd cdd", real=True)
    t = sp.Symbol("t")
    exprs = [sp.atan2(a * sp.sin(b), c + a ** 2), sp.sqrt(a ** 2 + b ** 2 + c ** 2) * sp.cos(a * b)]
    defs, vals, firsts, seconds = jets(exprs, [a, b, c], [ad, bd, cd], [add, bdd, cdd])
    point = {a: 0.3, b: -0.7, c: 1.1, ad: 0.5, bd: -0.2, cd: 0.9, add: 0.4, bdd: -1.3, cdd: 0.2}
    env = dict(point)
    for s, e in defs:
        env[s] = float(e.xreplace(env))
    f = {a: sp.Function("A")(t), b: sp.Function("B")(t), c: sp.Function("C")(t)}
    for e, v, v1, v2 in zip(exprs, vals, firsts, seconds):
        et = e.xreplace(f)
        d1, d2 = sp.diff(et, t), sp.diff(et, t, 2)
        rep = {}
        for s, fn in f.items():
            rep[sp.Derivative(fn, (t, 2))] = {a: add, b: bdd, c: cdd}[s]
        for s, fn in f.items():
            rep[sp.Derivative(fn, t)] = {a: ad, b: bd, c: cd}[s]
        back = {fn: s for s, fn in f.items()}
        ref1 = float(d1.subs(rep).xreplace(back).xreplace(point))
        ref2 = float(d2.subs(rep).xreplace(back).xreplace(point))
        assert abs(float(v.xreplace(env)) - float(e.xreplace(point))) < 1e-14
        assert abs(float(v1.xreplace(env)) - ref1) < 1e-13
        assert abs(float(v2.xreplace(env)) - ref2) < 1e-12


def test_lower_with_prologue_orders_and_prunes_definitions():
    from pmdyn.codegen.kernel import lower
    x, y = sp.symbols("x y", real=True)
    u, v, unused = sp.symbols("u v unused", real=True)
    low = lower("t", [("x", [x, y])], [("out", sp.Matrix([u * v + sp.sin(u), v ** 2]), False)], "t",
                prologue=[(u, x + y), (unused, sp.exp(x) * 3), (v, u * sp.cos(u))])
    ns = {}
    exec(low["py_src"], ns)
    out = ns["t"]([0.2, 0.5], [0.0, 0.0])
    uu = 0.7
    vv = uu * np.cos(uu)
    assert np.allclose(out, [uu * vv + np.sin(uu), vv ** 2], rtol=1e-15)
    assert "exp" not in low["c_src"]          # the unused definition is pruned


def test_python_backend_and_numpy_path_give_the_compiled_trajectory():
    import pmdyn
    x0 = [0, 0, 1.1, 0, 0, 0]
    fast = pmdyn.simulate(x0, t_end=0.2, samples=20)
    slow = pmdyn.simulate(x0, t_end=0.2, samples=20, compiled=False)
    python = pmdyn.simulate(x0, t_end=0.2, samples=20, backend="python")
    assert ExtendedTask(backend="python").reduced is None
    # same integrator steps; the right-hand sides differ only by rounding
    assert fast.nfev == slow.nfev == python.nfev
    assert np.abs(fast.pose - slow.pose).max() < 1e-12
    assert np.abs(fast.pose - python.pose).max() < 1e-12


_LAZY_CHILD = """
import json, sys
from pathlib import Path
import numpy as np
import pmdyn
from pmdyn.formulations.extended import TaskSpace
pmdyn.simulate([0.05, -0.05, 0.1], model="3rpr", t_end=0.01, samples=2)
def inverse_entries():
    return sum('"inverse_cse_ops"' in p.read_text() for p in Path(sys.argv[1]).glob("*/meta.json"))
before = inverse_entries()
form = TaskSpace("3rpr")
y = form.initial_state([0.05, -0.05, 0.1])
u, Qx = form.inverse_dynamics(None, y[:3], y[3:], np.array([0.1, -0.2, 0.3]))
u_ref, Qx_ref = form.inverse_dynamics_reference(None, y[:3], y[3:], np.array([0.1, -0.2, 0.3]))
print(json.dumps(dict(before=before, after=inverse_entries(), has=form.reduced.has_inverse,
                      agree=bool(np.allclose(u, u_ref, rtol=1e-9, atol=1e-9)))))
"""


@needs_cc
def test_the_inverse_dynamics_is_generated_on_first_use_not_for_a_simulation(tmp_path):
    import json
    import os
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "-c", _LAZY_CHILD, str(tmp_path)], capture_output=True, text=True,
                         env=dict(os.environ, PMDYN_CACHE_DIR=str(tmp_path), PMDYN_PROGRESS="0"), timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    # a cold simulation leaves the inverse dynamics ungenerated; the first inverse call generates it (once)
    assert out == dict(before=0, after=1, has=True, agree=True)


_WARM_RHS_CHILD = """
import json, sys
import numpy as np
import pmdyn
from pmdyn.formulations.extended import TaskSpace
if sys.argv[2] == "simulate":
    pmdyn.simulate([0.05, -0.05, 0.1], model="3rpr", t_end=0.01, samples=2)
    print(json.dumps({}))
else:
    form = TaskSpace("3rpr")
    y = form.initial_state([0.05, -0.05, 0.1])
    u, _ = form.inverse_dynamics(None, y[:3], y[3:], np.array([0.1, -0.2, 0.3]))
    u_ref, _ = form.inverse_dynamics_reference(None, y[:3], y[3:], np.array([0.1, -0.2, 0.3]))
    print(json.dumps(dict(has=form.reduced.has_inverse, agree=bool(np.allclose(u, u_ref, rtol=1e-9, atol=1e-9)))))
"""


@needs_cc
def test_a_warm_right_hand_side_can_still_generate_its_inverse_dynamics(tmp_path):
    """A process that loads the right-hand side from the cache (its manifest record), where an earlier process
    generated it without the inverse dynamics, generates the inverse on its first call."""
    import json
    import os
    import subprocess
    import sys

    def child(what):
        res = subprocess.run([sys.executable, "-c", _WARM_RHS_CHILD, str(tmp_path), what], capture_output=True,
                             text=True, env=dict(os.environ, PMDYN_CACHE_DIR=str(tmp_path), PMDYN_PROGRESS="0"),
                             timeout=600)
        assert res.returncode == 0, res.stderr[-3000:]
        return json.loads(res.stdout.strip().splitlines()[-1])

    child("simulate")
    assert child("inverse") == dict(has=True, agree=True)
