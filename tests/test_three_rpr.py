"""The planar 3-RPR (issue 14 point 4): description, inverse and complete forward kinematics, task-space
dynamics through the public generic APIs, cross-validation against Pinocchio, computed-torque tracking.

The dynamics use only public, mechanism-independent pieces: :class:`pmdyn.codegen.model.Model` (the generated
M, h, G, Q, J, gamma) and :class:`pmdyn.formulations.constrained.Projection` (qdot = S xdot, the reduced
equations) with the mechanism file's closed-form IK. The peer tests skip without Pinocchio, and fail instead
with ``PMDYN_REQUIRE_PEERS=1``.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import require_peer

from pmdyn.codegen.model import Model
from pmdyn.errors import KinematicsError
from pmdyn.formulations.constrained import Projection, solve_spd
from pmdyn.mechanisms import three_rpr as m3
from pmdyn.simulation.integrators import integrate

SIX_MODES = np.array([1.05, 0.5, 1.35])     # leg lengths (m) with six assembly modes for the example geometry
X0 = np.array([0.05, -0.05, 0.1])           # a pose inside the workspace (m, m, rad)


class Task:
    """The 3-RPR's configuration space mapped to its task space (x, y, alpha), from the generic pieces."""

    def __init__(self, params):
        self.params = params
        self.model = Model(m3.mechanism())
        self.p = self.model.parameters(m3.parameter_values(params))
        bJ = self.model.constraint_kernel.block("J")
        self.projection = Projection(9, list(m3.TASK), bJ.rows, bJ.cols, 6)
        self.forces = np.zeros(3)

    def _terms(self, x, xd, f):
        q = m3.configuration(self.params, x)
        S, solve = self.projection.factor(self.model.constraints(q, self.p)[1])
        T = self.model.evaluate(q, S @ xd, self.p, f)
        return T, (S, solve)

    def accelerations(self, x, xd, f=None):
        f = self.forces if f is None else np.asarray(f, float)
        T, fac = self._terms(x, xd, f)
        Mx, bx, _, _ = self.projection.reduce(T.M, T.h, T.G, T.J, T.gamma, T.Q, factored=fac)
        return solve_spd(Mx, bx)

    def inverse_dynamics(self, x, xd, xdd):
        """Leg forces (N) that give the pose acceleration xdd: S^T B f = S^T (M qdd + h + G)."""
        T, fac = self._terms(x, xd, np.zeros(3))
        rhs = self.projection.inverse(T.M, T.h, T.G, T.J, T.gamma, xdd, factored=fac)
        return np.linalg.solve(fac[0][list(m3.ACTUATED)].T, rhs)

    def rhs(self, t, y):
        return np.concatenate([y[3:], self.accelerations(y[:3], y[3:])])

    def energy(self, y):
        q = m3.configuration(self.params, y[:3])
        S, _ = self.projection.factor(self.model.constraints(q, self.p)[1])
        return sum(self.model.energy(q, S @ y[3:], self.p))


@pytest.fixture(scope="module")
def params():
    return m3.ThreeRPRParameters.example()


@pytest.fixture(scope="module")
def task(params):
    return Task(params)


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


def test_energy_is_conserved_in_free_fall(task):
    y0 = np.r_[X0, np.zeros(3)]
    sol = integrate(task.rhs, (0.0, 0.3), y0, method="dop853", rtol=1e-11, atol=1e-11,
                    t_eval=np.linspace(0.0, 0.3, 7))
    E = np.array([task.energy(y) for y in sol.y])
    assert np.max(np.abs(E - E[0])) / np.max(np.abs(E)) < 1e-9
    assert sol.y[-1, 1] < X0[1] - 0.05                  # it fell


def test_inverse_dynamics_inverts_the_forward_dynamics(task):
    rng = np.random.default_rng(8)
    for x in _poses(4, 5):
        xd, xdd = rng.uniform(-0.5, 0.5, 3), rng.uniform(-3, 3, 3)
        f = task.inverse_dynamics(x, xd, xdd)
        assert np.allclose(task.accelerations(x, xd, f), xdd, rtol=0, atol=1e-10)


