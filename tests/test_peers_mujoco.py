"""Cross-validation of the SRSPM dynamics against MuJoCo (issue 8, the second peer).

MuJoCo is an optional extra (``pip install -e '.[peers]'``; PyPI name ``mujoco``). Without it these tests are
skipped with the reason; with ``PMDYN_REQUIRE_PEERS=1`` (CI) a missing peer is a failure instead.

MuJoCo's loop closures are *soft* equality constraints, so agreement is limited by their compliance, not
by the integrator: see :mod:`pmdyn.mechanisms.srspm.mujoco` and the tolerances below.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import PEER_FORCES, PEER_X0, random_peer_states, require_peer

import pmdyn
from pmdyn.kinematics.rotations import cayley, omega_world
from pmdyn.mechanisms.srspm.kinematics import ik, ik_velocity
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
from pmdyn.simulation import make_formulation
from pmdyn.simulation.integrators import integrate

mujoco = require_peer("mujoco", "MuJoCo", "mujoco")

from pmdyn.mechanisms.srspm import mujoco as ms  # noqa: E402

X0 = PEER_X0
#: constant leg forces (N) of the forced run (as in test_peers.py): the platform translates and rotates
FORCES = PEER_FORCES
DT = 1e-4
#: 1 s pose deviation from the DOP853 1e-12 reference at dt = 1e-4 (RK4, solref = (2 dt, 1), d = 0.9999).
#: Measured (MuJoCo 4.0.1): free fall 4.8e-8 (legs 5.2e-8), constant leg forces 5.0e-9 (legs 8.8e-9); the
#: tolerances are ~2x the larger of pose and legs. The
#: error is the constraint compliance, O(dt^2) because solref's stiffness k = 1/tc^2 grows as 1/dt^2 (the
#: test checks the factor ~4 from dt = 2e-4; RK4's own error would shrink 16x and is far below this).
POSE_TOL = {"free-fall": 1e-7, "constant-leg-forces": 2e-8}
#: loop-closure violation over the run, measured 9.5e-9 m (free fall), 5.2e-9 m (forced)
LOOP_TOL = 2e-8


@pytest.fixture(scope="module")
def peer():
    return ms.build(SRSPMParameters.thesis(), dt=DT)


@pytest.fixture(scope="module")
def task():
    return make_formulation("ecs-task")


_random_states = random_peer_states


def _inertia(model, body):
    """Full inertia about the COM in the body frame from MuJoCo's principal moments and iquat."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.body_iquat[body])
    R = R.reshape(3, 3)
    return R @ np.diag(model.body_inertia[body]) @ R.T


