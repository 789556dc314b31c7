"""The SRSPM in the extended configuration space: model, mappings, free fall, CLI and error paths."""

import os
import subprocess
import sys

import numpy as np
import pytest

import pmdyn
from pmdyn.data import companion_freefall
from pmdyn.errors import ParameterError, SimulationError
from pmdyn.mechanisms.srspm.specification import ExtendedActuator, ExtendedTask, extended_model
from pmdyn.mechanisms.srspm.kinematics import ik
from pmdyn.mechanisms.srspm.description import parameter_values
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
from pmdyn.simulation import read_csv

from conftest import assert_kernel_equals_reference

X0 = [0, 0, 1.1, 0, 0, 0]
PARAMETERS, TASK = SRSPMParameters, ExtendedTask          # the params and task fixtures (conftest.py)


def _random_state(rng, params):
    x = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.9, 1.3), rng.uniform(-0.1, 0.1, 3)]
    theta, phi, psi = ik(params, x)
    q = np.r_[x, phi, psi, theta]
    return x, q


def test_kernel_fast_path_equals_reference(params):
    model = extended_model()
    p = model.parameters(parameter_values(params))
    assert_kernel_equals_reference(model, p, np.r_[0, 0, 1, np.zeros(15), np.ones(6)], 6)


def test_mass_matrix_spd_and_block_sparsity(params, task):
    rng = np.random.default_rng(8)
    for _ in range(10):
        x, q = _random_state(rng, params)
        T = task.model.evaluate(q, rng.uniform(-1, 1, 24), None, task.p)
        assert np.allclose(T.M, T.M.T, atol=1e-13)
        assert np.linalg.eigvalsh(T.M).min() > 0
        # the legs are not coupled to each other nor to the platform: leg i only touches phi_i, psi_i, l_i
        for i in range(6):
            cols = [6 + i, 12 + i, 18 + i]
            others = [c for c in range(24) if c not in cols]
            assert np.all(T.M[np.ix_(cols, others)] == 0)
    # the constraint Jacobian's dependent block splits into six 3x3 leg blocks
    assert task.projection.solver.batched and task.projection.solver.block_rows.shape == (6, 3)


def test_velocities_satisfy_constraints_and_ik_rates(params, task):
    from pmdyn.mechanisms.srspm.kinematics import ik_velocity

    rng = np.random.default_rng(9)
    for _ in range(5):
        x, q = _random_state(rng, params)
        xd = rng.uniform(-0.5, 0.5, 6)
        qe, qd, _ = task.expand(np.r_[x, xd])
        ld, phid, psid = ik_velocity(params, x, xd)
        assert np.allclose(qd[6:], np.r_[phid, psid, ld], rtol=1e-10, atol=1e-12)


def test_free_fall_matches_thesis_cpp_output():
    ref = companion_freefall()
    traj = pmdyn.simulate(X0, formulation="ecs-task", method="rkf45", rtol=1e-6, atol=1e-6)
    assert len(traj.t) == 101 and np.allclose(traj.t[1:], ref.t)
    dev = np.abs(traj.pose[1:] - ref.pose)
    # both runs integrate with error control at 1e-6 (ours abs = rel = 1e-6, the C++ abs 1e-6, rel 0);
    # over 100 outputs the global errors reach a few 1e-6 m; 2e-5 m bounds the difference of the two
    assert dev.max() < 2e-5, dev.max()
    # and it really fell through the base plane (thesis Fig. 6.3)
    assert traj.pose[-1, 2] < -2.0


def test_high_accuracy_free_fall_conserves_energy_and_constraints():
    traj = pmdyn.simulate(X0, formulation="ecs-task", method="dop853", rtol=1e-12, atol=1e-12, samples=20,
                          checks=True)
    assert np.max(np.abs(traj.delta_energy_percent)) < 1e-7          # 1e-9 relative
    e1, e2, e3 = traj.checks.T
    assert e1.max() < 1e-13 and e2.max() < 1e-12 and e3.max() < 1e-10


def test_actuator_mapping_agrees_with_task_mapping_before_the_singularity():
    kw = dict(method="dop853", rtol=1e-11, atol=1e-11, t_end=0.4, samples=8)
    a = pmdyn.simulate(X0, formulation="ecs-task", **kw)
    b = pmdyn.simulate(X0, formulation="ecs-actuator", **kw)
    assert np.max(np.abs(a.pose - b.pose)) < 1e-8
    assert np.max(np.abs(a.legs - b.legs)) < 1e-8
    assert np.allclose(a.energy, b.energy, rtol=1e-9)


def test_actuator_mapping_stops_at_the_singular_pose_with_a_message():
    with pytest.raises(SimulationError) as info:
        pmdyn.simulate(X0, formulation="ecs-actuator", t_end=1.0)
    exc = info.value
    traj = exc.partial
    assert traj is not None and traj.status == "stopped"
    # the thesis reports the stop at t = 0.48 s: the legs reach the length of the coplanar pose
    assert 0.46 < traj.t[-1] <= 0.49
    assert "condition number" in str(exc) and "t = 0.48" in str(exc)
    assert abs(traj.pose[-1, 2]) < 0.05                              # the platform is at the base plane


