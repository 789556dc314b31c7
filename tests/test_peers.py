"""Cross-validation of the SRSPM dynamics against Pinocchio (issue 8, item 3).

Pinocchio is an optional extra (``pip install -e '.[peers]'``; PyPI name ``pin``). Without it these tests are
skipped with the reason; with ``PMDYN_REQUIRE_PEERS=1`` (CI) a missing peer is a failure instead.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import PEER_FORCES, PEER_X0, random_peer_states, require_peer

import pmdyn
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
from pmdyn.simulation import make_formulation
from pmdyn.simulation.integrators import integrate

pinocchio = require_peer("pinocchio", "Pinocchio", "pin")

from pmdyn.mechanisms.srspm import pinocchio as ps  # noqa: E402

X0 = PEER_X0
#: constant leg forces (N) of the forced run: asymmetric, so the platform translates and rotates
FORCES = PEER_FORCES
RK4_DT = 1e-3          # s; the RK4 step of the Pinocchio runs (global pose error ~1e-9 at this step)
POSE_TOL = 1e-7        # the requirement


@pytest.fixture(scope="module")
def peer():
    return ps.build(SRSPMParameters.thesis())


@pytest.fixture(scope="module")
def task():
    return make_formulation("ecs-task")


_random_states = random_peer_states


def test_model_built_from_parameters(peer):
    P = peer.params
    m = peer.model
    total = P.platform_mass + 6 * (P.rod_mass + P.cylinder_mass)
    assert np.isclose(sum(I.mass for I in m.inertias), total, rtol=1e-14)
    assert (m.nq, m.nv, len(peer.cmodels)) == (25, 24, 6)
    assert np.allclose(np.asarray(m.gravity.linear), [0, 0, -P.gravity])


def test_state_maps_round_trip(peer):
    for x, xd in _random_states(5, 1):
        q, v = ps.to_pinocchio(peer, x, xd)
        pos, vel = ps.loop_closure(peer, q, v)
        assert pos < 1e-14 and vel < 1e-13
        x2, xd2 = ps.from_pinocchio(peer, q, v)
        assert np.allclose(x2, x, atol=1e-15, rtol=0) and np.allclose(xd2, xd, atol=1e-14, rtol=0)
        # the free-flyer velocity convention: Pinocchio's own integrate() moves the pose by xdot h
        h = 1e-7
        xh = ps.from_pinocchio(peer, pinocchio.integrate(peer.model, q, v * h))
        assert np.allclose((xh - x) / h, xd, atol=1e-6, rtol=0)


@pytest.mark.parametrize("forced", [False, True], ids=["unforced", "leg-forces"])
def test_accelerations_match(peer, task, forced):
    """(a), (b): platform accelerations from constraintDynamics == pmdyn's ECS -> task, ~1e-9 relative."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for x, xd in _random_states(6, 2 + forced):
        f = rng.uniform(-200.0, 200.0, 6) if forced else np.zeros(6)
        q, v = ps.to_pinocchio(peer, x, xd)
        a = ps.forward_dynamics(peer, q, v, f)
        xdd_pin = ps.task_acceleration(peer, q, v, a)
        xdd = task.accelerations(0.0, np.concatenate([x, xd]), forces=f)[0]
        err = np.max(np.abs(xdd_pin - xdd)) / np.max(np.abs(xdd))
        worst = max(worst, err)
        assert err < 1e-9, (x, xd, f, xdd, xdd_pin)
        # and the leg accelerations agree with pmdyn's second-order IK
        from pmdyn.mechanisms.srspm.kinematics import ik_acceleration
        ldd, phidd, psidd = ik_acceleration(peer.params, x, xd, xdd)
        assert np.allclose(a[peer.v_l], ldd, rtol=1e-9, atol=1e-9 * np.max(np.abs(ldd)))
        assert np.allclose(a[peer.v_phi], phidd, rtol=1e-9, atol=1e-9 * np.max(np.abs(phidd)))
    print(f"worst relative acceleration difference ({'forced' if forced else 'unforced'}): {worst:.2e}")


def _reference(forces, t_end=1.0, samples=100):
    """pmdyn's high-accuracy ECS -> task run (DOP853 at 1e-12) under constant leg forces."""
    if not np.any(forces):
        return pmdyn.simulate(X0, formulation="ecs-task", method="dop853", rtol=1e-12, atol=1e-12,
                              t_end=t_end, samples=samples).pose
    form = make_formulation("ecs-task")
    form.inputs = np.asarray(forces, float)
    sol = integrate(form.rhs, (0.0, t_end), form.initial_state(X0), method="dop853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, t_end, samples + 1))
    return sol.y[:, :6]


@pytest.mark.parametrize("forces", [np.zeros(6), FORCES], ids=["free-fall", "constant-leg-forces"])
def test_one_second_run_matches(peer, forces):
    """(c), (d): 1 s runs agree in pose with pmdyn's DOP853 reference to 1e-7 (RK4, dt = 1 ms)."""
    ref = _reference(forces)
    t0 = time.perf_counter()
    run = ps.simulate_rk4(peer, X0, t_end=1.0, dt=RK4_DT, forces=forces, samples=100)
    wall = time.perf_counter() - t0
    dev = np.max(np.abs(run.pose - ref))
    viol = run.violation.max(axis=0)
    print(f"pose deviation {dev:.2e}, loop closure {viol[0]:.1e} m / {viol[1]:.1e} m/s, "
          f"RK4 dt={RK4_DT} s, {wall:.2f} s wall")
    assert run.steps == 1000
    assert dev < POSE_TOL
    assert viol[0] < 1e-8 and viol[1] < 1e-7
    # the run moves enough for the comparison to mean something
    assert np.max(np.abs(ref[-1] - X0)) > 0.1
    if np.any(forces):
        assert np.max(np.abs(ref[:, 3:])) > 1e-2      # the forced run rotates the platform
