"""The Lagrangian engine and its generated kernels.

Reference models are built independently with sympy.physics.mechanics (frames, points, rigid bodies,
LagrangesMethod), not from the engine's own energies.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from sympy.physics import mechanics as me

from pmdyn.codegen import cache, compiler
from pmdyn.codegen.model import Model
from pmdyn.description import Body, Mechanism, rot_y
from pmdyn.errors import ParameterError, SingularityError
from pmdyn.formulations import Projection, multipliers, solve_spd
from pmdyn.mechanisms.chains import double_pendulum, four_bar, spatial_chain
from pmdyn.symbolic import angular_jacobian, christoffel_coriolis, derive, mass_matrix_rate

BACKENDS = ["python"] + (["c"] if compiler() else [])


@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory):
    old = os.environ.get("PMDYN_CACHE_DIR")
    os.environ["PMDYN_CACHE_DIR"] = str(tmp_path_factory.mktemp("pmdyn-cache"))
    yield
    if old is None:
        os.environ.pop("PMDYN_CACHE_DIR")
    else:
        os.environ["PMDYN_CACHE_DIR"] = old


def _subs(mech, values):
    return {p: values[p.name] for p in mech.parameters}


# ---------------------------------------------------------------------------------------------------
# independent references with sympy.physics.mechanics
def _mechanics_planar(links, values, hol=None, pivot_b=None):
    """Planar links in the x-z plane built with sympy.physics.mechanics; returns LagrangesMethod."""
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    bodies, frames = [], {}
    g = sp.Symbol("g", positive=True)
    for name, (t, m, J, origin, com) in links.items():
        F = N.orientnew(f"F_{name}", "Axis", (-t, N.y))
        F.set_ang_vel(N, -t.diff(me.dynamicsymbols._t) * N.y)
        frames[name] = F
        P = origin.locatenew(f"P_{name}", com * F.x)
        P.v2pt_theory(origin, N, F)
        body = me.RigidBody(name, P, F, m, (me.inertia(F, 0, J, J), P))
        body.potential_energy = m * g * P.pos_from(O).dot(N.z)
        bodies.append(body)
    L = me.Lagrangian(N, *bodies)
    return N, O, frames, L


def test_double_pendulum_matches_sympy_mechanics():
    mech, vals = double_pendulum()
    t1, t2 = me.dynamicsymbols("t1 t2")
    s = {k: sp.Symbol(k, positive=True) for k in vals}
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    A = N.orientnew("A", "Axis", (-t1, N.y))
    B = N.orientnew("B", "Axis", (-t2, N.y))
    P1 = O.locatenew("P1", s["c1"] * A.x)
    E = O.locatenew("E", s["l1"] * A.x)
    P2 = E.locatenew("P2", s["c2"] * B.x)
    for P, ref in ((P1, O), (E, O)):
        P.v2pt_theory(ref, N, A)
    P2.v2pt_theory(E, N, B)
    b1 = me.RigidBody("b1", P1, A, s["m1"], (me.inertia(A, 0, s["J1"], s["J1"]), P1))
    b2 = me.RigidBody("b2", P2, B, s["m2"], (me.inertia(B, 0, s["J2"], s["J2"]), P2))
    b1.potential_energy = s["m1"] * s["g"] * P1.pos_from(O).dot(N.z)
    b2.potential_energy = s["m2"] * s["g"] * P2.pos_from(O).dot(N.z)
    LM = me.LagrangesMethod(me.Lagrangian(N, b1, b2), [t1, t2])
    LM.form_lagranges_equations()
    model = Model(mech)
    p = model.parameters(vals)
    rng = np.random.default_rng(1)
    qdd_sym = LM.mass_matrix.LUsolve(LM.forcing)
    dyn = {t1.diff(): sp.Symbol("v1"), t2.diff(): sp.Symbol("v2")}
    qdd_fn = sp.lambdify([sp.Symbol("a1"), sp.Symbol("a2"), sp.Symbol("v1"), sp.Symbol("v2")],
                         qdd_sym.subs({s[k]: vals[k] for k in vals}).subs(dyn).subs({t1: sp.Symbol("a1"),
                                                                                     t2: sp.Symbol("a2")}))
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        T = model.evaluate(q, qd, None, p)
        ours = np.linalg.solve(T.M, -T.h - T.G)
        ref = np.array(qdd_fn(*q, *qd), dtype=float).ravel()
        assert np.allclose(ours, ref, rtol=1e-10, atol=1e-10)


def _consistent_four_bar_state(model, p, t1, w1):
    """Solve the loop closure for (t2, t3) by Newton's method and the velocities from J qd = 0."""
    q = np.array([t1, 1.2, 1.9])
    for _ in range(50):
        eta, J = model.constraints(q, p)
        q[1:] -= np.linalg.solve(J[:, 1:], eta)
        if np.max(np.abs(eta)) < 1e-15:
            break
    _, J = model.constraints(q, p)
    qd = np.array([w1, 0.0, 0.0])
    qd[1:] = -np.linalg.solve(J[:, 1:], J[:, :1] @ qd[:1])
    return q, qd


