"""Cross-validation of the 6-RSS dynamics against Pinocchio (issue 14 point 3; conventions §8 item 13).

The peer (:mod:`pmdyn.mechanisms.six_rss.pinocchio`) builds the 6-RSS as a closed-loop rigid-body system with the
coupler turning with its world-axes angles R_y(phi) R_x(psi), and closes the 12 loop joints with exact
acceleration constraints. pmdyn's consistent coupler model must agree with it to round-off in the
accelerations and to the RK4 error in 1 s-scale runs; the companion's coupler (``coupler="companion"``) must
not. Pinocchio is an optional extra: without it these tests skip with the reason; with
``PMDYN_REQUIRE_PEERS=1`` (CI) a missing peer is a failure.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_peer

from pmdyn.mechanisms.six_rss.specification import SixRSSTask, heave_profile
from pmdyn.mechanisms.six_rss.description import SixRSSParameters, ik
from pmdyn.simulation.integrators import integrate

pin = require_peer("pinocchio", "Pinocchio", "pin")

from pmdyn.mechanisms.six_rss import pinocchio as ps  # noqa: E402

#: the companion's free-fall start (conventions §5)
X_FALL = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
T_FALL = 0.4                     # s: the platform falls 0.78 m, to z = 0.32, before the cranks leave their branch
#: the heave of conventions §6 (0.3 -> 0.4 m), on a round time so that the RK4 grid ends where the profile's
#: acceleration jumps (a fixed-step method loses its order across a jump)
T_HEAVE = 0.28
DT = 1e-3
#: the issue's requirement; the runs below are measured far inside it (RK4 at dt = 1 ms, pose / crank angles:
#: free fall 3.0e-12 / 1.2e-10, heave 5.4e-12 / 1.7e-11, constant torques 1.9e-10 / 3.1e-10: RK4's own error,
#: fourth order as the heave test checks), and TOL keeps a margin of >= 3x over the worst of them while being
#: 1e5x below the companion model's differences (1.7e-4 to 3.0e-3)
ISSUE_TOL = 1e-7
TOL = 1e-9


@pytest.fixture(scope="module")
def peer():
    return ps.build(SixRSSParameters.thesis())


@pytest.fixture(scope="module")
def task(peer):
    return SixRSSTask(peer.params)


@pytest.fixture(scope="module")
def companion(peer):
    return SixRSSTask(peer.params, coupler="companion")


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.r_[rng.uniform(-0.05, 0.05, 2), rng.uniform(0.35, 1.1), rng.uniform(-0.05, 0.05, 3)]
        yield x, rng.uniform(-0.3, 0.3, 6)


def _heave_torques(task):
    def torques(t):
        X, Xd, Xdd = heave_profile(np.atleast_1d(t), t_f=T_HEAVE)
        return task.inverse_dynamics(0.0, X[0], Xd[0], Xdd[0])[0]
    return torques


def _reference(form, x0, t_end, samples, torques=None):
    """pmdyn's DOP853 1e-12 run of ``form`` under torques (None, a constant, or a function of t)."""
    def rhs(t, y):
        form.inputs = np.zeros(6) if torques is None else (torques(t) if callable(torques) else torques)
        return form.rhs(t, y)
    try:
        sol = integrate(rhs, (0.0, t_end), form.initial_state(x0), method="dop853", rtol=1e-12, atol=1e-12,
                        t_eval=np.linspace(0.0, t_end, samples + 1))
    finally:
        form.inputs = np.zeros(6)
    return sol.y[:, :6], np.array([ik(form.params, x)[0] for x in sol.y[:, :6]])


