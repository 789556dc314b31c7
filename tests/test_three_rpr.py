"""The planar 3-RPR (issue 14 point 4): description, inverse and complete forward kinematics, task-space
dynamics through the generic formulation (its registered specification ``"3rpr"``,
:mod:`pmdyn.mechanisms.three_rpr.specification`), cross-validation against Pinocchio, computed-torque tracking.

The dynamics are :class:`pmdyn.formulations.extended.TaskSpace` on the 3-RPR's specification, reached by name as
any other mechanism; :func:`pmdyn.simulate` runs it. The peer tests skip without Pinocchio, and fail instead
with ``PMDYN_REQUIRE_PEERS=1``.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import require_peer

from pmdyn import simulate
from pmdyn.errors import KinematicsError
from pmdyn.formulations.extended import TaskSpace, specification
from pmdyn.mechanisms.three_rpr import description as m3

SIX_MODES = np.array([1.05, 0.5, 1.35])     # leg lengths (m) with six assembly modes for the example geometry
X0 = np.array([0.05, -0.05, 0.1])           # a pose inside the workspace (m, m, rad)


@pytest.fixture(scope="module")
def params():
    return m3.ThreeRPRParameters.example()


@pytest.fixture(scope="module")
def task(params):
    return TaskSpace("3rpr", params)


def _acc(task, x, xd, f=None):
    """Task accelerations at (x, xd) under leg forces f (numpy path, the checked one)."""
    return task.accelerations(0.0, np.r_[x, xd], forces=None if f is None else np.asarray(f, float))[0]


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    return [np.r_[rng.uniform(-0.15, 0.15, 2), rng.uniform(-0.6, 0.6)] for _ in range(n)]


def test_description_sizes_and_parameters(params):
    mech = m3.mechanism()
    assert (mech.n, mech.k, len(mech.bodies), len(mech.inputs)) == (9, 6, 7, 3)
    assert {s.name for s in mech.parameters} == set(m3.parameter_values(params))


def test_symbolic_ik_equals_numeric_ik_and_closes_the_loops(params):
    mech = m3.mechanism()
    values, guards = m3.inverse_kinematics()
    vals = m3.parameter_values(params)
    sub = {s: vals[s.name] for s in mech.parameters}
    pose = mech.coordinates[:3]
    f_ik = sp.lambdify([pose], [values[c].xreplace(sub) for c in mech.coordinates[3:]], modules="numpy")
    eta = sp.lambdify([mech.coordinates], list(mech.constraints.xreplace(sub)), modules="numpy")
    f_g = sp.lambdify([pose], [g.xreplace(sub) for _, _, g in guards], modules="numpy")
    for x in _poses(5, 1):
        q = np.r_[x, f_ik(x)]
        assert np.allclose(q, m3.configuration(params, x), rtol=0, atol=1e-15)
        assert np.max(np.abs(eta(q))) < 1e-15
        assert min(f_g(x)) > 0


def test_ik_velocity_is_the_derivative(params):
    rng = np.random.default_rng(4)
    for x in _poses(3, 2):
        xd = rng.normal(size=3)
        h = 1e-6
        num = (m3.ik(params, x + h * xd)[0] - m3.ik(params, x - h * xd)[0]) / (2 * h)
        num_phi = (m3.ik(params, x + h * xd)[1] - m3.ik(params, x - h * xd)[1]) / (2 * h)
        rhod, phid = m3.ik_velocity(params, x, xd)
        assert np.allclose(rhod, num, atol=1e-8) and np.allclose(phid, num_phi, atol=1e-8)


def test_ik_raises_for_bad_input(params):
    with pytest.raises(KinematicsError):
        m3.ik(params, [0.0, 0.0, np.nan])
    with pytest.raises(KinematicsError):
        m3.ik(params, np.r_[params.base_points[0] - params.platform_points[0], 0.0])     # leg 1 of zero length
    with pytest.raises(KinematicsError):
        m3.forward_kinematics(params, [1.0, -0.5, 1.0])


def test_forward_kinematics_recovers_every_pose(params):
    for x in _poses(40, 3):
        modes = m3.forward_kinematics(params, m3.ik(params, x)[0])
        assert len(modes) in (2, 4, 6)
        assert np.min(np.max(np.abs(modes - x), axis=1)) < 1e-11
        for y in modes:                                 # every mode has the given leg lengths
            assert np.max(np.abs(m3.ik(params, y)[0] - m3.ik(params, x)[0])) < 1e-10


def _count_by_scan(params, rho, n=200001):
    """Assembly modes by an independent route: solve (x, y) linearly for each alpha on a fine grid and count the
    sign changes of leg 1's closure residual (no polynomial)."""
    A, B = params.base_points, params.platform_points
    a = np.linspace(-np.pi, np.pi, n)
    c, s = np.cos(a), np.sin(a)
    e = np.stack([c[:, None] * B[:, 0] - s[:, None] * B[:, 1] - A[:, 0],
                  s[:, None] * B[:, 0] + c[:, None] * B[:, 1] - A[:, 1]], axis=-1)       # (n, 3, 2)
    K = 2 * (e[:, 1:] - e[:, :1])
    sq = np.sum(e ** 2, axis=-1) - rho ** 2
    p = np.linalg.solve(K, -(sq[:, 1:] - sq[:, :1])[..., None])[..., 0]
    f = np.sum((p + e[:, 0]) ** 2, axis=-1) - rho[0] ** 2
    return int(np.sum(np.sign(f[1:]) != np.sign(f[:-1])))


