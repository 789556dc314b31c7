"""The SRSPM in configuration, actuator and task space (thesis Sec. 2.3-2.5, 4.2-4.4, 6.1).

The extended-configuration-space (ECS) formulations are the reference: same parameters, an independent
model (24 coordinates, platform pose as coordinates), so agreement checks the configuration-space model's
platform frame, its composed derivation and the three mappings.
"""

import dataclasses

import numpy as np
import pytest
import sympy as sp

import pmdyn
from pmdyn.errors import ParameterError, SimulationError, SingularityError
from pmdyn.mechanisms.srspm import specification as ecs
from pmdyn.mechanisms.srspm.classical import CLASSICAL, Actuator, Configuration, Task, configuration_model
from pmdyn.kinematics.rotations import cayley, rot_z
from pmdyn.mechanisms.srspm.kinematics import ik, ik_acceleration, ik_jacobian, ik_velocity
from pmdyn.mechanisms.srspm.description import parameter_values
from pmdyn.mechanisms.srspm.configuration import check_platform_frame, platform_pose_numeric
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

from conftest import assert_kernel_equals_reference

X0 = [0, 0, 1.1, 0, 0, 0]
T_SAFE = 0.45          # before the actuator-space singular pose (t ~ 0.4876 s)


@pytest.fixture(scope="module", autouse=True)
def registered():
    """The classical formulations registered for simulate() (the merge into FORMULATIONS comes later)."""
    with pytest.MonkeyPatch.context() as mp:
        for name, cls in CLASSICAL.items():
            mp.setitem(ecs.FORMULATIONS, name, cls)
        yield


@pytest.fixture(scope="module")
def params():
    return SRSPMParameters.thesis()


@pytest.fixture(scope="module")
def model():
    return configuration_model()


@pytest.fixture(scope="module")
def p(model, params):
    return model.parameters(parameter_values(params))


def _random_pose(rng):
    return np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.8, 1.4), rng.uniform(-0.25, 0.25, 3)]


def _ik_q(params, x):
    theta, phi, psi = ik(params, x)
    return np.r_[phi, psi, theta]


# ---------------------------------------------------------------------------------------------------
# the platform frame (conventions §4.1, §8 item 10)
def test_platform_pose_from_tips_equals_ecs_pose(params, model, p):
    """At IK configurations the tips give back the ECS pose: p exactly, R = cayley(c) (columns = body axes).

    All quantities are O(1) and computed in a few dozen double operations, so 1e-12 is rounding with a wide
    margin; the companion's row-stacked matrix (R^T) would miss by O(|c|) at these tilted poses.
    """
    mech = model.mechanism
    body = mech.bodies[0]
    args = list(mech.coordinates) + list(mech.parameters)
    pos = sp.lambdify(args, body.position, "numpy")
    rot = sp.lambdify(args, body.rotation, "numpy")
    form = Configuration(params)
    rng = np.random.default_rng(11)
    for _ in range(10):
        x = _random_pose(rng)
        q = _ik_q(params, x)
        Rc = cayley(x[3:])
        p_num, R_num = platform_pose_numeric(params, q)
        assert np.max(np.abs(p_num - x[:3])) < 1e-12 and np.max(np.abs(R_num - Rc)) < 1e-12
        assert np.max(np.abs(np.asarray(pos(*q, *p), float).ravel() - x[:3])) < 1e-12     # the symbolic body
        assert np.max(np.abs(np.asarray(rot(*q, *p), float) - Rc)) < 1e-12
        assert np.max(np.abs(Rc - Rc.T)) > 1e-2                                      # rows != columns here
        assert np.max(np.abs(form.pose(q) - x)) < 1e-12
        eta, _ = model.constraints(q, p)
        assert np.max(np.abs(eta)) < 1e-12                                           # IK is on the manifold