def test_model_built_from_parameters():
    P = SixRSSParameters.thesis()
    sys = ps.build(P)
    m = sys.model
    assert (m.nq, m.nv, len(sys.cmodels)) == (43, 42, 12)       # 42 velocities - 36 constraints = 6 dof
    assert np.isclose(sum(I.mass for I in m.inertias), P.platform_mass + 6 * (P.crank_mass + P.coupler_mass),
                      rtol=1e-14)
    assert np.allclose(m.gravity.linear, [0.0, 0.0, -P.gravity], rtol=0, atol=0)
    for i, c in enumerate(sys.cranks):
        assert np.array_equal(m.jointPlacements[c].translation, P.base_points[i])
        assert np.allclose(m.inertias[c].lever, [0.0, 0.0, P.crank_com], rtol=0, atol=0)
        assert np.allclose(m.inertias[c].inertia, P.crank_inertia, rtol=0, atol=1e-18)
        rx = sys.couplers[i][2]
        assert np.allclose(m.inertias[rx].lever, [0.0, 0.0, P.coupler_com], rtol=0, atol=0)
        assert np.allclose(m.inertias[rx].inertia, P.coupler_inertia, rtol=0, atol=1e-18)
    # another mass distribution must follow the parameters too (a typed-in number would not)
    Q = SixRSSParameters(**{**{k: getattr(P, k) for k in P.__dataclass_fields__}, "platform_mass": 3.0,
                            "coupler_com": 0.2, "gravity": 9.81})
    sq = ps.build(Q)
    assert sq.model.inertias[sq.ff].mass == 3.0 and sq.model.gravity.linear[2] == -9.81
    assert sq.model.inertias[sq.couplers[0][2]].lever[2] == 0.2


def test_state_maps_close_the_loops_and_round_trip(peer, task):
    for x, xd in _states(5, 1):
        q, v = ps.to_pinocchio(peer, x, xd)
        pos, vel = ps.loop_closure(peer, q, v)
        assert pos < 1e-14 and vel < 1e-13
        th, thd = task.crank_rates(x, xd)
        assert np.allclose(ps.cranks(peer, q), th, rtol=0, atol=1e-15)
        assert np.allclose(v[peer.v_theta], thd, rtol=0, atol=1e-13)
        x2, xd2 = ps.from_pinocchio(peer, q, v)
        assert np.allclose(x2, x, rtol=0, atol=1e-15) and np.allclose(xd2, xd, rtol=0, atol=1e-14)


def _worst(sys, form, seed, forced):
    rng = np.random.default_rng(seed)
    worst = 0.0
    for x, xd in _states(6, seed):
        tau = rng.uniform(-50.0, 50.0, 6) if forced else np.zeros(6)
        q, v = ps.to_pinocchio(sys, x, xd)
        xdd_pin = ps.task_acceleration(sys, q, v, ps.forward_dynamics(sys, q, v, tau))
        xdd = form.accelerations(0.0, np.r_[x, xd], forces=tau)[0]
        worst = max(worst, float(np.max(np.abs(xdd_pin - xdd)) / np.max(np.abs(xdd))))
    return worst


@pytest.mark.parametrize("forced", [False, True], ids=["unforced", "torques"])
def test_accelerations_match_the_consistent_coupler_only(peer, task, companion, forced):
    """Pinocchio's constraintDynamics vs pmdyn's ECS -> task accelerations at consistent states.

    Measured worst relative differences: consistent coupler 5e-16 (round-off), companion coupler 3e-3 to 1.2e-2
    (its angular velocity R_z R_x R_y R_x is not that of the body it places)."""
    err = _worst(peer, task, 3 + forced, forced)
    err_companion = _worst(peer, companion, 3 + forced, forced)
    print(f"worst relative acceleration difference: consistent {err:.1e}, companion {err_companion:.1e}")
    assert err < 1e-12
    assert err_companion > 1e-3