@pytest.mark.parametrize("rho", [SIX_MODES, np.array([0.6, 0.6, 0.6]), np.array([1.0, 0.5, 1.4]), None],
                         ids=["six", "equal", "four", "from-X0"])
def test_number_of_assembly_modes_matches_a_scan(params, rho):
    rho = m3.ik(params, X0)[0] if rho is None else rho
    modes = m3.forward_kinematics(params, rho)
    assert len(modes) == _count_by_scan(params, rho)
    if rho is SIX_MODES:
        assert len(modes) == 6


def test_registered_specification_sizes_and_columns(params):
    spec = specification("3rpr")
    assert spec.task == m3.POSE and spec.actuated == ("rho_1", "rho_2", "rho_3")
    assert isinstance(spec.default_parameters(), m3.ThreeRPRParameters)
    form = TaskSpace("3rpr", params)
    assert (form.n_indep, form.n_inputs, form.projection.n, len(form.projection.dep)) == (3, 3, 9, 6)
    assert list(form.task_index) == list(m3.TASK) and list(form.actuated_index) == list(m3.ACTUATED)
    np.testing.assert_array_equal(form.configuration(X0), m3.configuration(params, X0))


def test_compiled_path_matches_the_numpy_path(params):
    fast, num = TaskSpace("3rpr", params), TaskSpace("3rpr", params, compiled=False)
    assert fast.compiled and not num.compiled
    rng = np.random.default_rng(11)
    for x in _poses(4, 9):
        y = np.r_[x, rng.uniform(-0.5, 0.5, 3)]
        fast.inputs = num.inputs = rng.uniform(-20.0, 20.0, 3)
        np.testing.assert_allclose(fast.rhs(0.0, y), num.rhs(0.0, y), rtol=1e-12, atol=1e-12)
        xdd = rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(fast.inverse_dynamics(None, y[:3], y[3:], xdd)[0],
                                   num.inverse_dynamics_reference(None, y[:3], y[3:], xdd)[0], rtol=1e-12, atol=1e-12)


