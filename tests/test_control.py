"""Computed-torque tracking (pmdyn.control, thesis Chapter 7)."""

import math

import numpy as np
import pytest

from pmdyn.control import ComputedTorque, circle, error_ode_solution, lissajous, rectangle, simulate_tracking
from hand_kinematics import leg_kinematics
from pmdyn.control.tracking import KP, KV
from pmdyn.errors import KinematicsError, ParameterError, SingularityError
from pmdyn.mechanisms.srspm.specification import ExtendedTask
from pmdyn.mechanisms.srspm.kinematics import ik, ik_acceleration, ik_velocity, leg_jacobian


@pytest.fixture(scope="module")
def task():
    return ExtendedTask()


@pytest.mark.parametrize("ref", [circle(), lissajous(), rectangle(1.0), rectangle(0.5)], ids=lambda r: r.name)
def test_trajectory_derivatives_match_finite_differences(ref):
    h = 1e-6
    for t in np.linspace(0.05, ref.duration - 0.05, 23):
        if any(abs(t - b) < 1e-3 for b in ref.breakpoints):
            continue
        x, xd, xdd = ref(t)
        assert np.all(x[3:] == 0) and np.all(xd[3:] == 0)
        np.testing.assert_allclose((ref(t + h)[0] - ref(t - h)[0]) / (2 * h), xd, atol=1e-8)
        np.testing.assert_allclose((ref(t + h)[1] - ref(t - h)[1]) / (2 * h), xdd, atol=1e-6)


def test_trajectory_shapes():
    c = circle()
    assert np.allclose(c(0)[0][:3], [-0.3, 0, 1]) and np.allclose(c(math.pi)[0][:3], [-0.3, 0, 1])
    radii = np.linalg.norm(c.path(np.linspace(0, math.pi, 50))[:, :2], axis=1)
    assert np.allclose(radii, 0.3)
    r = rectangle(1.0)
    assert np.allclose([r(k)[0][:2] for k in range(5)], [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5], [0.5, 0.5]])
    assert np.allclose(r(0.5)[1][:3], [-1, 0, 0]) and r.breakpoints == (1.0, 2.0, 3.0)
    L = lissajous()
    assert np.allclose(L(0)[0][:3], [-0.4, 0, 1 - 0.4 / 3]) and np.allclose(L(0)[1][:3], [0, 1.6, 0])
    with pytest.raises(ParameterError, match="side_time"):
        rectangle(0.0)


def test_leg_kinematics_matches_the_ik_module(task):
    p = task.params
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = np.array([0, 0, 1.0, 0, 0, 0]) + rng.uniform(-0.2, 0.2, 6)
        v, a = rng.normal(size=6), rng.normal(size=6)
        l, ld, ldd, J = leg_kinematics(p, x, v, a)
        np.testing.assert_allclose(l, ik(p, x)[0], atol=1e-14)
        np.testing.assert_allclose(ld, ik_velocity(p, x, v)[0], atol=1e-13)
        np.testing.assert_allclose(ldd, ik_acceleration(p, x, v, a)[0], atol=1e-12)
        np.testing.assert_allclose(J, leg_jacobian(p, x), atol=1e-14)
        np.testing.assert_allclose(leg_kinematics(p, x, v)[2], ik_acceleration(p, x, v, 0 * a)[0], atol=1e-12)


def test_zero_initial_error_tracks_to_integration_accuracy(task):
    ref = lissajous()
    ctl = ComputedTorque(task, ref)
    x0, xd0, _ = ref(0.0)
    res = simulate_tracking(ctl, x0, xd0, t_end=1.0, samples=50)
    assert res.error.max() < 1e-7
    assert np.abs(res.actuator_error).max() < 1e-7


@pytest.mark.parametrize("ref", [circle(), rectangle(1.0)], ids=lambda r: r.name)
def test_actuator_error_follows_the_linear_error_ode(task, ref):
    # Exact feedback linearisation: thetadd = tau', hence e'' + Kv e' + Kp e = 0 with Kv = 2 sqrt(Kp).
    # e0 ~ 0.2 m and the integrator's tolerances 1e-10 (relative and absolute) on a state of size ~1 keep the
    # global error of the state, and so of e, to ~1e-8; 1e-6 m leaves margin for the error growth along the run.
    ctl = ComputedTorque(task, ref)
    assert ctl.kp == KP and ctl.kv == pytest.approx(2 * math.sqrt(KP)) and KV == ctl.kv
    x0 = ref(0.0)[0].copy()
    x0[:3] /= 1.3
    t_end = 0.9                      # the rectangle's first corner is at 1 s
    res = simulate_tracking(ctl, x0, np.zeros(6), t_end=t_end, samples=90)
    th_d0, thd_d0, _, _ = ctl.desired(0.0)
    e0, ed0 = th_d0 - ik(task.params, x0)[0], thd_d0
    expected = error_ode_solution(res.t, e0, ed0)
    assert np.abs(e0).max() > 0.1
    np.testing.assert_allclose(res.actuator_error, expected, rtol=0, atol=1e-6)


def test_zero_order_hold_runs_and_stays_close(task):
    ref = lissajous()
    ctl = ComputedTorque(task, ref)
    x0, xd0, _ = ref(0.0)
    res = simulate_tracking(ctl, x0, xd0, t_end=0.2, samples=20, hold=1e-3)
    assert 0 < res.error.max() < 1e-3
    assert np.isfinite(res.forces).all()
    with pytest.raises(ParameterError, match="hold"):
        simulate_tracking(ctl, x0, xd0, t_end=0.01, hold=-1.0)


def test_singular_leg_jacobian_raises_naming_time_and_condition(task):
    ctl = ComputedTorque(task, circle())
    # the platform in the base plane with zero orientation: every leg is horizontal, dl/dz = 0
    x = np.array([0, 0, 0, 0, 0, 0.0])
    with pytest.raises(SingularityError) as info:
        ctl.forces(0.25, x, np.zeros(6))
    assert "t = 0.25 s" in str(info.value) and "condition number" in str(info.value)
    assert info.value.time == 0.25 and info.value.cond > 1e12


def test_invalid_pose_raises_kinematics_error(task):
    ctl = ComputedTorque(task, circle())
    with pytest.raises(KinematicsError, match="finite|leg"):
        ctl.forces(0.0, np.array([np.nan, 0, 1, 0, 0, 0]), np.zeros(6))
    with pytest.raises(ParameterError, match="gains"):
        ComputedTorque(task, circle(), kp=-1)