def test_kinetic_energy_equals_the_extended_model(params, model, p):
    """Same physical motion, two independent models: T and V agree (1e-12 relative: rounding only).

    This pins the platform's inertia frame: with the body-frame inertia paired with a world-frame angular
    velocity (the companion's mix-up) T would differ by O(1e-2) relative for these tilted, turning poses."""
    ext = ecs.extended_model()
    pe = ext.parameters(parameter_values(params))
    rng = np.random.default_rng(12)
    for _ in range(5):
        x, xd = _random_pose(rng), rng.uniform(-1, 1, 6)
        q = _ik_q(params, x)
        ld, phid, psid = ik_velocity(params, x, xd)
        qd = np.r_[phid, psid, ld]
        T1, V1 = model.energy(q, qd, p)
        T2, V2 = ext.energy(np.r_[x, q], np.r_[xd, qd], pe)
        assert abs(T1 - T2) < 1e-12 * T2 and abs(V1 - V2) < 1e-12 * abs(V2)


def test_frame_construction_assumptions_are_checked(params):
    rotated = dataclasses.replace(params, platform_points=params.platform_points @ rot_z(0.2).T)
    with pytest.raises(ParameterError, match="a_l1 - a_l6"):
        check_platform_frame(rotated)
    with pytest.raises(ParameterError):
        Configuration(rotated)


# ---------------------------------------------------------------------------------------------------
# the generated model
def test_kernel_fast_path_equals_reference(model, p):
    """Jointly CSE'd C kernel vs the plain symbolic expressions (graph evaluation, no CSE), as for the ECS model."""
    assert_kernel_equals_reference(model, p, np.r_[np.zeros(12), 1.2 * np.ones(6)], 6, spread=0.6, energy=True)


def _body_functions(mech, p):
    """Per body: mass, inertia and an exact numeric function of q giving position, its Jacobian, the
    rotation and its partial derivatives, straight from the description (no composition)."""
    q = list(mech.coordinates)
    values = dict(zip(mech.parameters, p))
    out = []
    for b in mech.bodies:
        pos, R = sp.Matrix(b.position).xreplace(values), sp.Matrix(b.rotation).xreplace(values)
        f = sp.lambdify(q, [pos.jacobian(q), R] + [R.diff(qk) for qk in q], "numpy", cse=True)
        out.append((float(b.mass.xreplace(values)), np.array(b.inertia.xreplace(values), dtype=float), f))
    return out


def _jacobians(f, q):
    vals = f(*q)
    R = np.asarray(vals[1], dtype=float)
    Jw = np.empty((3, 18))
    for k in range(18):
        W = R.T @ np.asarray(vals[2 + k], dtype=float)
        Jw[:, k] = W[2, 1], W[0, 2], W[1, 0]                   # vee, as the engine takes it
    return np.asarray(vals[0], dtype=float), Jw


def _numeric_terms(bodies, q, qd, g, eps=1e-6):
    """M, h, G from the engine's body formulas evaluated numerically: Jw_k = vee(R^T dR/dq_k) from exact
    derivatives, the bias (dJ/dt) qd by a central difference of J along qd."""
    M, h, G = np.zeros((18, 18)), np.zeros(18), np.zeros(18)
    for m, I, f in bodies:
        Jv, Jw = _jacobians(f, q)
        Jvp, Jwp = _jacobians(f, q + eps * qd)
        Jvm, Jwm = _jacobians(f, q - eps * qd)
        a_bias = (Jvp - Jvm) @ qd / (2 * eps)
        al_bias = (Jwp - Jwm) @ qd / (2 * eps)
        w = Jw @ qd
        M += m * Jv.T @ Jv + Jw.T @ I @ Jw
        h += m * Jv.T @ a_bias + Jw.T @ (I @ al_bias + np.cross(w, I @ w))
        G += -m * Jv.T @ np.array([0.0, 0.0, -g])
    return M, h, G