def test_four_bar_matches_sympy_mechanics():
    mech, vals = four_bar()
    s = {k: sp.Symbol(k, positive=True) for k in vals}
    t1, t2, t3 = me.dynamicsymbols("t1 t2 t3")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    D = O.locatenew("D", s["d"] * N.x)
    D.set_vel(N, 0)
    F1 = N.orientnew("F1", "Axis", (-t1, N.y))
    F2 = N.orientnew("F2", "Axis", (-t2, N.y))
    F3 = N.orientnew("F3", "Axis", (-t3, N.y))
    A = O.locatenew("A", s["a"] * F1.x)
    A.v2pt_theory(O, N, F1)
    P1 = O.locatenew("P1", s["a"] / 2 * F1.x)
    P1.v2pt_theory(O, N, F1)
    P2 = A.locatenew("P2", s["b"] / 2 * F2.x)
    P2.v2pt_theory(A, N, F2)
    P3 = D.locatenew("P3", s["c"] / 2 * F3.x)
    P3.v2pt_theory(D, N, F3)
    bodies = []
    for nm, P, F, m, J in (("1", P1, F1, "m1", "J1"), ("2", P2, F2, "m2", "J2"), ("3", P3, F3, "m3", "J3")):
        b = me.RigidBody(nm, P, F, s[m], (me.inertia(F, 0, s[J], s[J]), P))
        b.potential_energy = s[m] * s["g"] * P.pos_from(O).dot(N.z)
        bodies.append(b)
    B_tip = A.locatenew("B", s["b"] * F2.x)
    C_tip = D.locatenew("C", s["c"] * F3.x)
    gap = B_tip.pos_from(O) - C_tip.pos_from(O)
    hol = [gap.dot(N.x), gap.dot(N.z)]
    LM = me.LagrangesMethod(me.Lagrangian(N, *bodies), [t1, t2, t3], hol_coneqs=hol)
    LM.form_lagranges_equations()
    numeric = {s[k]: vals[k] for k in vals}
    MM = LM.mass_matrix_full.subs(numeric)
    FF = LM.forcing_full.subs(numeric)
    qs = [t1, t2, t3]
    us = [q.diff() for q in qs]
    a = sp.symbols("a0:3")
    v = sp.symbols("v0:3")
    rep = dict(zip(us, v))
    rep2 = dict(zip(qs, a))
    MMf = sp.lambdify([a, v], MM.subs(rep).subs(rep2))
    FFf = sp.lambdify([a, v], FF.subs(rep).subs(rep2))
    model = Model(mech)
    p = model.parameters(vals)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd = _consistent_four_bar_state(model, p, rng.uniform(-np.pi, np.pi), rng.uniform(-4, 4))
        T = model.evaluate(q, qd, None, p)
        qdd, lam = multipliers(T.M, T.h, T.G, T.J, T.gamma)
        sol = np.linalg.solve(np.array(MMf(q, qd), dtype=float), np.array(FFf(q, qd), dtype=float).ravel())
        qdd_ref = sol[3:6]
        assert np.allclose(qdd, qdd_ref, rtol=1e-10, atol=1e-10)
        # the multipliers agree up to sympy's sign convention for lambda
        lam_ref = sol[6:]
        assert np.allclose(np.abs(lam), np.abs(lam_ref), rtol=1e-9, atol=1e-9)
        # and the projected (independent-coordinate) dynamics give the same accelerations
        bJ = model.constraint_kernel.block("J")
        proj = Projection(3, [0], bJ.rows, bJ.cols, 2)
        Mx, bx, S, c = proj.reduce(T.M, T.h, T.G, T.J, T.gamma)
        assert np.allclose(S @ solve_spd(Mx, bx) + c, qdd, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("builder", [double_pendulum, four_bar, spatial_chain])
def test_mass_matrix_symmetric_positive_definite(builder):
    mech, vals = builder()
    model = Model(mech)
    p = model.parameters(vals)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, mech.n), rng.uniform(-3, 3, mech.n)
        M = model.evaluate(q, qd, None, p).M
        assert np.allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("builder", [double_pendulum, spatial_chain])