def test_parameters_are_run_time_inputs():
    light = pmdyn.simulate(X0, t_end=0.3, samples=3)
    heavy = pmdyn.simulate(X0, t_end=0.3, samples=3, params=SRSPMParameters.thesis("steel-plate"))
    assert not np.allclose(light.pose, heavy.pose)
    g981 = pmdyn.simulate(X0, t_end=0.3, samples=3, params=SRSPMParameters.thesis(gravity=9.81))
    assert g981.pose[-1, 2] < light.pose[-1, 2]


def test_bad_input_is_an_error():
    with pytest.raises(ParameterError, match="formulation"):
        pmdyn.simulate(X0, formulation="nonsense")
    with pytest.raises(ParameterError, match="t_end"):
        pmdyn.simulate(X0, t_end=-1)
    with pytest.raises(ParameterError, match="method"):
        pmdyn.simulate(X0, method="euler")


def _cli(*args, cwd):
    env = dict(os.environ, PMDYN_PROGRESS="0")
    return subprocess.run([sys.executable, "-m", "pmdyn.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def test_cli_writes_the_trajectory(tmp_path):
    out = tmp_path / "traj.csv"
    res = _cli("simulate", "--model", "srspm", "--formulation", "ecs-task", "--x0", *map(str, X0),
               "--t-end", "1", "--samples", "100", "--method", "rkf45", "--rtol", "1e-6", "--atol", "1e-6",
               "--output", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    header = out.read_text().splitlines()[0]
    assert header == "t,x,y,z,c1,c2,c3,l1,l2,l3,l4,l5,l6,energy"
    data = read_csv(out)
    assert len(data["t"]) == 101 and data["z"][-1] < -2.0
    assert np.max(np.abs(data["z"][1:] - companion_freefall().pose[:, 2])) < 2e-5


def test_cli_singular_stop_writes_partial_and_fails(tmp_path):
    out = tmp_path / "act.csv"
    res = _cli("simulate", "--formulation", "ecs-actuator", "--x0", *map(str, X0), "--output", str(out),
               cwd=tmp_path)
    assert res.returncode == 1
    assert "condition number" in res.stderr and "t = 0.48" in res.stderr
    data = read_csv(out)
    assert 0.46 < data["t"][-1] <= 0.49 and len(data["t"]) > 40


def test_cli_bad_input_and_params_round_trip(tmp_path):
    res = _cli("simulate", "--x0", "0", "0", "nan", "0", "0", "0", "--output", str(tmp_path / "x.csv"),
               cwd=tmp_path)
    assert res.returncode == 2 and "error" in res.stderr.lower()
    pj = tmp_path / "p.json"
    assert _cli("params", "--reading", "steel-plate", "--output", str(pj), cwd=tmp_path).returncode == 0
    assert SRSPMParameters.from_json(pj) == SRSPMParameters.thesis("steel-plate")
    res = _cli("simulate", "--x0", *map(str, X0), "--t-end", "0.2", "--samples", "2", "--params", str(pj),
               "--output", str(tmp_path / "y.csv"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    bad = tmp_path / "bad.json"
    bad.write_text(pj.read_text().replace("\"platform_mass\": 70.", "\"platform_mass\": -70."))
    res = _cli("simulate", "--x0", *map(str, X0), "--params", str(bad), "--output", str(tmp_path / "z.csv"),
               cwd=tmp_path)
    assert res.returncode == 2 and "platform_mass" in res.stderr


def test_inverse_dynamics_inverts_forward_dynamics(params):
    """Actuator forces from the actuator-space inverse dynamics, fed to the forward dynamics, give back the
    accelerations asked for (both mappings of the extended space)."""
    act = ExtendedActuator(params)
    y = act.initial_state([0.05, -0.02, 1.05, 0.02, -0.01, 0.03], [0.1, 0.0, -0.2, 0.0, 0.05, 0.0])
    q, qd, factored = act.expand(y, 0.0)
    T = act.model.evaluate(q, qd, None, act.p)
    ldd_wanted = np.array([0.3, -0.2, 0.1, 0.0, 0.5, -0.4])
    forces = act.projection.inverse(T.M, T.h, T.G, T.J, T.gamma, ldd_wanted, factored=factored)
    ldd = act.accelerations(0.0, y, forces=forces)[0]
    assert np.allclose(ldd, ldd_wanted, rtol=1e-9, atol=1e-9)
    # holding the platform still at rest takes positive (pushing) leg forces of the right size
    y0 = act.initial_state(X0)
    q, qd, factored = act.expand(y0, 0.0)
    T = act.model.evaluate(q, qd, None, act.p)
    hold = act.projection.inverse(T.M, T.h, T.G, T.J, T.gamma, np.zeros(6), factored=factored)
    assert np.allclose(act.accelerations(0.0, y0, forces=hold)[0], 0, atol=1e-9)
    total_weight = (params.platform_mass + 6 * (params.rod_mass + params.cylinder_mass)) * params.gravity
    assert np.all(hold > 0) and hold.sum() < total_weight
