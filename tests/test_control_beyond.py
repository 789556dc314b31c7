"""Issue 15: operational-space control, MPC with force limits, the sampled closed loop (pmdyn.control)."""

import numpy as np
import pytest

from pmdyn.control import (ComputedTorque, ModelPredictive, OperationalSpace, circle, error_ode_solution, perturb,
                           rectangle, run_loop, simulate_tracking, summary, task_model)
from pmdyn.control.loop import nominal_peak
from pmdyn.mechanisms.srspm.control import FORCE_LIMIT, NOMINAL_PEAK
from pmdyn.errors import ParameterError
from pmdyn.mechanisms.srspm.specification import ExtendedTask
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters


@pytest.fixture(scope="module")
def task():
    return ExtendedTask()


def test_osc_follows_error_ode_with_exact_plant(task):
    """Continuous OSC on its own model: the task error is the closed-form critically damped solution."""
    ref = circle()
    x_r, xd_r, _ = ref(0.0)
    e0 = np.array([0.01, -0.02, 0.015, 0.01, -0.005, 0.02])
    ed0 = np.array([0.1, 0.0, -0.05, 0.02, 0.0, -0.1])
    res = simulate_tracking(OperationalSpace(task, ref), x_r - e0, xd_r - ed0, t_end=0.15, samples=30)
    e = res.desired - res.pose
    expected = error_ode_solution(res.t, e0, ed0)
    assert np.abs(e - expected).max() < 1e-8


def test_actuator_ctc_does_not_follow_task_error_ode(task):
    """The same check fails for actuator-space computed torque: its PD acts on the leg lengths (the OSC test is
    not vacuous)."""
    ref = circle()
    x_r, xd_r, _ = ref(0.0)
    e0 = np.array([0.01, -0.02, 0.015, 0.01, -0.005, 0.02])
    res = simulate_tracking(ComputedTorque(task, ref), x_r - e0, xd_r, t_end=0.15, samples=30)
    e = res.desired - res.pose
    assert np.abs(e - error_ode_solution(res.t, e0, np.zeros(6))).max() > 1e-5


def test_task_model_maps(task):
    """M_x SPD; A = dl/dx for the SRSPM; OSC forces = A^-T (M_x xdd* + h_x)."""
    ref = circle()
    x, xd, xdd = ref(0.4)
    x = x + 0.01
    M, h, A = task_model(task, x, xd)
    assert np.linalg.eigvalsh(M).min() > 0
    J = task.kinematics(x, xd)[3]
    assert np.abs(A - J).max() < 1e-10 * np.abs(J).max()
    ctl = OperationalSpace(task, ref)
    xr, xdr, xddr = ref(0.4)
    a = xddr + ctl.kv * (xdr - xd) + ctl.kp * (xr - x)
    u = np.linalg.solve(A.T, M @ a + h)
    assert np.abs(ctl.forces(0.4, x, xd) - u).max() < 1e-9 * np.abs(u).max()


