"""The 6-RSS manipulator (thesis §6.3) in the extended configuration space mapped to task space."""

import numpy as np
import pytest
import sympy as sp

from pmdyn.description import inertia_symbols
from pmdyn.errors import KinematicsError, ParameterError
from pmdyn.mechanisms.six_rss.specification import SixRSSTask, heave_profile, heave_torques
from pmdyn.mechanisms.six_rss.description import (SixRSSParameters, coupler_body_inertia, coupler_rotation,
                                                 extended_mechanism, ik, inverse_kinematics, parameter_values,
                                                 spin_reduction)
from pmdyn.simulation.integrators import integrate

X0 = [0, 0, 1.1, 0, 0, 0]
# the 6_RSS/CPP free fall (conventions §5): GSL rkf45, abs 1e-6, rel 0, h_start 1e-6, outputs every 0.007 s
CPP_Z = {1: 1.09976, 50: 0.498663, 100: -1.28789}        # output index -> z (m)
CPP_ZDD_1 = -9.80827                                     # zdd at t = 0.007 (m/s^2)

PARAMETERS, TASK = SixRSSParameters, SixRSSTask          # the params and task fixtures (conftest.py)


def _random_poses(n, seed):
    rng = np.random.default_rng(seed)
    return [np.r_[rng.uniform(-0.05, 0.05, 2), rng.uniform(0.6, 1.1), rng.uniform(-0.05, 0.05, 3)] for _ in range(n)]


def test_parameters_are_the_notebook_values(params):
    assert params.crank_mass == pytest.approx(0.506076, abs=5e-7)
    assert params.coupler_mass == pytest.approx(0.432016, abs=5e-7)
    assert np.allclose(params.crank_inertia.diagonal(), [0.0283603, 0.0283603, 6.32595e-6], rtol=2e-6)
    assert np.allclose(params.coupler_inertia.diagonal(), [0.0176434, 0.0176434, 5.40020e-6], rtol=2e-6)
    assert params.platform_mass == pytest.approx(200.20339)
    alpha = np.degrees(np.arctan2(params.base_points[:, 1], params.base_points[:, 0]))
    assert np.allclose(alpha, [13.7, 106.3, 133.7, -133.7, -106.3, -13.7], atol=0.05)


def test_closed_form_theta_at_the_companion_heights(params):
    for z, want in ((0.75, 0.25817), (1.1, 0.17443)):
        theta, _, _ = ik(params, [0, 0, z, 0, 0, 0])
        assert np.allclose(theta, want, rtol=0, atol=5e-6), theta     # 5 printed digits


def test_symbolic_ik_equals_numpy_ik_and_closes_the_18_constraints(params):
    values, guards = inverse_kinematics()
    mech = extended_mechanism()
    pose = mech.coordinates[:6]
    vals = parameter_values(params)
    psyms = {s: vals[s.name] for s in mech.parameters if s.name in vals}
    assert set(s.name for s in mech.parameters) <= set(vals)
    dep = mech.coordinates[6:]
    f_ik = sp.lambdify([pose], [values[c].xreplace(psyms) for c in dep], modules="numpy")
    f_g = sp.lambdify([pose], [e.xreplace(psyms) for _, _, e in guards], modules="numpy")
    eta = sp.lambdify([mech.coordinates], list(sp.Matrix(mech.constraints).xreplace(psyms)), modules="numpy")
    for x in _random_poses(20, 3):
        sym = np.array(f_ik(x), dtype=float)
        theta, phi, psi = ik(params, x)
        assert np.allclose(sym, np.r_[phi, psi, theta], rtol=0, atol=1e-12)
        assert np.max(np.abs(eta(np.r_[x, sym]))) < 1e-12
        assert min(f_g(x)) > 0
    assert len(guards) == 12 and {why for _, why, _ in guards} == {"reach", "gimbal"}
    with pytest.raises(KinematicsError, match="reach"):
        ik(params, [0, 0, 2.0, 0, 0, 0])