def _reference(task, x0, t_end, samples, forces=None):
    def rhs(t, y):
        task.forces = np.zeros(3) if forces is None else (forces(t) if callable(forces) else forces)
        return task.rhs(t, y)
    try:
        sol = integrate(rhs, (0.0, t_end), np.r_[x0, np.zeros(3)], method="dop853", rtol=1e-12, atol=1e-12,
                        t_eval=np.linspace(0.0, t_end, samples + 1))
    finally:
        task.forces = np.zeros(3)
    return sol.y[:, :3]


@pytest.fixture(scope="module")
def peer(params):
    require_peer("pinocchio", "Pinocchio", "pin")
    from pmdyn.peers import pinocchio_three_rpr as pr
    return pr, pr.build(params)


def test_accelerations_match_pinocchio(peer, task):
    """Measured worst relative difference 6e-16 (round-off)."""
    pr, sys = peer
    rng = np.random.default_rng(0)
    worst = 0.0
    for x in _poses(6, 7):
        xd, f = rng.uniform(-0.5, 0.5, 3), rng.uniform(-20.0, 20.0, 3)
        q, v = pr.to_pinocchio(sys, x, xd)
        a = task.accelerations(x, xd, f)
        worst = max(worst, np.max(np.abs(pr.forward_dynamics(sys, q, v, f)[sys.pose] - a)) / np.max(np.abs(a)))
    assert worst < 1e-12


@pytest.mark.parametrize("case", ["free-fall", "leg-forces"])
def test_runs_match_pinocchio(peer, task, case):
    """0.3 s runs: Pinocchio RK4 at 1 ms vs the task-space DOP853 1e-12. Measured 8.4e-12 (free fall) and 2.3e-11
    (leg forces), RK4's error;
    the tolerance is the issue's 1e-7 tightened to 1e-9."""
    pr, sys = peer
    forces = None
    if case == "leg-forces":
        forces = task.inverse_dynamics(X0, np.zeros(3), np.zeros(3)) + np.array([4.0, -3.0, 2.0])
    run = pr.simulate_rk4(sys, X0, t_end=0.3, dt=1e-3, forces=forces, samples=30)
    ref = _reference(task, X0, 0.3, 30, forces)
    dev = float(np.max(np.abs(run.pose - ref)))
    print(f"{case}: pose difference {dev:.1e}, loop closure {run.violation.max():.1e} m, "
          f"moved {np.abs(ref[-1] - X0).round(4)}")
    assert dev < 1e-9
    assert run.violation.max() < 1e-9
    assert np.max(np.abs(ref[-1] - X0)) > 1e-2


def test_computed_torque_tracks_a_circle(task):
    """xdd* = xdd_r + kv (xd_r - xd) + kp (x_r - x), f = ID(x, xd, xdd*): the error decays as exp(-w t)."""
    w, kp, kv = 2 * np.pi, 400.0, 40.0
    centre = X0

    def ref(t):
        c, s = np.cos(w * t), np.sin(w * t)
        r = 0.05
        return (centre + np.array([r * c, r * s, 0.1 * s]), np.array([-r * w * s, r * w * c, 0.1 * w * c]),
                np.array([-r * w * w * c, -r * w * w * s, -0.1 * w * w * s]))

    def rhs(t, y):
        x, xd = y[:3], y[3:]
        xr, xdr, xddr = ref(t)
        f = task.inverse_dynamics(x, xd, xddr + kv * (xdr - xd) + kp * (xr - x))
        return np.concatenate([xd, task.accelerations(x, xd, f)])

    x0 = ref(0.0)[0] + np.array([0.01, -0.01, 0.02])
    sol = integrate(rhs, (0.0, 1.0), np.r_[x0, ref(0.0)[1]], method="dop853", rtol=1e-10, atol=1e-10,
                    t_eval=np.linspace(0.0, 1.0, 11))
    err = np.array([np.max(np.abs(y[:3] - ref(t)[0])) for t, y in zip(sol.t, sol.y)])
    assert err[0] == pytest.approx(0.02)
    assert err[-1] < 1e-6                                # (1 + 20 t) e^{-20 t} 0.02 at 1 s: 8.7e-10
