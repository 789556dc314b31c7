"""Identification of the inertial parameters: the regressor (symbolic and actuator-space), the base parameters,
the estimates and the parameter set they are written as."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from pmdyn.formulations.extended import TaskSpace
from pmdyn.formulations.registry import specification
from pmdyn.identification import ActuatorRegressor, standard_parameters
from pmdyn.identification.base import base_of, base_parameters, random_states
from pmdyn.mechanisms.chains import double_pendulum, spatial_chain
from pmdyn.symbolic.lagrange import derive
from pmdyn.symbolic.regressor import groups, lagrangian_columns, regressor

MODELS = ("3rpr", "srspm", "six-rss")
# the regressor times the parameters against the inverse dynamics: both are sums of the same products in double
# precision, a few hundred operations deep, relative to the largest input
TOL = 1e-12


@pytest.mark.parametrize("build", [spatial_chain, double_pendulum])
def test_symbolic_regressor_is_the_lagrangian_dynamics(build):
    """Phi pi = M qdd + h + G of the Lagrangian engine, and Phi's columns are the Euler-Lagrange operator applied
    to dL/dpi, at random states."""
    mech, values = build()
    reg = regressor(mech)
    d = derive(mech)
    lhs = d.M * sp.Matrix(reg.qdd) + d.h + d.G
    rhs = reg.Phi * sp.Matrix(reg.values)
    _, Phi = lagrangian_columns(mech)
    rng = np.random.default_rng(3)
    for _ in range(3):
        sub = {s: float(rng.normal()) for s in (*reg.q, *reg.qd, *reg.qdd)}
        sub.update({s: values[s.name] for s in mech.parameters})
        scale = float(np.max(np.abs(np.array(lhs.xreplace(sub), dtype=float))))
        assert np.max(np.abs(np.array((lhs - rhs).xreplace(sub), dtype=float))) < TOL * scale
        assert np.max(np.abs(np.array((Phi - reg.Phi).xreplace(sub), dtype=float))) < TOL * scale


def test_frames_take_the_offsets_out_of_the_position():
    """A link length is no offset (the double pendulum's l1 moves link 2's centre along link 1); c2 is."""
    mech, _ = double_pendulum()
    grps = groups(mech)
    assert [g.offsets for g in grps] == [(sp.Symbol("c1", positive=True),), (sp.Symbol("c2", positive=True),)]


def _random_inertia(rng):
    x, y, z = rng.uniform(0.01, 0.2, 3)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag([y + z, x + z, x + y]) @ Q.T             # principal moments that satisfy the triangle


def random_parameters(spec, rng):
    """The model's default parameters with random masses, centre-of-mass offsets and inertias."""
    reg = ActuatorRegressor(spec)
    values = {}
    for g in reg.groups:
        values[sp.sympify(g.mass).name] = float(rng.uniform(0.5, 5.0))
        for s in g.offsets:
            values[s.name] = float(rng.uniform(0.05, 0.4))
        I = _random_inertia(rng)
        inertia = sp.Matrix(g.inertia)
        for r in range(3):
            for c in range(r, 3):
                if isinstance(inertia[r, c], sp.Symbol):
                    values[inertia[r, c].name] = float(I[r, c])
    return spec.inertial(spec.default_parameters(), values)


@pytest.mark.parametrize("name", MODELS)
def test_actuator_regressor_is_the_inverse_dynamics(name):
    """Y(x, xdot, xddot) pi equals the inverse dynamics of the task-space formulation (compiled and numpy paths)
    for random states and random physical parameters, and the generated kernel equals the plain sympy one."""
    spec = specification(name)
    rng = np.random.default_rng(11)
    reg = ActuatorRegressor(spec)
    X, Xd, Xdd = random_states(reg, 4, seed=5)
    for trial in range(2):
        params = random_parameters(spec, rng)
        pi = standard_parameters(reg, params)
        form = TaskSpace(spec, params)
        for x, xd, xdd in zip(X, Xd, Xdd):
            Y = reg(x, xd, xdd)
            u, _ = form.inverse_dynamics(None, x, xd, xdd)
            u_ref, _ = form.inverse_dynamics_reference(None, x, xd, xdd)
            scale = np.max(np.abs(u))
            assert np.max(np.abs(Y @ pi - u)) < TOL * scale
            assert np.max(np.abs(Y @ pi - u_ref)) < TOL * scale
            if trial == 0:
                Yr = reg(x, xd, xdd, reference=True)
                assert np.max(np.abs(Yr - Y)) < TOL * np.max(np.abs(Y))


def test_standard_parameters_of_the_thesis_srspm():
    """The rod's first moment is -m d along its axis, its inertia about the platform joint m d^2 more."""
    reg = ActuatorRegressor("srspm")
    P = reg.params
    pi = dict(zip(reg.names, reg.pi))
    assert pi["rod.mz"] == pytest.approx(-P.rod_mass * P.rod_com, rel=1e-14)
    assert pi["rod.Ixx"] == pytest.approx(P.rod_inertia[0, 0] + P.rod_mass * P.rod_com ** 2, rel=1e-14)
    assert pi["platform.mx"] == 0.0