def test_spin_reduction_removes_only_the_axial_term():
    """Routh's reduction of the coupler spin at p = 0, checked against the kinetic energy written another way:
    the coupler frame's 1/2 Omega^T I Omega minus the axial part 1/2 I_a Omega_z^2."""
    I_t, I_a = sp.symbols("I_t I_a", positive=True)
    reduced, steps = spin_reduction(sp.diag(I_t, I_t, I_a))
    Omega = sp.Matrix(sp.symbols("Omega_x Omega_y Omega_z", real=True))
    full = (Omega.T * sp.diag(I_t, I_t, I_a) * Omega)[0, 0] / 2
    assert sp.simplify(steps["routhian"] - (full - I_a * Omega[2] ** 2 / 2)) == 0
    assert sp.simplify(steps["sigmadot"] + Omega[2]) == 0          # the spin rate that cancels the axial one
    assert reduced == sp.diag(I_t, I_t, 0)
    I = inertia_symbols("I_r")
    assert coupler_body_inertia("free") == sp.diag(I[0, 0], I[0, 0], 0)
    assert coupler_body_inertia("slaved") == I and coupler_body_inertia("consistent") == I


@pytest.mark.parametrize("inertia", [inertia_symbols("I_r"), sp.diag(1, 2, 3), sp.Matrix([[1, 0, sp.Rational(1, 10)],
                                                                                            [0, 1, 0],
                                                                                            [sp.Rational(1, 10), 0, 3]])],
                         ids=["general", "unequal transverse", "product of inertia"])
def test_spin_reduction_refuses_a_coupler_that_is_not_axisymmetric(inertia):
    with pytest.raises(ParameterError, match="not cyclic"):
        spin_reduction(inertia)


@pytest.mark.parametrize("inertia", [np.diag([0.0176, 0.0177, 5.4e-6]),
                                     np.array([[0.0176, 1e-5, 0.0], [1e-5, 0.0176, 0.0], [0.0, 0.0, 5.4e-6]])],
                         ids=["unequal transverse", "product of inertia"])
def test_parameters_refuse_a_coupler_that_is_not_axisymmetric(params, inertia):
    fields = {k: getattr(params, k) for k in params.__dataclass_fields__}
    with pytest.raises(ParameterError, match="axisymmetric"):
        SixRSSParameters(**{**fields, "coupler_inertia": inertia})
    SixRSSParameters(**{**fields, "coupler_inertia": np.diag([0.02, 0.02, 1e-5])})      # an axisymmetric one is fine


def test_coupler_models_and_their_parameters():
    free, slaved, consistent = (extended_mechanism(coupler=c) for c in ("free", "slaved", "consistent"))
    assert (free.name, slaved.name, consistent.name) == ("six-rss-ecs", "six-rss-ecs-slaved", "six-rss-ecs-slaved")
    assert free.fingerprint() != slaved.fingerprint() == consistent.fingerprint()
    # one run-time parameter vector for every model, though the free one leaves I_r_yy .. I_r_zz unused
    assert free.parameters == slaved.parameters
    assert set(parameter_values(SixRSSParameters.thesis())) == {p.name for p in free.parameters}
    with pytest.raises(ParameterError, match="coupler"):
        extended_mechanism(coupler="rigid")
    # the slaved coupler's frame spins at -phidot sin(psi) about its axis: the term the free model drops
    t = sp.Symbol("t")
    phi, psi = sp.Function("phi")(t), sp.Function("psi")(t)
    R = coupler_rotation(phi, psi)
    W = sp.simplify(R.T * R.diff(t))
    assert sp.simplify(W[1, 0] + phi.diff(t) * sp.sin(psi)) == 0


def test_kernel_keys_differ_between_coupler_models():
    """The kernel cache key of a model is built from its description's fingerprint
    (:mod:`pmdyn.codegen.keys`), so each coupler model has kernels of its own."""
    from pmdyn.codegen import keys
    prints = [extended_mechanism(coupler=c).fingerprint() for c in ("free", "slaved", "companion")]
    assert len(set(prints)) == 3
    assert len({keys.key("model", [f, "x"]) for f in prints}) == 3


def test_compiled_path_equals_numpy_path(task):
    rng = np.random.default_rng(5)
    for x in _random_poses(4, 6):
        y = np.r_[x, rng.uniform(-0.3, 0.3, 6)]
        assert np.allclose(task.rhs(0.0, y)[6:], task.accelerations(0.0, y)[0], rtol=1e-10, atol=1e-10)


def _free_fall(form):
    y0 = form.initial_state(X0)
    t = np.linspace(0.007, 0.7, 100)
    sol = integrate(form.rhs, (0.0, 0.7), y0, method="rkf45", t_eval=t, rtol=0.0, atol=1e-6, h0=1e-6)
    zdd = form.accelerations(sol.t[1], sol.y[1])[0][2]
    return sol, zdd