def test_composed_derivation_equals_the_body_formulas(model, p, params):
    """The composed derivation (platform through its pose entries and the tips) against the engine's body
    formulas evaluated numerically from the description itself. M and G: exact on both sides (1e-11
    relative). h: the central difference of J along qd with eps = 1e-6 has truncation ~eps^2 = 1e-12 and
    rounding ~1e-16/eps = 1e-10 relative, so 1e-7 relative; a wrong chain-rule term is O(1)."""
    bodies = _body_functions(model.mechanism, p)
    rng = np.random.default_rng(5)
    states = []
    for _ in range(2):                                           # on the manifold, tangent velocities
        x, xd = _random_pose(rng), rng.uniform(-1, 1, 6)
        ld, phid, psid = ik_velocity(params, x, xd)
        states.append((_ik_q(params, x), np.r_[phid, psid, ld]))
    q = rng.uniform(-0.5, 0.5, 18) + np.r_[np.zeros(12), np.ones(6)]
    states.append((q, rng.uniform(-1, 1, 18)))                   # off the manifold: the same identity
    for q, qd in states:
        T = model.evaluate(q, qd, None, p)
        M, h, G = _numeric_terms(bodies, q, qd, params.gravity)
        assert np.allclose(T.M, M, rtol=0, atol=1e-11 * np.abs(M).max())
        assert np.allclose(T.G, G, rtol=0, atol=1e-11 * np.abs(G).max())
        assert np.allclose(T.h, h, rtol=0, atol=1e-7 * np.abs(h).max()), np.abs(T.h - h).max()


def test_mass_matrix_symmetric_positive_definite(model, p, params):
    rng = np.random.default_rng(8)
    for k in range(8):
        q = _ik_q(params, _random_pose(rng)) if k < 6 else rng.uniform(-0.5, 0.5, 18) + np.r_[[0] * 12, [1] * 6]
        M = model.evaluate(q, rng.uniform(-1, 1, 18), None, p).M
        assert np.array_equal(M, M.T)
        ev = np.linalg.eigvalsh(M)
        assert ev.min() > 1e-6 * ev.max()              # measured min/max ~ 1e-3: well conditioned, not borderline


# ---------------------------------------------------------------------------------------------------
# the mappings
def test_actuator_and_task_velocity_maps_match_the_closed_form_ik(params):
    """Configuration-space initial velocities, qdot = J_q,theta ldot (actuator) and S xdot =
    J_q,theta J_theta,x xdot (task) against the analytic IK rates; the task bias c against the closed-form accelerations at xddot = 0. All O(1) with conditioning
    ~1e2 here, so 1e-10 is rounding with margin; a missing bias term would be O(|xdot|^2)."""
    act, task, conf = Actuator(params), Task(params), Configuration(params)
    rng = np.random.default_rng(9)
    for _ in range(5):
        x, xd = _random_pose(rng), rng.uniform(-0.5, 0.5, 6)
        ld, phid, psid = ik_velocity(params, x, xd)
        qd_ik = np.r_[phid, psid, ld]
        y = conf.initial_state(x, xd)                           # consistent initial velocities: J qd = 0
        _, J = conf.model.constraints(y[:18], conf.p)
        assert np.allclose(y[18:], qd_ik) and np.max(np.abs(J @ y[18:])) < 1e-12
        y = act.initial_state(x, xd)
        q, qd, _ = act.expand(y)
        assert np.allclose(q, _ik_q(params, x), atol=1e-12) and np.allclose(qd, qd_ik, atol=1e-10)
        yt = task.initial_state(x, xd)
        q, qd, factored = task.expand(yt)
        assert np.allclose(factored[0], ik_jacobian(params, x), atol=1e-10)
        assert np.allclose(qd, qd_ik, atol=1e-10)
        T = task.model.evaluate(q, qd, None, task.p)
        ldd, phidd, psidd = ik_acceleration(params, x, xd, np.zeros(6))
        assert np.allclose(task.bias(yt, T.gamma, factored), np.r_[phidd, psidd, ldd], atol=1e-10)


# ---------------------------------------------------------------------------------------------------
# the free fall (thesis Sec. 4.1, 6.1)
@pytest.fixture(scope="module")
def reference_fall():
    return pmdyn.simulate(X0, formulation="ecs-task", method="dop853", rtol=1e-10, atol=1e-10, t_end=T_SAFE,
                          samples=9)