def test_free_fall_matches(peer, task, companion):
    """0.4 s free fall from the companion's start: Pinocchio RK4 (1 ms) vs pmdyn DOP853 1e-12."""
    run = ps.simulate_rk4(peer, X_FALL, t_end=T_FALL, dt=DT, samples=40)
    ref, ref_theta = _reference(task, X_FALL, T_FALL, 40)
    ref_c, _ = _reference(companion, X_FALL, T_FALL, 40)
    dev = float(np.max(np.abs(run.pose - ref)))
    dev_theta = float(np.max(np.abs(run.cranks - ref_theta)))
    dev_c = float(np.max(np.abs(run.pose - ref_c)))
    print(f"free fall: pose {dev:.1e}, cranks {dev_theta:.1e}, companion pose {dev_c:.1e}, "
          f"loop closure {run.violation[:, 0].max():.1e} m")
    assert dev < TOL and dev_theta < TOL <= ISSUE_TOL
    assert dev_c > 1e-4                      # measured 3.0e-3 (in c1: the companion coupler tilts the platform)
    assert run.violation[:, 0].max() < 1e-9
    assert ref[0, 2] - ref[-1, 2] > 0.7      # it really fell


def test_heave_matches_and_follows_the_profile(peer, task, companion):
    """The heave torques from pmdyn's inverse dynamics, applied open loop in both engines: the peer's platform
    follows the profile; the companion-coupler model under the same torques does not."""
    torques = _heave_torques(task)
    x0 = heave_profile([0.0], t_f=T_HEAVE)[0][0]
    run = ps.simulate_rk4(peer, x0, t_end=T_HEAVE, dt=DT, torques=torques, samples=28)
    coarse = ps.simulate_rk4(peer, x0, t_end=T_HEAVE, dt=2 * DT, torques=torques, samples=28)
    ref, ref_theta = _reference(task, x0, T_HEAVE, 28, torques)
    ref_c, _ = _reference(companion, x0, T_HEAVE, 28, torques)
    profile = heave_profile(run.t, t_f=T_HEAVE)[0]
    dev, dev2 = float(np.max(np.abs(run.pose - ref))), float(np.max(np.abs(coarse.pose - ref)))
    dev_theta = float(np.max(np.abs(run.cranks - ref_theta)))
    dev_c = float(np.max(np.abs(run.pose - ref_c)))
    print(f"heave: pose {dev:.1e} (dt = 2 ms: {dev2:.1e}), cranks {dev_theta:.1e}, companion {dev_c:.1e}")
    assert dev < TOL and dev_theta < TOL
    assert np.max(np.abs(run.pose - profile)) < TOL
    assert 8.0 < dev2 / dev < 24.0           # RK4's fourth order: nothing else limits the agreement
    assert dev_c > 1e-5                      # measured 5.0e-4
    assert run.pose[-1, 2] - run.pose[0, 2] > 0.099


def test_constant_asymmetric_torques_match(peer, task, companion):
    """Static torques at z = 0.35 plus +-10..40 N m offsets: the platform translates and rotates."""
    x0 = np.array([0.0, 0.0, 0.35, 0.0, 0.0, 0.0])
    tau = task.inverse_dynamics(0.0, x0, np.zeros(6), np.zeros(6))[0] + np.array([30.0, -20.0, 10.0, 40.0, -30.0, 20.0])
    run = ps.simulate_rk4(peer, x0, t_end=0.3, dt=DT, torques=tau, samples=30)
    ref, ref_theta = _reference(task, x0, 0.3, 30, tau)
    ref_c, _ = _reference(companion, x0, 0.3, 30, tau)
    dev = float(np.max(np.abs(run.pose - ref)))
    dev_theta = float(np.max(np.abs(run.cranks - ref_theta)))
    dev_c = float(np.max(np.abs(run.pose - ref_c)))
    print(f"constant torques: pose {dev:.1e}, cranks {dev_theta:.1e}, companion {dev_c:.1e}, "
          f"moved {np.abs(ref[-1] - x0).round(4)}")
    assert dev < TOL and dev_theta < TOL
    assert dev_c > 1e-5                      # measured 1.7e-4
    assert np.max(np.abs(ref[-1, :3] - x0[:3])) > 1e-2 and np.max(np.abs(ref[-1, 3:])) > 1e-3