def test_coriolis_forms_agree_and_skew_property(builder):
    mech, vals = builder()
    d = derive(mech)
    C = christoffel_coriolis(d.M, d.q, d.qd)
    Md = mass_matrix_rate(d.M, d.q, d.qd)
    args = [list(d.q), list(d.qd), list(mech.parameters)]
    f_h = sp.lambdify(args, d.h)
    f_C = sp.lambdify(args, C)
    f_N = sp.lambdify(args, Md - 2 * C)
    p = [vals[s.name] for s in mech.parameters]
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, qd = rng.uniform(-3, 3, mech.n), rng.uniform(-3, 3, mech.n)
        h = np.array(f_h(q, qd, p), dtype=float).ravel()
        Cq = np.array(f_C(q, qd, p), dtype=float) @ qd
        assert np.allclose(h, Cq, rtol=1e-12, atol=1e-12)
        N = np.array(f_N(q, qd, p), dtype=float)
        assert np.max(np.abs(N + N.T)) < 1e-12 * max(1.0, np.max(np.abs(N)))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("builder", [double_pendulum, four_bar, spatial_chain])
def test_fast_path_equals_reference(builder, backend):
    mech, vals = builder()
    model = Model(mech, backend=backend)
    assert model.kernel.kind == backend
    p = model.parameters(vals)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd = rng.uniform(-3, 3, mech.n), rng.uniform(-3, 3, mech.n)
        a, b = model.evaluate(q, qd, None, p), model.reference(q, qd, None, p)
        for name in ("M", "h", "G", "Q", "J", "gamma"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * max(1.0, np.max(np.abs(y), initial=0))), name
        assert np.allclose(model.energy(q, qd, p), model.reference_energy(q, qd, p), rtol=1e-12, atol=1e-12)


def test_three_point_angular_jacobian_agrees_with_rotation_method():
    mech, vals = spatial_chain()
    rng = np.random.default_rng(6)
    for body in mech.bodies:
        pts = sp.Matrix([[0.3, -0.1, 0.05], [0.0, 0.2, -0.1], [0.1, 0.1, 0.4]])
        b = Body(body.name, body.mass, body.inertia, body.position, body.rotation, points=pts)
        Jr = angular_jacobian(b, mech.coordinates, "rotation")
        Jt = angular_jacobian(b, mech.coordinates, "three_point")
        fr = sp.lambdify([mech.coordinates], Jr)
        ft = sp.lambdify([mech.coordinates], Jt)
        for _ in range(10):
            q = rng.uniform(-3, 3, mech.n)
            assert np.allclose(fr(q), ft(q), rtol=1e-12, atol=1e-12)