# ---- base parameters, estimates, the parameter set -----------------------------------------------------------
from pmdyn.identification.estimate import (consistent, least_squares, parameter_set,  # noqa: E402
                                           pseudo_inertia, representable)
from pmdyn.identification.identify import check_run  # noqa: E402
from pmdyn.errors import ParameterError  # noqa: E402


@pytest.fixture(scope="module")
def srspm():
    reg = ActuatorRegressor("srspm")
    return reg, base_parameters(reg)


def test_base_parameters_of_the_srspm(srspm):
    """22 base parameters; the rods' masses fold into the platform's (a rod's frame origin is its platform joint),
    the rods' and cylinders' inertias add up (they turn together), the cylinder's mass has no effect (its frame
    origin is the fixed base joint)."""
    reg, base = srspm
    assert base.rank == 22 and base.unused == ["cylinder.m"]
    text = base.expressions()
    assert text[0] == "platform.m + 6 rod.m"
    assert "rod.Ixx + cylinder.Ixx" in text
    # the base regressor reproduces the inverse dynamics with beta = E pi
    X, Xd, Xdd = random_states(reg, 3, seed=9)
    Y = reg.stack(X, Xd, Xdd)
    assert np.max(np.abs(base.columns(Y) @ base.values(reg.pi) - Y @ reg.pi)) < 1e-10 * np.max(np.abs(Y @ reg.pi))


