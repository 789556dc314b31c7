"""Root tracking of the SRSPM forward kinematics (pmdyn.mechanisms.srspm.tracking, thesis Sec. 3.1.2).

Round trips IK -> legs -> tracked pose for Methods 3 and 1, the drift of Method 2 against an a-priori
bound, the behaviour at the coplanar singularity of the free fall, and the error paths.
"""

import numpy as np
import pytest

import pmdyn
from pmdyn.errors import KinematicsError, SingularityError
from pmdyn.mechanisms.srspm import tracking as trk
from pmdyn.mechanisms.srspm.kinematics import ik, ik_acceleration, ik_velocity
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

X0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def params():
    return SRSPMParameters.thesis()


def smooth_trajectory(seed, n=101, duration=1.0):
    """A smooth random pose trajectory around the reference pose: times, x, xdot, xddot."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, n)
    amp = np.r_[0.1, 0.1, 0.1, 0.05, 0.05, 0.05] * rng.uniform(0.5, 1.0, 6)   # m, Cayley
    w = rng.uniform(2.0, 6.0, 6)                                                  # rad/s
    ph = rng.uniform(0.0, 2 * np.pi, 6)
    arg = w * t[:, None] + ph
    return t, X0 + amp * np.sin(arg), amp * w * np.cos(arg), -amp * w * w * np.sin(arg)


@pytest.fixture(scope="module")
def smooth(params):
    t, x, xd, xdd = smooth_trajectory(0)
    legs, phi, psi = ik(params, x)
    ldot = ik_velocity(params, x, xd)[0]
    return t, x, xd, xdd, legs, ldot, np.concatenate([x, phi, psi], axis=1)


@pytest.fixture(scope="module")
def free_fall():
    return pmdyn.simulate(X0, formulation="ecs-task", t_end=0.5, samples=50)


# --- round trips ---------------------------------------------------------------------------------------

def test_newton_round_trip(params, smooth):
    t, x, _, _, legs, _, y = smooth
    r = trk.track_newton(params, t, legs, x[0])
    assert r.method == "newton" and r.q.shape == (len(t), 24)
    assert np.abs(r.pose - x).max() < 1e-10
    assert np.abs(r.q[:, :18] - y).max() < 1e-10         # the U-joint angles too (same branch as the IK)
    assert np.array_equal(r.legs, legs)
    assert r.residual.max() < 1e-12
    assert (r.iterations[1:] >= 1).all() and (r.iterations <= 25).all()
    assert (r.seconds > 0).all() and np.isfinite(r.cond).all()


def test_nearest_round_trip(params, smooth):
    t, x, _, _, legs, _, _ = smooth
    t, x, legs = t[::4], x[::4], legs[::4]               # fewer samples: every sample runs 8 searches
    r = trk.track_nearest(params, t, legs, x[0], n_starts=8, seed=1)
    assert np.abs(r.pose - x).max() < 1e-10
    assert r.residual.max() < 1e-10
    assert (r.n_solutions >= 1).all() and len(r.solutions) == len(t)
    for found in r.solutions:                            # merged: pairwise farther apart than MERGE_TOL
        for i in range(len(found)):
            assert (trk.wrapped_distance(np.delete(found, i, axis=0), found[i]) >= trk.MERGE_TOL).all()
    again = trk.track_nearest(params, t, legs, x[0], n_starts=8, seed=1)
    assert np.array_equal(again.n_solutions, r.n_solutions)   # reproducible with a seed


def test_random_start_fk_finds_the_mirror_pose(params):
    """At the reference legs the search finds the reference pose and its mirror image in the base plane,
    every root closes the loops to 1e-10 m, and the count is reported."""
    legs = ik(params, X0)[0]
    r = trk.track_nearest(params, [0.0], legs[None, :], X0, n_starts=100, seed=0)
    found = r.solutions[0]
    assert r.n_solutions[0] == len(found) >= 2
    mirror = X0 * np.array([1, 1, -1, 1, 1, 1])
    assert np.abs(found[:, :6] - mirror).max(axis=1).min() < 1e-10
    assert np.abs(r.pose[0] - X0).max() < 1e-12          # nearest to the start: the reference pose itself
    kern = trk.ConstraintKernel(params)
    for y in found:
        assert np.abs(kern.full(y, legs)[0]).max() <= trk.ACCEPT_TOL


def test_canonical_merges_u_joint_copies():
    rng = np.random.default_rng(5)
    y = np.r_[rng.normal(size=6), rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)]
    other = y.copy()
    other[6:12] += np.pi + 2 * np.pi * rng.integers(-2, 3, 6)   # phi + pi (+ 2 pi k)
    other[12:18] = np.pi - other[12:18]                          # pi - psi: the same leg axis
    assert trk.wrapped_distance(trk.canonical(other), trk.canonical(y)) < 1e-12
    assert trk.wrapped_distance(np.r_[np.zeros(6), np.full(12, np.pi - 1e-9)],
                                np.r_[np.zeros(6), np.full(12, -np.pi + 1e-9)]) < 1e-8   # no seam


# --- Method 2 ------------------------------------------------------------------------------------------

def test_integration_drift_grows_below_a_priori_bound(params, smooth):
    """Explicit Euler, one step per sample interval h.

    The exact flow of ydot = -J_y^-1 J_l ldot keeps eta constant, so eta at sample N is the sum of the
    one-step defects. An Euler step from a point of the exact solution has the defect
    (h^2/2) d^2/ds^2 eta(y + s f, l(t + s)) = -(h^2/2) J_y yddot + O(h^3), yddot the exact second derivative of
    the dependent coordinates (from the IK accelerations), because d^2/dt^2 eta(y(t), l(t)) = 0 on the
    exact motion. Hence max|eta_N| <= (h^2/2) sum_k max|J_y yddot|(t_k) to leading order; the factor 1.1
    covers the O(h) relative remainder (h = 0.01 s, rates of a few rad/s).
    """
    t, x, xd, xdd, legs, ldot, y = smooth
    _, phidd, psidd = ik_acceleration(params, x, xd, xdd)
    ydd = np.concatenate([xdd, phidd, psidd], axis=1)
    kern = trk.ConstraintKernel(params)
    defect = np.array([np.abs(kern.full(y[k], legs[k])[1] @ ydd[k]).max() for k in range(len(t))])
    h = t[1] - t[0]
    bound = 0.5 * h * h * np.r_[0.0, np.cumsum(defect[:-1])]
    r1 = trk.track_integrate(params, t, legs, ldot, x[0], method="euler")
    r2 = trk.track_integrate(params, t, legs, ldot, x[0], method="euler", substeps=2)
    assert r1.residual[0] < 1e-13                                   # consistent start
    assert (r1.residual[1:] <= 1.1 * bound[1:]).all()               # below the bound ...
    assert (r2.residual[1:] <= 1.1 * bound[1:] / 2).all()
    assert r1.residual[-1] > 10 * r1.residual[1] > 0                # ... and growing
    assert np.all(np.diff(np.maximum.accumulate(r1.residual)) >= 0)
    assert 1.9 < r1.residual[-1] / r2.residual[-1] < 2.1            # first order: the drift halves with h
    assert (r1.iterations[1:] == 1).all() and (r2.steps[1:] == 2).all()


def test_integration_rkf45_drifts_within_tolerance_bound(params, smooth):
    """rkf45 (GSL control): each accepted step's estimated local error is <= 1.1 (atol + rtol |y_i|)
    per component, so max|eta_N| <= 1.1 (atol + rtol max|y|) max||J_y||_inf (accepted steps), to first order."""
    t, x, _, _, legs, ldot, _ = smooth
    tol = 1e-6
    r = trk.track_integrate(params, t, legs, ldot, x[0], method="rkf45", rtol=tol, atol=tol)
    kern = trk.ConstraintKernel(params)
    Jn = max(np.abs(kern.full(r.q[k, :18], legs[k])[1]).sum(axis=1).max() for k in range(len(t)))
    bound = np.cumsum(r.steps) * 1.1 * tol * (1 + np.abs(r.q[:, :18]).max()) * Jn
    assert (r.residual <= bound + 1e-15).all()
    assert r.residual[-1] > 10 * r.residual[1] > 0                  # not projected back: it drifts
    assert np.abs(r.pose - x).max() < 1e-8
    rk4 = trk.track_integrate(params, t, legs, ldot, x[0], method="rk4")
    assert 1e-13 < rk4.residual[-1] < 1e-6


# --- the coplanar singularity of the free fall ---------------------------------------------------------

def test_newton_guard_stops_at_the_coplanar_singularity(params, free_fall):
    tr = free_fall
    ok = tr.t <= 0.47 + 1e-12
    trk.track_newton(params, tr.t[ok], tr.legs[ok], X0, cond_limit=1e3)       # up to 0.47 s: fine
    with pytest.raises(SingularityError) as info:
        trk.track_newton(params, tr.t, tr.legs, X0, cond_limit=1e3)
    msg = str(info.value)
    assert "sample 48" in msg and "t = 0.48 s" in msg
    assert info.value.sample == 48 and info.value.time == pytest.approx(0.48)
    assert 0.50 < tr.legs[48].min() < 0.501                                  # legs ~ 0.5005 m there


def test_newton_without_guard_jumps_to_the_mirror_branch(params, free_fall):
    """Without the guard Newton converges at every sample, but after the platform crosses the base plane
    (z changes sign between 0.48 and 0.49 s) it follows the mirror image above the plane: a silent jump."""
    tr = free_fall
    r = trk.track_newton(params, tr.t, tr.legs, X0)
    assert r.residual.max() < 1e-12
    before, after = tr.t < 0.485, tr.t > 0.485
    assert np.abs(r.pose[before] - tr.pose[before]).max() < 1e-10
    assert (tr.pose[after, 2] < 0).all() and (r.pose[after, 2] > 0).all()
    assert np.allclose(r.pose[after, 2], -tr.pose[after, 2], atol=1e-6)
    ldot = ik_velocity(params, tr.pose, tr.state[:, 6:])[0]
    m2 = trk.track_integrate(params, tr.t, tr.legs, ldot, X0, method="rkf45")
    assert (m2.pose[after, 2] < 0).all()                # Method 2 carries the velocity through the fold


# --- error paths ---------------------------------------------------------------------------------------

def test_infeasible_legs_name_the_sample(params):
    legs = np.tile(ik(params, X0)[0], (5, 1))
    legs[3] = 0.3                                        # shorter than the coplanar length 0.50006 m
    with pytest.raises((KinematicsError, SingularityError)) as info:
        trk.track_newton(params, np.arange(5) * 0.01, legs, X0)
    assert "sample 3" in str(info.value) and "t = 0.03 s" in str(info.value)
    with pytest.raises(KinematicsError, match="sample 3"):
        trk.track_nearest(params, np.arange(5) * 0.01, legs, X0, n_starts=3)


def test_bad_input(params):
    legs = np.tile(ik(params, X0)[0], (3, 1))
    t = [0.0, 0.1, 0.2]
    with pytest.raises(KinematicsError, match="legs must have shape"):
        trk.track_newton(params, t, legs[:2], X0)
    with pytest.raises(KinematicsError, match="increase strictly"):
        trk.track_newton(params, [0.0, 0.2, 0.1], legs, X0)
    with pytest.raises(KinematicsError, match="x0 must be"):
        trk.track_newton(params, t, legs, X0[:3])
    bad = legs.copy()
    bad[1, 2] = -1.0
    with pytest.raises(KinematicsError, match="leg 3 .* sample 1"):
        trk.track_newton(params, t, bad, X0)
    with pytest.raises(KinematicsError, match="ldot must have"):
        trk.track_integrate(params, t, legs, legs[:2], X0)
    with pytest.raises(KinematicsError, match="unknown integrator"):
        trk.track_integrate(params, t, legs, 0 * legs, X0, method="midpoint")