def test_energy_conserved_in_unforced_closed_loop_simulation():
    mech, vals = four_bar()
    model = Model(mech)
    p = model.parameters(vals)
    bJ = model.constraint_kernel.block("J")
    proj = Projection(3, [0], bJ.rows, bJ.cols, 2)
    q0, qd0 = _consistent_four_bar_state(model, p, 0.3, 2.0)
    state = {"q": q0.copy()}

    def dependent(t1):
        q = state["q"].copy()
        q[0] = t1
        for _ in range(30):
            eta, J = model.constraints(q, p)
            step = np.linalg.solve(J[:, 1:], eta)
            q[1:] -= step
            if np.max(np.abs(step)) < 1e-15:
                break
        state["q"] = q
        return q

    def rhs(t, y):
        q = dependent(y[0])
        _, J = model.constraints(q, p)
        qd = np.array([y[1], 0.0, 0.0])
        qd[1:] = -np.linalg.solve(J[:, 1:], J[:, :1] @ qd[:1])
        T = model.evaluate(q, qd, None, p)
        Mx, bx, S, c = proj.reduce(T.M, T.h, T.G, T.J, T.gamma)
        return [y[1], solve_spd(Mx, bx)[0]]

    sol = solve_ivp(rhs, (0, 3.0), [q0[0], qd0[0]], method="DOP853", rtol=1e-13, atol=1e-13, dense_output=False,
                    t_eval=np.linspace(0, 3.0, 31))
    assert sol.success
    energies = []
    for t1, w1 in sol.y.T:
        q, qd = _consistent_four_bar_state(model, p, t1, w1)
        energies.append(sum(model.energy(q, qd, p)))
    energies = np.array(energies)
    assert np.ptp(sol.y[0]) > 1.0                                  # it really moved
    assert np.max(np.abs(energies - energies[0])) / abs(energies[0]) < 1e-9


def test_parameter_errors_name_the_parameter():
    mech, vals = four_bar()
    bad = dict(vals)
    del bad["m2"]
    with pytest.raises(ParameterError, match="m2"):
        mech.parameter_vector(bad)
    with pytest.raises(ParameterError, match="m1"):
        mech.parameter_vector({**vals, "m1": float("nan")})
    with pytest.raises(ParameterError, match="zeta"):
        mech.parameter_vector({**vals, "zeta": 1.0})


def test_singular_constraint_jacobian_raises():
    mech, vals = four_bar()
    model = Model(mech)
    p = model.parameters(vals)
    T = model.evaluate([0.3, 1.0, 1.5], [0.0, 0.0, 0.0], None, p)
    J = T.J.copy()
    J[1] = J[0]                                                     # two identical constraint rows
    with pytest.raises(SingularityError, match="condition number|singular") as info:
        multipliers(T.M, T.h, T.G, J, T.gamma)
    assert info.value.cond is not None


# ---------------------------------------------------------------------------------------------------
# the cache
def _pendulum(gravity_sign=-1):
    t = sp.Symbol("t", real=True)
    m, l, g = sp.symbols("m l g", positive=True)
    R = rot_y(-t)
    body = Body("bob", m, sp.diag(0, 0, 0), l * R * sp.Matrix([1, 0, 0]), R)
    return Mechanism("pendulum", (t,), (body,), gravity=(0, 0, gravity_sign * g))


def test_cache_regenerates_when_the_model_changes():
    a = Model(_pendulum(-1))
    a2 = Model(_pendulum(-1))
    b = Model(_pendulum(+1))
    assert a.kernel.entry == a2.kernel.entry                       # same description: cache hit
    assert a.kernel.entry != b.kernel.entry                        # changed description: new entry
    p = [9.81, 1.0, 2.0]                                           # g, l, m (sorted by name)
    Ga = a.evaluate([0.4], [0.0], None, p).G
    Gb = b.evaluate([0.4], [0.0], None, p).G
    assert np.allclose(Ga, -Gb) and abs(Ga[0]) > 1


_CHILD = textwrap.dedent("""
    import sympy as sp, sys
    sys.path.insert(0, {tests!r})
    from test_engine import _pendulum
    from pmdyn.codegen.model import Model
    Model(_pendulum(-1) if {variant} == 0 else _pendulum(+1))
    print("done", flush=True)
""")