def test_base_of_finds_a_known_dependence():
    """Column 2 = column 0 + 2 column 1, column 3 zero: rank 2, K = (1, 2), column 3 unused."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(20, 2))
    W = np.column_stack([A[:, 0], A[:, 1], A[:, 0] + 2 * A[:, 1], np.zeros(20)])
    base = base_of(W, ["a", "b", "c", "d"])
    assert base.rank == 2 and base.unused == ["d"]
    assert base.expressions() == ["a + c", "b + 2 c"]


def test_least_squares_recovers_the_parameters_and_their_spread(srspm):
    """Noiseless data give the base parameters exactly; with noise of known size the standard deviations
    match the spread of the estimates over repeated draws (within 30 %: 40 draws)."""
    reg, base = srspm
    X, Xd, Xdd = random_states(reg, 40, seed=2)
    Yb = base.columns(reg.stack(X, Xd, Xdd))
    beta = base.values(reg.pi)
    tau = Yb @ beta
    fit = least_squares(Yb, tau + 1e-9)
    assert np.allclose(fit.beta, beta, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(4)
    draws = np.array([least_squares(Yb, tau + rng.normal(size=tau.shape)).beta for _ in range(40)])
    fit = least_squares(Yb, tau + rng.normal(size=tau.shape))
    ratio = draws.std(axis=0) / fit.std
    assert 0.7 < np.median(ratio) < 1.3


def test_least_squares_refuses_bad_data(srspm):
    reg, base = srspm
    X, Xd, Xdd = random_states(reg, 3, seed=2)
    Yb = base.columns(reg.stack(X, Xd, Xdd))
    with pytest.raises(ParameterError, match="too few samples"):
        least_squares(Yb, np.zeros((3, 6)))
    still = np.repeat(Yb[:1], 30, axis=0)             # one state, repeated: nothing is excited
    with pytest.raises(ParameterError, match="not exciting"):
        least_squares(still, np.zeros((30, 6)))


def test_consistent_estimate_is_physical_and_fits(srspm):
    """From noiseless data of the thesis SRSPM with a 5 kg payload, the consistent estimate has positive
    semidefinite pseudo-inertias, gives the same base parameters, and the parameter set written from it has the
    same inverse dynamics."""
    from pmdyn.control.loop import perturb
    reg, base = srspm
    true = perturb(reg.params, payload=5.0)
    pi_true = standard_parameters(reg, true)
    X, Xd, Xdd = random_states(reg, 30, seed=6)
    Y = reg.stack(X, Xd, Xdd)
    tau = Y @ pi_true
    free = representable(reg.groups) | np.isin(reg.names, base.unused)
    pi = consistent(Y, tau, np.ones(6), reg.pi, base, reg.groups, structure=free)
    for k in range(len(reg.groups)):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * k:10 * k + 10])).min() > -1e-9
    beta = base.values(pi_true)
    # the prior pulls with weight 1e-6 per row against the data, and the interior-point solver stops at ~1e-8
    assert np.max(np.abs(base.values(pi) - beta) / np.maximum(np.abs(beta), 1e-3)) < 1e-3
    P = parameter_set(reg.spec, reg.params, pi, reg.groups)
    u = TaskSpace("srspm", P).inverse_dynamics(None, X[0], Xd[0], Xdd[0])[0]
    assert np.max(np.abs(u - tau[0])) < 1e-4 * np.max(np.abs(tau[0]))


def test_parameter_set_inverts_the_standard_parameters(srspm):
    """Writing the standard parameters of a parameter set back gives the same set."""
    reg, _ = srspm
    P = random_parameters(reg.spec, np.random.default_rng(8))
    Q = parameter_set(reg.spec, reg.params, standard_parameters(reg, P), reg.groups)
    for field in ("platform_mass", "rod_mass", "rod_com", "cylinder_com", "rod_inertia", "platform_inertia"):
        assert np.allclose(getattr(Q, field), getattr(P, field), rtol=1e-12, atol=1e-14), field


@pytest.mark.parametrize("bad, why", [
    ("short", "too short"), ("nan", "not finite"), ("jitter", "inconsistent sampling"), ("back", "do not increase")])
def test_check_run_names_the_reason(bad, why):
    t = np.arange(200) * 1e-3
    X, U = np.zeros((200, 6)), np.zeros((200, 6))
    if bad == "short":
        t, X, U = t[:20], X[:20], U[:20]
    elif bad == "nan":
        X[50, 2] = np.nan
    elif bad == "jitter":
        t = t + np.r_[0, np.full(199, 2e-4)] * (np.arange(200) % 2)
    else:
        t[100] = t[99]
    with pytest.raises(ParameterError, match=why):
        check_run(t, X, U)


def test_weighted_least_squares_attains_the_cramer_rao_bound(srspm):
    """Over repeated experiments with Gaussian force noise (the regressor exact), the estimates' error has the
    covariance of the Cramer-Rao bound: the mean of e^T CRB^-1 e is the number of base parameters (a chi-square
    mean; 200 draws of 22 degrees of freedom: its standard error is 2.2 %, so within 10 %)."""
    from pmdyn.identification.estimate import cramer_rao
    reg, base = srspm
    X, Xd, Xdd = random_states(reg, 40, seed=12)
    Yb = base.columns(reg.stack(X, Xd, Xdd))
    beta = base.values(reg.pi)
    sigma = np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0])
    crb = cramer_rao(Yb, sigma)
    inv = np.linalg.inv(crb)
    rng = np.random.default_rng(13)
    chi2 = []
    for _ in range(200):
        e = least_squares(Yb, Yb @ beta + rng.normal(size=(40, 6)) * sigma).beta - beta
        chi2.append(e @ inv @ e)
    assert np.mean(chi2) == pytest.approx(base.rank, rel=0.1)


def test_the_companion_free_fall_tells_the_leg_labels_apart(srspm):
    """The companion's free fall has no inputs, so it fixes only ratios of the base parameters: the companion's
    labels (the 11.34 kg rod on the 1.5 m body) leave 3e-4 of the forces unexplained (the 10 ms differences'
    error), the literal Table A.1 labels and the steel plate a thousand times more; a consistent platform inertia
    is not told from the CAD one (the fall does not turn the platform)."""
    from pmdyn.data import companion_freefall
    from pmdyn.identification.estimate import unexplained
    from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    reg, base = srspm
    ff = companion_freefall()
    Xdd = np.gradient(ff.rates, ff.t, axis=0, edge_order=2)
    W = base.columns(reg.stack(ff.pose[2:-2], ff.rates[2:-2], Xdd[2:-2])).reshape(-1, base.rank)
    rho = {r: unexplained(W, base.values(standard_parameters(reg, SRSPMParameters.thesis(reading=r))))
           for r in ("companion", "table-labels", "steel-plate", "consistent-plate")}
    best, _ = unexplained(W)
    assert best <= rho["companion"] < 1e-3
    assert rho["table-labels"] > 1000 * rho["companion"] and rho["steel-plate"] > 300 * rho["companion"]
    assert rho["consistent-plate"] < 2 * rho["companion"]


def test_the_geometry_stays_a_run_time_parameter():
    """Another 3-RPR geometry uses the same generated kernel (the same content key) and still gives its own
    inverse dynamics."""
    spec = specification("3rpr")
    P = spec.default_parameters()
    Q = P.replace(base_points=P.base_points * 1.1, gravity=9.7)
    a, b = ActuatorRegressor(spec, P), ActuatorRegressor(spec, Q)
    assert a.key == b.key and a.kernel.entry == b.kernel.entry
    x, xd, xdd = np.array(spec.home), np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.2, -1.0])
    u = TaskSpace(spec, Q).inverse_dynamics(None, x, xd, xdd)[0]
    assert np.max(np.abs(b(x, xd, xdd) @ b.pi - u)) < TOL * np.max(np.abs(u))
    assert np.max(np.abs(a(x, xd, xdd) @ a.pi - u)) > 1e-3 * np.max(np.abs(u))