def test_zoh_loop_converges_to_continuous(task):
    """The sampled loop with an exact plant approaches the continuous closed loop as the rate grows (first order
    in the sampling time: the hold lags by half a sample)."""
    ref = circle()
    cont = simulate_tracking(ComputedTorque(task, ref), ref(0.0)[0], t_end=0.2, samples=200)
    gaps = []
    for rate in (1000.0, 4000.0):
        res = run_loop(ComputedTorque(task, ref), t_end=0.2, rate=rate)
        every = int(rate // 1000)
        gaps.append(np.abs(res.pose[::every, :3] - cont.pose[:200, :3]).max())
    assert gaps[0] < 5e-4
    assert 2.5 < gaps[0] / gaps[1] < 6.0


def test_delay_uses_previous_measurement(task):
    ref = circle()
    ctl = OperationalSpace(task, ref)
    res = run_loop(ctl, t_end=0.02, delay=1)
    for k in (1, 7, 19):
        expected = ctl.forces(res.t[k], res.pose[k - 1], res.velocity[k - 1])
        assert np.abs(res.demand[k] - expected).max() < 1e-9 * np.abs(expected).max()
        assert np.abs(res.demand[k] - ctl.forces(res.t[k], res.pose[k], res.velocity[k])).max() > 1e-6


def test_noise_reproducible_from_seed(task):
    ref = circle()
    a = run_loop(OperationalSpace(task, ref), t_end=0.05, noise=1e-5, seed=7)
    b = run_loop(OperationalSpace(task, ref), t_end=0.05, noise=1e-5, seed=7)
    c = run_loop(OperationalSpace(task, ref), t_end=0.05, noise=1e-5, seed=8)
    assert np.array_equal(a.forces, b.forces) and np.array_equal(a.pose, b.pose)
    assert not np.array_equal(a.forces, c.forces)


def test_saturation_and_perturbed_plant(task):
    ref = rectangle(0.5)
    limit = 3000.0
    plant = ExtendedTask(perturb(task.params, platform_mass_scale=1.2, payload=3.0))
    res = run_loop(OperationalSpace(task, ref), plant=plant, t_end=0.6, force_limit=limit)
    assert np.abs(res.forces).max() <= limit
    assert res.saturated.any() and np.abs(res.demand).max() > limit


def test_perturb():
    p = SRSPMParameters.thesis()
    q = perturb(p, platform_mass_scale=0.8, payload=2.0)
    assert q.platform_mass == pytest.approx(0.8 * p.platform_mass + 2.0)
    t = perturb(p, reading="table-labels")
    assert t.rod_mass == pytest.approx(p.cylinder_mass) and t.cylinder_mass == pytest.approx(p.rod_mass)
    with pytest.raises(ParameterError, match="payload"):
        perturb(p, payload=-1.0)
    with pytest.raises(ParameterError, match="platform_mass_scale"):
        perturb(p, platform_mass_scale=0.0)


def test_mpc_respects_force_limits_on_square2(task):
    """MPC on the 2 s square across its first corner with the default limit: the solver's forces are within the
    limits to 1e-6 relative at every step, while computed torque on the same run saturates."""
    ref = rectangle(0.5)
    mpc = ModelPredictive(task, ref, FORCE_LIMIT)
    res = run_loop(mpc, t_end=0.7, force_limit=FORCE_LIMIT)
    assert max(mpc.violations) <= 1e-6
    assert np.abs(res.demand).max() <= FORCE_LIMIT * (1 + 1e-6)
    assert len(mpc.violations) == len(res.t)
    ctc = run_loop(ComputedTorque(task, ref), t_end=0.7, force_limit=FORCE_LIMIT)
    assert ctc.saturated.any()
    # MPC's preview of the corner: smaller worst error after the corner than saturated computed torque
    late = res.t > 0.45
    assert res.error[late].max() < ctc.error[late].max()


def test_mpc_unconstrained_close_to_osc(task):
    """With a limit far above the forces, the MPC (LQR weights of Kp, Kv) tracks the circle about as the PD laws."""
    ref = circle()
    mpc = run_loop(ModelPredictive(task, ref, 1e6), t_end=0.5)
    osc = run_loop(OperationalSpace(task, ref), t_end=0.5)
    s_m, s_o = summary(mpc), summary(osc)
    assert s_m["max_error"] < 3 * s_o["max_error"] + 1e-6


def test_mpc_bad_input(task):
    with pytest.raises(ParameterError, match="force_limit"):
        ModelPredictive(task, circle(), -1.0)
    with pytest.raises(ParameterError, match="horizon"):
        ModelPredictive(task, circle(), 100.0, horizon=0)


def test_default_force_limit_is_computed(task):
    """FORCE_LIMIT is 1.2 x the nominal CTC peak on the 4 s square, recomputed here."""
    peak = nominal_peak(task)
    assert abs(peak - NOMINAL_PEAK) < 0.01
    assert FORCE_LIMIT == pytest.approx(1.2 * peak, rel=1e-5)


def test_six_rss_osc_error_ode_and_mpc_limits():
    """The same controllers on the 6-RSS (any TaskSpace): OSC follows the error ODE; MPC keeps its torque limits."""
    from pmdyn.mechanisms.six_rss.specification import SixRSSTask
    task = SixRSSTask()
    ref = circle(radius=0.05, height=0.35)
    x_r, xd_r, _ = ref(0.0)
    e0 = np.array([0.005, -0.004, 0.003, 0.01, -0.005, 0.02])
    res = simulate_tracking(OperationalSpace(task, ref), x_r - e0, xd_r, t_end=0.1, samples=20)
    assert np.abs((res.desired - res.pose) - error_ode_solution(res.t, e0, np.zeros(6))).max() < 1e-8
    limit = 300.0                       # N m: below the 700 N m the PD laws need from rest
    mpc = ModelPredictive(task, ref, limit)
    run = run_loop(mpc, t_end=0.15, force_limit=limit)
    assert max(mpc.violations) <= 1e-6
    assert np.abs(run.forces).max() <= limit