def test_cache_survives_a_killed_generation(tmp_path):
    env = dict(os.environ, PMDYN_CACHE_DIR=str(tmp_path), PMDYN_TEST_SLOW_GENERATION="60", PMDYN_PROGRESS="0")
    code = _CHILD.format(tests=os.path.dirname(__file__), variant=0)
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True)
    deadline = time.time() + 60
    while not list(tmp_path.glob("tmp-*")) and time.time() < deadline:
        time.sleep(0.05)
    assert list(tmp_path.glob("tmp-*")), "the child never started generating"
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    old = os.environ["PMDYN_CACHE_DIR"]
    os.environ["PMDYN_CACHE_DIR"] = str(tmp_path)
    try:
        model = Model(_pendulum(-1))
        G = model.evaluate([0.4], [0.0], None, [9.81, 1.0, 2.0]).G
        assert np.isclose(G[0], 2.0 * 9.81 * np.cos(0.4))           # m g l cos t, computed by hand
        assert not list(tmp_path.glob("tmp-*")), "stale temporary directories were not cleaned"
    finally:
        os.environ["PMDYN_CACHE_DIR"] = old


def test_concurrent_generation_is_safe(tmp_path):
    env = dict(os.environ, PMDYN_CACHE_DIR=str(tmp_path), PMDYN_TEST_SLOW_GENERATION="0.5", PMDYN_PROGRESS="0")
    code = _CHILD.format(tests=os.path.dirname(__file__), variant=1)
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs) and all("done" in o for o in outs)
    # the derivation and the dynamics, energy and constraint kernels: once each, complete (the cache's other
    # folders, e.g. the compiler's answers, are not entries)
    entries = [d for d in tmp_path.iterdir() if d.is_dir() and len(d.name) >= 64]
    assert sorted(len(d.name) for d in entries) == [64, 64, 64, 64 + len("-dynamics")]
    assert all((d / cache.COMPLETE).is_file() for d in entries)


# ---- the derivation kept in the cache -------------------------------------------------------------------
def test_a_remembered_derivation_equals_a_fresh_one_and_is_not_derived_again(monkeypatch):
    import pmdyn.codegen.model as model_module

    mech, _ = four_bar()
    first = Model(mech, backend="python").dynamics          # derived here and stored
    calls = []
    monkeypatch.setattr(model_module, "derive", lambda *a, **k: calls.append(1) or derive(*a, **k))
    again = Model(mech, backend="python").dynamics          # a new model of the same description: loaded
    assert calls == []
    fresh = derive(mech)
    for name in ("M", "h", "G", "Q", "J", "gamma", "eta"):
        assert sp.srepr(getattr(again, name)) == sp.srepr(getattr(fresh, name)) == sp.srepr(getattr(first, name))
    assert sp.srepr(again.T) == sp.srepr(fresh.T) and again.mechanism is not None


def test_a_changed_description_is_derived_again(monkeypatch):
    import pmdyn.codegen.model as model_module

    th, m, g, l = sp.symbols("theta m g l")
    bob = Body("bob", m, sp.zeros(3), l * sp.Matrix([sp.sin(th), 0, -sp.cos(th)]), rot_y(th))
    Model(Mechanism("pendulum-remembered", (th,), (bob,), sp.Matrix([0, 0, -g])), backend="python").dynamics
    calls = []
    monkeypatch.setattr(model_module, "derive", lambda *a, **k: calls.append(1) or derive(*a, **k))
    longer = Body("bob", m, sp.zeros(3), 2 * l * sp.Matrix([sp.sin(th), 0, -sp.cos(th)]), rot_y(th))
    d = Model(Mechanism("pendulum-remembered", (th,), (longer,), sp.Matrix([0, 0, -g])), backend="python").dynamics
    assert calls == [1] and d.M[0, 0] == 4 * l ** 2 * m


def test_remember_rebuilds_a_corrupt_value_once(tmp_path, monkeypatch):
    monkeypatch.setenv("PMDYN_CACHE_DIR", str(tmp_path))
    made = []
    assert cache.remember("r" * 64, lambda: made.append(1) or {"a": sp.Symbol("x") + 1}, "test value") == {
        "a": sp.Symbol("x") + 1}
    (tmp_path / ("r" * 64) / cache.VALUE).write_bytes(b"not a pickle")
    with pytest.warns(Warning, match="rebuilding it"):
        assert cache.remember("r" * 64, lambda: made.append(1) or 7, "test value") == 7
    assert len(made) == 2