@pytest.mark.parametrize("name", ["configuration", "actuator", "task", "ecs-actuator"])
def test_free_fall_agrees_with_the_extended_space(name, reference_fall):
    """Up to t = 0.45 s (before the singular pose) every formulation follows the ECS task-space run.

    Each dop853 run at rtol = atol = 1e-10 carries a global error of ~1e-10 here (measured 1.5e-10 m);
    1e-8 leaves a 60-fold margin, while a modelling error (inertia frame, a bias term) shows as >= 1e-5."""
    traj = pmdyn.simulate(X0, formulation=name, method="dop853", rtol=1e-10, atol=1e-10, t_end=T_SAFE,
                          samples=9, checks=True)
    ref = reference_fall
    assert np.allclose(traj.t, ref.t)
    assert np.max(np.abs(traj.pose - ref.pose)) < 1e-8
    assert np.max(np.abs(traj.legs - ref.legs)) < 1e-8
    assert np.allclose(traj.energy, ref.energy, rtol=1e-9)
    assert ref.pose[-1, 2] < 0.12                     # it really fell (z from 1.1 to 0.113 m)
    e1, e2, e3 = traj.checks.T
    # constraints: held by Newton-Raphson / the IK to rounding, in configuration space only to the
    # integration error (no stabilisation: thesis Fig. 4.1-4.3)
    bound = 1e-9 if name == "configuration" else 1e-12
    assert e1.max() < bound and e2.max() < 10 * bound and e3.max() < 1e-11


def test_configuration_space_conserves_energy():
    """Free fall at tight tolerance: delta E stays at the integration error (1e-12 tolerances give
    |delta E| ~ 1e-10 %; the bound 1e-8 % is 100x that, a wrong h gives ~1e-2 %)."""
    traj = pmdyn.simulate(X0, formulation="configuration", method="dop853", rtol=1e-12, atol=1e-12,
                          t_end=T_SAFE, samples=9, checks=True)
    assert np.max(np.abs(traj.delta_energy_percent)) < 1e-8
    assert traj.checks[:, 0].max() < 1e-10                 # max|eta| measured 3e-12


def test_actuator_space_stops_at_the_singular_pose(params):
    """With the thesis's solver settings (GSL rkf45, 1e-6) the run stops at the gain-type singularity
    (legs at the coplanar length ~0.5 m): a SimulationError whose message gives time and condition number,
    and whose cause records det(J_eta,phi) and its condition number there."""
    with pytest.raises(SimulationError) as info:
        pmdyn.simulate(X0, formulation="actuator", t_end=1.0)
    exc, traj = info.value, info.value.partial
    cause = exc.cause
    assert isinstance(cause, SingularityError) and cause.matrix == "J_eta,phi"
    assert 0.48 < cause.time < 0.49 and traj.status == "stopped" and traj.t[-1] == pytest.approx(0.48)
    msg = str(exc)
    assert "condition number" in msg and "t = 0.487" in msg and "det" in msg
    assert cause.jacobian_cond > 1e6 and abs(cause.jacobian_det) < 1e-12
    # at t = 0.48 s: legs ~0.5005 m and z = 0.022203 m as in the companion's C++ output (6 digits printed;
    # both runs at error control 1e-6)
    assert np.all(np.abs(traj.legs[-1] - 0.5005) < 5e-4)
    assert abs(traj.pose[-1, 2] - 0.022203) < 2e-5
    # det(J_eta,phi) at t = 0.48 s (the thesis: 3.44e-9 at its stop, 0.48 s)
    act = Actuator(params)
    act.initial_state(X0)
    for row in traj.state:
        q = act.configuration(row[:6])
    det, cond = act.passive_jacobian(q)
    assert 1e-9 < det < 1e-7 and cond < 1e4


def test_singular_matrix_errors_name_matrix_time_and_condition(params):
    """At the coplanar pose J_eta,phi is exactly rank deficient: the task formulation refuses it."""
    task = Task(params)
    with pytest.raises(SingularityError) as info:
        task.rhs(0.25, task.initial_state([0, 0, 0, 0, 0, 0]))
    exc = info.value
    assert exc.matrix == "J_eta,phi" and exc.time == 0.25 and exc.cond > 1e12
    assert "J_eta,phi" in str(exc) and "t = 0.25" in str(exc) and "condition number" in str(exc)
