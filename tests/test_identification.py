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