def _body(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


@pytest.mark.parametrize("which", ["thesis", "full-inertias"])
def test_model_built_from_parameters(which):
    P = SRSPMParameters.thesis()
    if which == "full-inertias":   # off-diagonal inertias, other COM offsets and gravity: all must follow params
        Q = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
        P = P.replace(platform_inertia=Q @ np.diag([0.3, 0.4, 0.6]) @ Q.T,
                      rod_inertia=Q.T @ np.asarray(P.rod_inertia) @ Q,
                      cylinder_inertia=Q @ np.asarray(P.cylinder_inertia) @ Q.T,
                      rod_com=0.6, cylinder_com=0.2, platform_mass=2.5, gravity=9.81)
    sys = ms.build(P)
    m = sys.model
    assert (m.nq, m.nv, m.neq, m.nu) == (25, 24, 6, 0)
    assert np.isclose(mujoco.mj_getTotalmass(m), P.platform_mass + 6 * (P.rod_mass + P.cylinder_mass), rtol=1e-14)
    assert np.allclose(m.opt.gravity, [0.0, 0.0, -P.gravity], rtol=0, atol=0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not np.any(m.dof_damping) and not np.any(m.dof_armature) and not np.any(m.dof_frictionloss)
    assert not np.any(m.jnt_limited) and not np.any(m.jnt_stiffness)
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    bodies = [("platform", P.platform_mass, np.zeros(3), P.platform_inertia)]
    for i in range(6):
        bodies += [(f"leg{i + 1}_cylinder", P.cylinder_mass, [0, 0, P.cylinder_com], P.cylinder_inertia),
                   (f"leg{i + 1}_rod", P.rod_mass, [0, 0, -P.rod_com], P.rod_inertia)]
    for name, mass, com, inertia in bodies:
        b = _body(m, name)
        assert m.body_mass[b] == mass, name
        assert np.allclose(m.body_ipos[b], com, rtol=0, atol=1e-15), name
        assert np.allclose(_inertia(m, b), inertia, rtol=0, atol=1e-13 * np.max(np.abs(inertia))), name
    for i in range(6):
        assert np.array_equal(m.body_pos[_body(m, f"leg{i + 1}_cylinder")], P.base_points[i])
        assert np.array_equal(m.site_pos[sys.vertices[i]], P.platform_points[i])


def test_state_maps_round_trip(peer):
    m = peer.model
    d = mujoco.MjData(m)
    for x, xd in _random_states(5, 1):
        q, v = ms.to_mujoco(peer, x, xd)
        pos, vel = ms.loop_closure(peer, q, v)
        assert pos < 1e-14 and vel < 1e-13
        assert np.allclose(ms.legs(peer, q), ik(peer.params, x)[0], rtol=0, atol=1e-15)
        x2, xd2 = ms.from_mujoco(peer, q, v)
        assert np.allclose(x2, x, atol=1e-15, rtol=0) and np.allclose(xd2, xd, atol=1e-14, rtol=0)
        # quaternion order w x y z: MuJoCo's body rotation is pmdyn's R(c)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        assert d.solver_niter[0] <= 1          # equalities only: one Newton iteration is the exact solution
        b = _body(m, "platform")
        assert np.allclose(d.xmat[b].reshape(3, 3), cayley(x[3:]), rtol=0, atol=1e-15)
        # freejoint velocity frames: linear in the world frame, angular in the body frame ...
        w = omega_world(x[3:], xd[3:])
        assert np.allclose(v[peer.v_ff][3:], cayley(x[3:]).T @ w, rtol=0, atol=1e-14)
        vel6 = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel6, 0)   # world frame: (ang, lin)
        assert np.allclose(vel6[:3], w, rtol=0, atol=1e-14) and np.allclose(vel6[3:], xd[:3], rtol=0, atol=1e-14)
        # ... and MuJoCo's own mj_integratePos moves the pose by xdot h (a world-frame angular velocity would
        # give a different rotation at these rotated poses)
        h = 1e-7
        qh = q.copy()
        mujoco.mj_integratePos(m, qh, v, h)
        assert np.allclose((ms.from_mujoco(peer, qh) - x) / h, xd, atol=1e-6, rtol=0)
        assert np.allclose((ms.legs(peer, qh) - ms.legs(peer, q)) / h, ik_velocity(peer.params, x, xd)[0],
                           atol=1e-6, rtol=0)


def _worst_acceleration_error(sys, task, forced, seed):
    rng = np.random.default_rng(7)
    worst = 0.0
    for x, xd in _random_states(6, seed):
        f = rng.uniform(-200.0, 200.0, 6) if forced else np.zeros(6)
        q, v, a = ms.forward(sys, x, xd, f)
        xdd_mj = ms.task_acceleration(sys, q, v, a)
        xdd = task.accelerations(0.0, np.concatenate([x, xd]), forces=f)[0]
        worst = max(worst, float(np.max(np.abs(xdd_mj - xdd)) / np.max(np.abs(xdd))))
    return worst


@pytest.mark.parametrize("forced", [False, True], ids=["unforced", "leg-forces"])
def test_accelerations_match(peer, task, forced):
    """Platform accelerations of mj_forward at consistent states vs pmdyn's ECS -> task.

    At a state that closes the loops exactly (aref = 0) MuJoCo's constraint force solves
    (A + R) f = -a0 instead of A f = -a0, with R = (1 - d)/d diag(A)-estimate, so the accelerations carry a
    relative error of order (1 - d) = 1e-4 times the ratio of constraint to net accelerations. Measured worst
    relative differences: 1.2e-4 unforced, 1.6e-3 with leg forces of +-200 N (larger constraint forces); the
    tolerance is 3e-3. That this is the compliance and not a modelling difference is checked by making the
    constraint 10x softer (d = 0.999): the difference grows ~10x (measured 9.6-9.8x).
    """
    err = _worst_acceleration_error(peer, task, forced, 2 + forced)
    soft = ms.build(peer.params, dt=DT, solimp=(0.999, 0.999) + tuple(ms.SOLIMP[2:]))
    err_soft = _worst_acceleration_error(soft, task, forced, 2 + forced)
    print(f"worst relative acceleration difference ({'forced' if forced else 'unforced'}): {err:.2e} "
          f"(d = 0.9999), {err_soft:.2e} (d = 0.999)")
    assert err < 3e-3
    assert 7.0 < err_soft / err < 13.0


def _reference(forces, t_end=1.0, samples=100):
    """pmdyn's high-accuracy ECS -> task run (DOP853 at 1e-12) under constant leg forces."""
    if not np.any(forces):
        tr = pmdyn.simulate(X0, formulation="ecs-task", method="dop853", rtol=1e-12, atol=1e-12,
                            t_end=t_end, samples=samples)
        return tr.pose, tr.legs
    form = make_formulation("ecs-task")
    form.inputs = np.asarray(forces, float)
    sol = integrate(form.rhs, (0.0, t_end), form.initial_state(X0), method="dop853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, t_end, samples + 1))
    return sol.y[:, :6], ik(form.params, sol.y[:, :6])[0]


@pytest.mark.parametrize("forces", [np.zeros(6), FORCES], ids=["free-fall", "constant-leg-forces"])
def test_one_second_run_matches(peer, forces, request):
    """1 s runs (RK4, dt = 1e-4) agree with pmdyn's DOP853 1e-12 reference; the error is O(dt^2)."""
    case = request.node.callspec.id
    ref, ref_legs = _reference(forces)
    t0 = time.perf_counter()
    run = ms.simulate(peer, X0, t_end=1.0, forces=forces, samples=100)
    wall = time.perf_counter() - t0
    dev = float(np.max(np.abs(run.pose - ref)))
    dev_legs = float(np.max(np.abs(run.legs - ref_legs)))
    coarse = ms.simulate(ms.build(peer.params, dt=2 * DT), X0, t_end=1.0, forces=forces, samples=100)
    dev2 = float(np.max(np.abs(coarse.pose - ref)))
    print(f"{case}: pose deviation {dev:.2e} (legs {dev_legs:.2e}), loop closure {run.max_violation:.1e} m / "
          f"{run.max_velocity_violation:.1e} m/s, dt={DT} s, stepping {run.seconds:.2f} s of {wall:.2f} s wall; "
          f"dt={2 * DT}: deviation {dev2:.2e} (ratio {dev2 / dev:.2f})")
    assert run.steps == 10000 and np.allclose(run.t, np.linspace(0.0, 1.0, 101), rtol=0, atol=1e-12)
    assert 0.0 < run.seconds <= wall
    assert dev < POSE_TOL[case] and dev_legs < POSE_TOL[case]
    assert run.max_violation < LOOP_TOL
    assert 3.0 < dev2 / dev < 5.0          # O(dt^2): the soft constraint's stiffness, not RK4 (16x)
    # the run moves enough for the comparison to mean something
    assert np.max(np.abs(ref[-1] - X0)) > 0.1
    if np.any(forces):
        assert np.max(np.abs(ref[:, 3:])) > 1e-2      # the forced run rotates the platform


def test_forces_extend_the_legs(peer):
    """Positive leg forces are along the slide joints and extend the legs (sign and direction)."""
    x = X0 + np.array([0.02, -0.01, 0.0, 0.01, 0.02, -0.03])
    _, _, a0 = ms.forward(peer, x)
    for i in range(6):
        f = np.zeros(6)
        f[i] = 50.0
        _, _, a = ms.forward(peer, x, forces=f)
        assert a[peer.v_l][i] - a0[peer.v_l][i] > 0.0