def test_energy_is_conserved_in_free_fall():
    traj = simulate(X0, model="3rpr", t_end=0.3, samples=6, method="dop853", rtol=1e-11, atol=1e-11, checks=True)
    assert traj.header == ["t", "x", "y", "alpha", "rho_1", "rho_2", "rho_3", "energy"]
    assert np.max(np.abs(traj.energy - traj.energy[0])) / np.max(np.abs(traj.energy)) < 1e-9
    assert traj.checks.max() < 1e-12                    # loop closure at position, velocity, acceleration
    assert traj.pose[-1, 1] < X0[1] - 0.05              # it fell
    # the actuator-space formulation (Newton-Raphson on the loops) agrees until, near t = 0.275 s, the fall
    # reaches a forward-kinematics singularity where its reduced mass matrix loses definiteness
    act = simulate(X0, model="3rpr", formulation="ecs-actuator", t_end=0.2, samples=4, method="dop853",
                   rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(act.pose, traj.pose[:5], rtol=0, atol=1e-8)


def test_inverse_dynamics_inverts_the_forward_dynamics(task):
    rng = np.random.default_rng(8)
    for x in _poses(4, 5):
        xd, xdd = rng.uniform(-0.5, 0.5, 3), rng.uniform(-3, 3, 3)
        f = task.inverse_dynamics(None, x, xd, xdd)[0]
        assert np.allclose(_acc(task, x, xd, f), xdd, rtol=0, atol=1e-10)


def _reference(params, x0, t_end, samples, forces=None):
    """pmdyn's run through :func:`pmdyn.simulate` (DOP853 1e-12, constant leg forces or none)."""
    traj = simulate(x0, model="3rpr", params=params, t_end=t_end, samples=samples, method="dop853", rtol=1e-12,
                    atol=1e-12, inputs=forces)
    return traj.pose


@pytest.fixture(scope="module")
def peer(params):
    require_peer("pinocchio", "Pinocchio", "pin")
    from pmdyn.mechanisms.three_rpr import pinocchio as pr
    return pr, pr.build(params)


def test_accelerations_match_pinocchio(peer, task):
    """Measured worst relative difference 6e-16 (round-off)."""
    pr, sys = peer
    rng = np.random.default_rng(0)
    worst = 0.0
    for x in _poses(6, 7):
        xd, f = rng.uniform(-0.5, 0.5, 3), rng.uniform(-20.0, 20.0, 3)
        q, v = pr.to_pinocchio(sys, x, xd)
        a = _acc(task, x, xd, f)
        worst = max(worst, np.max(np.abs(pr.forward_dynamics(sys, q, v, f)[sys.pose] - a)) / np.max(np.abs(a)))
    assert worst < 1e-12


@pytest.mark.parametrize("case", ["free-fall", "leg-forces"])
def test_runs_match_pinocchio(peer, task, params, case):
    """0.3 s runs: Pinocchio RK4 at 1 ms vs the task-space DOP853 1e-12. Measured 8.4e-12 (free fall) and 2.3e-11
    (leg forces), RK4's error;
    the tolerance is the issue's 1e-7 tightened to 1e-9."""
    pr, sys = peer
    forces = None
    if case == "leg-forces":
        forces = task.inverse_dynamics(0.0, X0, np.zeros(3), np.zeros(3))[0] + np.array([4.0, -3.0, 2.0])
    run = pr.simulate_rk4(sys, X0, t_end=0.3, dt=1e-3, forces=forces, samples=30)
    ref = _reference(params, X0, 0.3, 30, forces)
    dev = float(np.max(np.abs(run.pose - ref)))
    print(f"{case}: pose difference {dev:.1e}, loop closure {run.violation.max():.1e} m, "
          f"moved {np.abs(ref[-1] - X0).round(4)}")
    assert dev < 1e-9
    assert run.violation.max() < 1e-9
    assert np.max(np.abs(ref[-1] - X0)) > 1e-2


def test_computed_torque_tracks_a_circle(task):
    """The generic :class:`~pmdyn.control.tracking.ComputedTorque` on the 3-RPR: from an offset start the leg-length
    error follows the linear error ODE exactly (feedback linearisation), and the pose error decays."""
    from pmdyn.control import ComputedTorque, error_ode_solution, simulate_tracking, task_trajectory
    w, r = 2 * np.pi, 0.05

    def circle(t):
        c, s = np.cos(w * t), np.sin(w * t)
        return (X0 + np.array([r * c, r * s, 0.1 * s]), np.array([-r * w * s, r * w * c, 0.1 * w * c]),
                np.array([-r * w * w * c, -r * w * w * s, -0.1 * w * w * s]))

    ctl = ComputedTorque(task, task_trajectory("3rpr-circle", 1.0, circle))
    start = circle(0.0)[0] + np.array([0.01, -0.01, 0.02])
    res = simulate_tracking(ctl, start, circle(0.0)[1], t_end=1.0, samples=10)
    th_d0, thd_d0, _, _ = ctl.desired(0.0)
    th0, thd0 = m3.ik(task.params, start)[0], ctl.kinematics(start, circle(0.0)[1])[1]
    np.testing.assert_allclose(res.actuator_error, error_ode_solution(res.t, th_d0 - th0, thd_d0 - thd0), rtol=0,
                               atol=1e-7)
    assert res.error[0] > 1e-2 and res.error[-1] < 1e-4 * res.error[0]
