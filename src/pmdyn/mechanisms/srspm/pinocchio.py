"""The SRSPM as a closed-loop Pinocchio model (peer engine for cross-validation and benchmarks, issue 8).

Model (built from an :class:`~pmdyn.mechanisms.srspm.parameters.SRSPMParameters`, no typed-in numbers):

* joint 1: a ``FreeFlyer`` carrying the platform (mass, inertia about its centre, body frame);
* for each leg i a chain ``RY -> RX -> PZ`` from the universe, placed at the base point ``b_i``. The RY/RX pair
  is the U-joint ``R = R_y(phi) R_x(psi)``; the cylinder hangs on the RX joint (COM ``cylinder_com`` along
  the leg axis ``z``), the rod on the PZ joint, whose coordinate is the leg length ``l``, so the PZ frame
  origin is the leg tip and the rod COM sits at ``-rod_com`` along its ``z``;
* six ``RigidConstraintModel(CONTACT_3D)`` joining each PZ frame origin to the platform vertex
  ``a_{l,i}`` (platform frame), with an optional Baumgarte corrector.

State conventions (the pitfalls):

* Pinocchio's free-flyer configuration is ``(p, quaternion xyzw)``; pmdyn uses Cayley parameters
  ``c = q_vec / q_w``, so ``quat = (c, 1) / sqrt(1 + c.c)`` (``q_w > 0``).
* The free-flyer velocity is the *body-frame* twist: ``v_lin = R^T pdot`` (velocity of the platform
  centre in platform axes) and ``v_ang = omega_body``. Its time derivative ``a`` is taken in the body
  frame, so ``pddot = R (a_lin + omega_b x v_lin)`` and ``alpha_b = a_ang``.
* Cayley rates: ``omega_b = G_b(c) cdot``, ``alpha_b = G_b cddot - (2 c.cdot / (1 + c.c)) omega_b``
  (``pmdyn.kinematics.rotations``).
* The leg forces (N, generalised forces of the leg lengths, positive extending) are the PZ joint torques.

The fixed-step RK4 integrates the plain vector ODE ``(p, quat, leg angles/lengths, v)`` with
``pdot = R v_lin``, ``quatdot = quat (x) (0, omega_b) / 2`` (quaternion renormalised when evaluated and
after each step), which is a genuine 4th-order method; loop closure is kept by Baumgarte stabilisation
and/or a Gauss-Newton projection after each step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...kinematics.rotations import cayley, cayley_rate_body, skew
from .kinematics import ik_state
from .parameters import SRSPMParameters
from ...peers.common import (ClosedLoop, RK4Result, available, constraint_solver, normalize_quaternion, optional,
                     quaternion_rate, require, sampled_rk4)

pin, IMPORT_ERROR = optional("pinocchio")


__all__ = ["PinocchioSRSPM", "build", "to_pinocchio", "from_pinocchio", "task_acceleration", "forward_dynamics",
           "loop_closure", "project", "simulate_rk4", "RK4Result", "available", "IMPORT_ERROR", "Plant"]


@dataclass
class PinocchioSRSPM(ClosedLoop):
    """A built closed-loop model: Pinocchio model/data, the six loop constraints and index maps."""

    ff: int                               # free-flyer joint id
    legs: list                            # [(ry, rx, pz)] joint ids per leg
    q_ff: slice                           # free-flyer entries in q (7) and v (6)
    v_ff: slice
    q_phi: np.ndarray                     # q indices of phi_i, psi_i, l_i (nq index == nv index - 1 for 1-dof)
    q_psi: np.ndarray
    q_l: np.ndarray
    v_phi: np.ndarray
    v_psi: np.ndarray
    v_l: np.ndarray
    settings: dict = field(default_factory=dict)


def build(params: SRSPMParameters | None = None, *, baumgarte=(0.0, 0.0), mu=0.0, accuracy=1e-14,
          max_iter=10) -> PinocchioSRSPM:
    """Build the SRSPM's Pinocchio model from ``params`` (default: ``SRSPMParameters.thesis()``).

    Parameters
    ----------
    baumgarte : (Kp, Kd)
        Baumgarte gains of the loop constraints (1/s^2, 1/s); the constraint acceleration is driven to
        ``-Kp e - Kd edot``. (0, 0) = exact index-3 acceleration constraints.
    mu, accuracy, max_iter
        ``pin.ProximalSettings``. With mu = 0 the KKT system is solved exactly (the 18 constraints are
        independent away from singularities); mu > 0 regularises and iterates to ``accuracy``.
    """
    require(__name__)
    P = params if params is not None else SRSPMParameters.thesis()
    model = pin.Model()
    model.name = "srspm"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(P.gravity)]), np.zeros(3))
    I3 = np.eye(3)
    ff = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
    model.appendBodyToJoint(ff, pin.Inertia(float(P.platform_mass), np.zeros(3), np.asarray(P.platform_inertia)),
                            pin.SE3.Identity())
    legs = []
    for i in range(6):
        ry = model.addJoint(0, pin.JointModelRY(), pin.SE3(I3, np.asarray(P.base_points[i], float)), f"leg{i + 1}_phi")
        rx = model.addJoint(ry, pin.JointModelRX(), pin.SE3.Identity(), f"leg{i + 1}_psi")
        pz = model.addJoint(rx, pin.JointModelPZ(), pin.SE3.Identity(), f"leg{i + 1}_l")
        # cylinder: rotates with R, COM at b + cylinder_com u (in the RX frame: (0, 0, cylinder_com))
        model.appendBodyToJoint(rx, pin.Inertia(float(P.cylinder_mass), np.array([0.0, 0.0, float(P.cylinder_com)]),
                                                np.asarray(P.cylinder_inertia)), pin.SE3.Identity())
        # rod: PZ frame origin = tip b + l u; COM at b + (l - rod_com) u = (0, 0, -rod_com) in the PZ frame
        model.appendBodyToJoint(pz, pin.Inertia(float(P.rod_mass), np.array([0.0, 0.0, -float(P.rod_com)]),
                                                np.asarray(P.rod_inertia)), pin.SE3.Identity())
        legs.append((ry, rx, pz))
    data = model.createData()
    cmodels = pin.StdVec_RigidConstraintModel()
    kp, kd = baumgarte
    for i, (_, _, pz) in enumerate(legs):
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, pz, pin.SE3.Identity(), ff,
                                      pin.SE3(I3, np.asarray(P.platform_points[i], float)), pin.ReferenceFrame.LOCAL)
        cm.name = f"loop{i + 1}"
        cm.corrector.Kp[:] = kp
        cm.corrector.Kd[:] = kd
        cmodels.append(cm)
    cdatas, prox = constraint_solver(model, data, cmodels, accuracy, mu, max_iter)
    j = model.joints
    iq = lambda jid: j[jid].idx_q  # noqa: E731
    iv = lambda jid: j[jid].idx_v  # noqa: E731
    return PinocchioSRSPM(
        P, model, data, cmodels, cdatas, prox, ff, legs,
        slice(iq(ff), iq(ff) + 7), slice(iv(ff), iv(ff) + 6),
        np.array([iq(a) for a, _, _ in legs]), np.array([iq(b) for _, b, _ in legs]),
        np.array([iq(c) for _, _, c in legs]),
        np.array([iv(a) for a, _, _ in legs]), np.array([iv(b) for _, b, _ in legs]),
        np.array([iv(c) for _, _, c in legs]),
        dict(baumgarte=tuple(map(float, baumgarte)), mu=mu, accuracy=accuracy, max_iter=max_iter,
             pinocchio=pin.__version__))


# ---------------------------------------------------------------------------------------------------------
# state maps
def quat_from_cayley(c):
    """Unit quaternion (x, y, z, w), w > 0, of Cayley parameters c."""
    c = np.asarray(c, float)
    return np.append(c, 1.0) / np.sqrt(1.0 + c @ c)


def cayley_from_quat(quat):
    """Cayley parameters of a quaternion (x, y, z, w): c = q_vec / q_w."""
    quat = np.asarray(quat, float)
    return quat[:3] / quat[3]


def _quat_matrix(quat):
    x, y, z, w = quat / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def to_pinocchio(sys: PinocchioSRSPM, x, xdot=None):
    """Pinocchio (q, v) of the pmdyn pose x = (p, c) and rate xdot = (pdot, cdot); legs by pmdyn's IK."""
    x, xdot, (l, phi, psi), (ld, phid, psid) = ik_state(sys.params, x, xdot)
    q = np.zeros(sys.model.nq)
    v = np.zeros(sys.model.nv)
    R = cayley(x[3:])
    q[sys.q_ff] = np.concatenate([x[:3], quat_from_cayley(x[3:])])
    v[sys.v_ff] = np.concatenate([R.T @ xdot[:3], cayley_rate_body(x[3:]) @ xdot[3:]])
    q[sys.q_phi], q[sys.q_psi], q[sys.q_l] = phi, psi, l
    v[sys.v_phi], v[sys.v_psi], v[sys.v_l] = phid, psid, ld
    return q, v


