"""Cross-validation of the 6-RSS dynamics against Pinocchio (issue 14 point 3, issue 22 point 3; conventions §8
item 13).

The peer (:mod:`pmdyn.mechanisms.six_rss.pinocchio`) builds the 6-RSS as a closed-loop rigid-body system whose
couplers hang on spherical joints (three rotations, their spin about their own axis free, their full inertia)
and closes the 12 loop joints with exact acceleration constraints; it shares neither pmdyn's derivation nor its
Routh reduction of the spin. pmdyn's default ``coupler="free"`` model must agree with it to round-off in the
accelerations and to the RK4 error in 0.3 s-scale runs; the ``"slaved"`` model (spin tied to the two angles)
must differ by a measurable amount, and agree instead with the peer built the same slaved way; the
companion's coupler must not agree with either. Pinocchio is an optional extra: without it these tests skip
with the reason; with ``PMDYN_REQUIRE_PEERS=1`` (CI) a missing peer is a failure.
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
#: a tilted, shifted start: every leg moves differently, so the couplers' spins are excited in the slaved model
X_TILT = np.array([0.03, -0.02, 1.0, 0.06, -0.04, 0.05])
#: the heave of conventions §6 (0.3 -> 0.4 m), on a round time so that the RK4 grid ends where the profile's
#: acceleration jumps (a fixed-step method loses its order across a jump)
T_HEAVE = 0.28
DT = 1e-3
#: RK4 at dt = 1 ms against DOP853 at 1e-12: the differences are RK4's own error (fourth order, as the heave
#: test checks), measured ~1e-11 in the pose and ~1e-10 in the crank angles; TOL keeps a margin over them
TOL = 1e-9
#: accelerations at one state: both sides are exact solutions of the same linear system, up to round-off
#: (measured ~1e-15 relative); 1e-12 leaves a margin for the conditioning of the KKT system
ACC_TOL = 1e-12


@pytest.fixture(scope="module")
def peer():
    return ps.build(SixRSSParameters.thesis())


@pytest.fixture(scope="module")
def slaved_peer(peer):
    return ps.build(peer.params, coupler="slaved")


@pytest.fixture(scope="module")
def task(peer):
    return SixRSSTask(peer.params)


@pytest.fixture(scope="module")
def slaved(peer):
    return SixRSSTask(peer.params, coupler="slaved")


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
    # 6 + 6 (1 + 3 + 3) = 48 velocities - 36 constraints = 6 dof of the platform + 6 passive coupler spins
    assert (m.nq, m.nv, len(sys.cmodels)) == (55, 48, 12)
    assert all(m.joints[c[1]].shortname() == "JointModelSpherical" for c in sys.couplers)
    slaved = ps.build(P, coupler="slaved")
    assert (slaved.model.nq, slaved.model.nv, len(slaved.cmodels)) == (43, 42, 12)
    assert np.isclose(sum(I.mass for I in m.inertias), P.platform_mass + 6 * (P.crank_mass + P.coupler_mass),
                      rtol=1e-14)
    assert np.allclose(m.gravity.linear, [0.0, 0.0, -P.gravity], rtol=0, atol=0)
    for i, c in enumerate(sys.cranks):
        assert np.array_equal(m.jointPlacements[c].translation, P.base_points[i])
        assert np.allclose(m.inertias[c].lever, [0.0, 0.0, P.crank_com], rtol=0, atol=0)
        assert np.allclose(m.inertias[c].inertia, P.crank_inertia, rtol=0, atol=1e-18)
        body = sys.coupler_bodies[i]
        assert np.allclose(m.inertias[body].lever, [0.0, 0.0, P.coupler_com], rtol=0, atol=0)
        # the full inertia, its axial term included: the peer does not reduce the spin away
        assert np.allclose(m.inertias[body].inertia, P.coupler_inertia, rtol=0, atol=1e-18)
    # another mass distribution must follow the parameters too (a typed-in number would not)
    Q = SixRSSParameters(**{**{k: getattr(P, k) for k in P.__dataclass_fields__}, "platform_mass": 3.0,
                            "coupler_com": 0.2, "gravity": 9.81})
    sq = ps.build(Q)
    assert sq.model.inertias[sq.ff].mass == 3.0 and sq.model.gravity.linear[2] == -9.81
    assert sq.model.inertias[sq.coupler_bodies[0]].lever[2] == 0.2
    with pytest.raises(ValueError, match="coupler"):
        ps.build(P, coupler="companion")


@pytest.mark.parametrize("which", ["free", "slaved"])
def test_state_maps_close_the_loops_and_round_trip(peer, slaved_peer, task, which):
    sys = peer if which == "free" else slaved_peer
    for x, xd in _states(5, 1):
        q, v = ps.to_pinocchio(sys, x, xd)
        pos, vel = ps.loop_closure(sys, q, v)
        assert pos < 1e-14 and vel < 1e-13
        th, thd = task.crank_rates(x, xd)
        assert np.allclose(ps.cranks(sys, q), th, rtol=0, atol=1e-15)
        assert np.allclose(v[sys.v_theta], thd, rtol=0, atol=1e-13)
        x2, xd2 = ps.from_pinocchio(sys, q, v)
        assert np.allclose(x2, x, rtol=0, atol=1e-15) and np.allclose(xd2, xd, rtol=0, atol=1e-14)
        spin = ps.coupler_spin(sys, q, v)
        if which == "free":
            assert np.max(np.abs(spin)) < 1e-14              # the free couplers start with their spin at rest
        else:
            assert np.max(np.abs(spin)) > 1e-3               # the slaved ones spin with their two angles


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
def test_accelerations_match_the_free_coupler(peer, slaved_peer, task, slaved, companion, forced):
    """Pinocchio's constraintDynamics vs pmdyn's ECS -> task accelerations at 6 random states (poses around
    the workspace, rates up to 0.3, torques up to 50 N m), relative to the largest acceleration.

    Measured: free vs the spherical-joint peer ~1e-15 (round-off); slaved vs the same peer 2e-5 to 3e-5 (what the
    slaved spin's axial inertia changes) but ~1e-15 against the slaved peer; companion ~1e-2."""
    seed = 3 + forced
    err = _worst(peer, task, seed, forced)
    err_slaved = _worst(peer, slaved, seed, forced)
    err_slaved_peer = _worst(slaved_peer, slaved, seed, forced)
    err_companion = _worst(peer, companion, seed, forced)
    print(f"worst relative acceleration difference from the spherical-coupler peer: free {err:.1e}, "
          f"slaved {err_slaved:.1e} (from the slaved peer {err_slaved_peer:.1e}), companion {err_companion:.1e}")
    assert err < ACC_TOL
    assert err_slaved_peer < ACC_TOL
    assert err_slaved > 1e3 * ACC_TOL             # the slaving is measurable, far above round-off
    assert err_companion > 1e-3


def _fall(peer, form, x0, t_end, samples):
    run = ps.simulate_rk4(peer, x0, t_end=t_end, dt=DT, samples=samples)
    ref, ref_theta = _reference(form, x0, t_end, samples)
    return run, float(np.max(np.abs(run.pose - ref))), float(np.max(np.abs(run.cranks - ref_theta)))


@pytest.mark.parametrize("start", ["level", "tilted"])
def test_free_fall_matches_the_spherical_coupler_peer(peer, task, slaved, companion, start):
    """0.4 s free fall from the companion's level start and from a tilted, shifted one: the peer's RK4 (1 ms)
    vs pmdyn's DOP853 1e-12 of the free, slaved and companion models; the trajectories are compared because
    the issue asks for them and they integrate any acceleration difference, RK4's error setting the floor."""
    x0 = X_FALL if start == "level" else X_TILT
    run, dev, dev_theta = _fall(peer, task, x0, T_FALL, 40)
    ref_s, _ = _reference(slaved, x0, T_FALL, 40)
    ref_c, _ = _reference(companion, x0, T_FALL, 40)
    dev_s = float(np.max(np.abs(run.pose - ref_s)))
    dev_c = float(np.max(np.abs(run.pose - ref_c)))
    spin = ps.coupler_spin(peer, run.q, run.v)
    print(f"free fall ({start}): free pose {dev:.1e}, cranks {dev_theta:.1e}; slaved pose {dev_s:.1e}; "
          f"companion pose {dev_c:.1e}; loop closure {run.violation[:, 0].max():.1e} m; "
          f"coupler spin at the end {np.abs(spin).max():.1e} rad/s")
    assert dev < TOL and dev_theta < TOL
    assert dev_s > 10 * TOL                    # the slaved spin is seen by the peer
    assert dev_c > 1e-4
    assert np.abs(spin).max() < 1e-9           # the peer's spin momentum stays zero: the reduction's premise
    assert run.violation[:, 0].max() < 1e-9
    assert run.pose[0, 2] - run.pose[-1, 2] > 0.6      # it really fell


def test_symmetric_free_fall_keeps_its_symmetry(task, slaved):
    """From the level start nothing breaks the three-fold symmetry of the mechanism, so x, y and the yaw
    stay at zero, and so do the tilts c1, c2. The free model keeps all five at round-off; the slaved one
    does not, its world-axes angles R_y(phi) R_x(psi) not being symmetric under a turn of the base."""
    sol = integrate(task.rhs, (0.0, T_FALL), task.initial_state(X_FALL), method="dop853", rtol=1e-12,
                    atol=1e-12, t_eval=np.linspace(0.0, T_FALL, 41))
    sol_s = integrate(slaved.rhs, (0.0, T_FALL), slaved.initial_state(X_FALL), method="dop853", rtol=1e-12,
                      atol=1e-12, t_eval=np.linspace(0.0, T_FALL, 41))
    off = [0, 1, 3, 4, 5]                        # x, y, c1, c2, c3
    asym, asym_s = float(np.max(np.abs(sol.y[:, off]))), float(np.max(np.abs(sol_s.y[:, off])))
    print(f"symmetric free fall: max |x, y, c| free {asym:.1e}, slaved {asym_s:.1e}")
    assert asym < 1e-12
    assert asym_s > 1e3 * 1e-12
    assert sol.y[0, 2] - sol.y[-1, 2] > 0.7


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