def test_free_fall_against_the_cpp_numbers(task):
    """Our rkf45 is GSL's driver step for step, so with the companion's (inconsistent) coupler angular
    velocity we reproduce the C++ numbers to their printed digits. The free coupler (our model)
    differs by what item 13 changes, measured: 3.2e-7 m at 0.007 s, 2.85e-5 m at 0.35 s, 1.34e-3 m at 0.7 s,
    and 9.1e-4 m/s^2 in zdd(0.007) (the slaved coupler: 2.82e-5 m at 0.35 s, the spin changes the third digit)."""
    companion = SixRSSTask(task.params, compiled=False, coupler="companion")
    sol, zdd = _free_fall(companion)
    for k, z in CPP_Z.items():
        unit = 1e-6 if k == 50 else 1e-5                   # the last printed digit of each C++ number
        # half a unit of it; at 0.7 s (measured 4.3e-6 against the 5e-6 half unit) another 5e-6 allows for
        # the rounding-order differences between the generated C and the companion's C++, amplified by the fall
        assert abs(sol.y[k, 2] - z) < unit / 2 + (5e-6 if k == 100 else 0), (k, sol.y[k, 2], z)
    assert abs(zdd - CPP_ZDD_1) < 5e-6                 # printed to 1e-5
    sol, zdd = _free_fall(task)
    dev = {k: sol.y[k, 2] - z for k, z in CPP_Z.items()}
    assert abs(dev[1]) < 5e-6                          # 0.007 s: too early for the coupler term to show
    assert 1e-5 < abs(dev[50]) < 1e-4                  # the measured model difference, 2.8e-5 m
    assert 5e-4 < abs(dev[100]) < 3e-3                 # 1.34e-3 m
    assert 3e-4 < abs(zdd - CPP_ZDD_1) < 3e-3          # 9.0e-4 m/s^2
    assert sol.y[-1, 2] < -1.2                         # it fell through the base plane as in the C++ run


def test_energy_is_conserved_in_a_high_accuracy_run(task):
    y0 = task.initial_state(X0)
    sol = integrate(task.rhs, (0.0, 0.6), y0, method="dop853", rtol=1e-10, atol=1e-10,
                    t_eval=np.linspace(0.03, 0.6, 20))
    E = []
    for y in sol.y:
        e1, e2, e3, energy = task.checks(0.0, y)
        assert e1 < 1e-12 and e2 < 1e-11 and e3 < 1e-9
        E.append(energy)
    E = np.asarray(E)
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-9


def test_inverse_dynamics_inverts_the_forward_dynamics(task):
    rng = np.random.default_rng(11)
    for x in _random_poses(4, 12):
        xd, xdd = rng.uniform(-0.3, 0.3, 6), rng.uniform(-2, 2, 6)
        tau, Qx = task.inverse_dynamics(None, x, xd, xdd)
        tau_ref, Qx_ref = task.inverse_dynamics_reference(None, x, xd, xdd)
        assert np.allclose(tau, tau_ref, rtol=1e-10, atol=1e-9)
        y = np.r_[x, xd]
        assert np.allclose(task.accelerations(0.0, y, forces=tau)[0], xdd, rtol=1e-9, atol=1e-9)
        task.inputs = tau
        assert np.allclose(task.rhs(0.0, y)[6:], xdd, rtol=1e-9, atol=1e-9)
    task.inputs = np.zeros(6)


def test_heave_profile_and_torques(task):
    t_f = np.sqrt(6 * 0.1 / 7.84)
    assert t_f == pytest.approx(0.27664, abs=5e-6)
    t = np.linspace(0, t_f, 29)
    X, Xd, Xdd = heave_profile(t)
    assert X[0, 2] == pytest.approx(0.3) and X[-1, 2] == pytest.approx(0.4)
    assert abs(Xd[0, 2]) < 1e-15 and abs(Xd[-1, 2]) < 1e-12
    assert np.max(np.abs(Xdd[:, 2])) == pytest.approx(0.8 * 9.8)
    tau = heave_torques(task, t)
    # symmetric heave: all six motors give the same torque; the thesis says it stays positive
    assert np.allclose(tau, tau[:, :1], rtol=1e-6, atol=1e-6 * np.abs(tau).max())
    assert (tau.mean(axis=1) > 0).all()