def from_pinocchio(sys: PinocchioSRSPM, q, v=None):
    """pmdyn pose x = (p, c) and, if v is given, xdot = (pdot, cdot), from Pinocchio's (q, v)."""
    qf = np.asarray(q)[sys.q_ff]
    x = np.concatenate([qf[:3], cayley_from_quat(qf[3:])])
    if v is None:
        return x
    vf = np.asarray(v)[sys.v_ff]
    R = _quat_matrix(qf[3:])
    xdot = np.concatenate([R @ vf[:3], np.linalg.solve(cayley_rate_body(x[3:]), vf[3:])])
    return x, xdot


def task_acceleration(sys: PinocchioSRSPM, q, v, a):
    """pmdyn's xddot = (pddot, cddot) from Pinocchio's (q, v, a = dv/dt) of the free flyer."""
    x, xdot = from_pinocchio(sys, q, v)
    vf, af = np.asarray(v)[sys.v_ff], np.asarray(a)[sys.v_ff]
    R = _quat_matrix(np.asarray(q)[sys.q_ff][3:])
    w = vf[3:]
    pdd = R @ (af[:3] + np.cross(w, vf[:3]))
    c, cd = x[3:], xdot[3:]
    s = 2.0 * (c @ cd) / (1.0 + c @ c)
    cdd = np.linalg.solve(cayley_rate_body(c), af[3:] + s * w)
    return np.concatenate([pdd, cdd])


def legs(sys: PinocchioSRSPM, q):
    """Leg lengths (m), the PZ coordinates."""
    return np.asarray(q)[sys.q_l]


# ---------------------------------------------------------------------------------------------------------
# dynamics
def _tau(sys, forces):
    tau = np.zeros(sys.model.nv)
    if forces is not None:
        tau[sys.v_l] = forces
    return tau


def forward_dynamics(sys: PinocchioSRSPM, q, v, forces=None, tau=None):
    """Joint accelerations ``dv/dt`` by ``pin.constraintDynamics`` with leg forces (N) on the PZ joints."""
    t = _tau(sys, forces) if tau is None else tau
    return pin.constraintDynamics(sys.model, sys.data, q, v, t, sys.cmodels, sys.cdatas, sys.prox)


def _loop_jacobian(sys, q):
    """Loop residuals e (18,) = tip - vertex (world) and their Jacobian (18, nv)."""
    model, data = sys.model, sys.data
    pin.computeJointJacobians(model, data, q)          # also runs forward kinematics
    oMp = data.oMi[sys.ff]
    Jp = pin.getJointJacobian(model, data, sys.ff, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    e = np.empty(18)
    J = np.empty((18, model.nv))
    for i, (_, _, pz) in enumerate(sys.legs):
        r = oMp.rotation @ sys.params.platform_points[i]
        e[3 * i:3 * i + 3] = data.oMi[pz].translation - (oMp.translation + r)
        Jt = pin.getJointJacobian(model, data, pz, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        J[3 * i:3 * i + 3] = Jt[:3] - (Jp[:3] - skew(r) @ Jp[3:])
    return e, J


def loop_closure(sys: PinocchioSRSPM, q, v=None):
    """Largest loop-closure violation: position (m) and, if v is given, velocity (m/s)."""
    e, J = _loop_jacobian(sys, q)
    pos = float(np.max(np.abs(e)))
    return pos if v is None else (pos, float(np.max(np.abs(J @ v))))


def project(sys: PinocchioSRSPM, q, v, tol=1e-14, max_iter=4):
    """Gauss-Newton projection of (q, v) onto the loop-closure manifold (minimum-norm corrections)."""
    for _ in range(max_iter):
        e, J = _loop_jacobian(sys, q)
        if np.max(np.abs(e)) <= tol:
            break
        q = pin.integrate(sys.model, q, -np.linalg.lstsq(J, e, rcond=None)[0])
    _, J = _loop_jacobian(sys, q)
    v = v - np.linalg.lstsq(J, J @ v, rcond=None)[0]
    return q, v


def simulate_rk4(sys: PinocchioSRSPM, x0, xdot0=None, *, t_end=1.0, dt=1e-3, forces=None, samples=100,
                 projection=False) -> RK4Result:
    """Fixed-step RK4 of the closed-loop dynamics from the pmdyn pose x0 (rates xdot0), constant leg
    forces (N) on the PZ joints. ``projection`` = project onto the loop-closure manifold after each step
    (otherwise only the Baumgarte gains given to :func:`build` act). Outputs every ``t_end / samples``
    (must be a multiple of dt): an :class:`~pmdyn.peers.pinocchio_common.RK4Result` (``run.legs``: the
    leg lengths; violations as (position m, velocity m/s))."""
    require(__name__)
    model, data, cm, cd, prox = sys.model, sys.data, sys.cmodels, sys.cdatas, sys.prox
    tau = _tau(sys, forces)
    qf, vf = sys.q_ff, sys.v_ff
    p0, p1 = qf.start, qf.start + 3
    h0, h1 = p1, p1 + 4
    nq = model.nq
    legs_q = np.r_[sys.q_phi, sys.q_psi, sys.q_l]
    legs_v = np.r_[sys.v_phi, sys.v_psi, sys.v_l]
    cdyn = pin.constraintDynamics

    def f(t, y):
        q = normalize_quaternion(y[:nq].copy(), h0)
        v = y[nq:]
        a = cdyn(model, data, q, v, tau, cm, cd, prox)
        qd = np.empty(nq)
        qd[p0:p1] = _quat_matrix(q[h0:h1]) @ v[vf.start:vf.start + 3]
        qd[h0:h1] = quaternion_rate(q[h0:h1], v[vf.start + 3:vf.start + 6])
        qd[legs_q] = v[legs_v]
        return np.concatenate([qd, a])

    def after_step(y):
        normalize_quaternion(y, h0)
        if projection:
            qq, vv = project(sys, y[:nq], y[nq:])
            y = np.concatenate([qq, vv])
        return y

    return sampled_rk4(f, np.concatenate(to_pinocchio(sys, x0, xdot0)), nq, t_end=t_end, dt=dt, samples=samples,
                       outputs=lambda q, v: (from_pinocchio(sys, q), q[sys.q_l], loop_closure(sys, q, v)),
                       after_step=after_step, actuated="legs")


class Plant:
    """The Pinocchio model as a sampled plant: :meth:`step` holds leg forces (N) for one period with fixed-step
    RK4 (``substeps`` per period, the quaternion renormalised after each) and returns the pmdyn task state, so a
    controller of pmdyn's can drive an engine that shares none of its derivation
    (:func:`pmdyn.identification.experiment.closed_loop`): ``Plant(build(params), x0).step(forces, 1e-3)``.
    """

    def __init__(self, sys: PinocchioSRSPM, x0, xdot0=None, substeps=1):
        require(__name__)
        self.sys, self.substeps = sys, int(substeps)
        self.y = np.concatenate(to_pinocchio(sys, x0, xdot0))
        model = sys.model
        self._nq, self._h0 = model.nq, sys.q_ff.start + 3
        self._legs_q = np.r_[sys.q_phi, sys.q_psi, sys.q_l]
        self._legs_v = np.r_[sys.v_phi, sys.v_psi, sys.v_l]

    def _f(self, y, tau):
        sys, nq, h0 = self.sys, self._nq, self._h0
        q = normalize_quaternion(y[:nq].copy(), h0)
        v = y[nq:]
        a = pin.constraintDynamics(sys.model, sys.data, q, v, tau, sys.cmodels, sys.cdatas, sys.prox)
        qd = np.empty(nq)
        vf = sys.v_ff.start
        qd[sys.q_ff.start:h0] = _quat_matrix(q[h0:h0 + 4]) @ v[vf:vf + 3]
        qd[h0:h0 + 4] = quaternion_rate(q[h0:h0 + 4], v[vf + 3:vf + 6])
        qd[self._legs_q] = v[self._legs_v]
        return np.concatenate([qd, a])

    def state(self):
        """The task state (x, xdot) now."""
        return from_pinocchio(self.sys, self.y[:self._nq], self.y[self._nq:])

    def step(self, forces, dt):
        """Hold ``forces`` (N) for ``dt`` (s); returns the task state (x, xdot) at its end."""
        tau = _tau(self.sys, forces)
        h = dt / self.substeps
        y = self.y
        for _ in range(self.substeps):
            k1 = self._f(y, tau)
            k2 = self._f(y + h / 2 * k1, tau)
            k3 = self._f(y + h / 2 * k2, tau)
            k4 = self._f(y + h * k3, tau)
            y = normalize_quaternion(y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), self._h0)
        self.y = y
        return self.state()
