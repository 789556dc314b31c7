"""The planar 3-RPR as a closed-loop Pinocchio model (peer engine for cross-validation, issue 14 point 4).

Model (built from a :class:`~pmdyn.mechanisms.three_rpr.description.ThreeRPRParameters`, no typed-in numbers), in the
x-y plane with gravity ``-g e_y``:

* the platform on a ``PX -> PY -> RZ`` chain from the world (q = (x, y, alpha), velocities in world axes),
  its body on the RZ joint (mass, ``I_p`` about z, COM at the frame origin);
* per leg i an ``RZ`` joint at ``A_i`` (``phi_i``) carrying the cylinder (COM ``d_c`` along the local x axis),
  then a ``PX`` joint (``rho_i``, the leg length: the joint frame's origin is the platform pivot) carrying
  the rod (COM ``-d_r`` along x);
* three ``RigidConstraintModel(CONTACT_3D)`` joining each leg tip to the platform point ``B_i``. Their z rows
  are identically zero (nothing leaves the plane), so the KKT system is rank-deficient: the proximal solver
  with a small ``mu`` handles the redundancy and converges to the exact constrained accelerations.

Leg forces (N, positive extending) are the PX joints' generalised forces. The moments of inertia about x and
y play no role in planar motion; they are set equal to ``I`` (any positive value gives the same motion).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .description import ThreeRPRParameters, ik, ik_velocity
from ...peers.common import ClosedLoop, RK4Result, available, constraint_solver, optional, require, sampled_rk4

pin, IMPORT_ERROR = optional("pinocchio")


__all__ = ["PinocchioThreeRPR", "RK4Result", "build", "to_pinocchio", "forward_dynamics", "loop_closure",
           "simulate_rk4", "available", "IMPORT_ERROR"]


@dataclass
class PinocchioThreeRPR(ClosedLoop):
    """A built closed-loop 3-RPR: Pinocchio model/data, the three loop constraints and index maps."""

    platform: int                 # the RZ joint carrying the platform
    pose: np.ndarray              # q (= v) indices of x, y, alpha
    phi: np.ndarray               # q indices of phi_i, rho_i
    rho: np.ndarray
    tips: list
    settings: dict = field(default_factory=dict)


def _inertia(mass, com_x, I):
    return pin.Inertia(float(mass), np.array([float(com_x), 0.0, 0.0]), float(I) * np.eye(3))


def build(params: ThreeRPRParameters | None = None, *, mu=1e-10, accuracy=1e-15, max_iter=50) -> PinocchioThreeRPR:
    """Build the 3-RPR's Pinocchio model from ``params`` (default ``ThreeRPRParameters.example()``).

    ``mu, accuracy, max_iter``: ``pin.ProximalSettings`` (mu > 0 for the redundant out-of-plane rows)."""
    require(__name__)
    P = params if params is not None else ThreeRPRParameters.example()
    model = pin.Model()
    model.name = "3rpr"
    model.gravity = pin.Motion(np.array([0.0, -float(P.gravity), 0.0]), np.zeros(3))
    px = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    py = model.addJoint(px, pin.JointModelPY(), pin.SE3.Identity(), "y")
    rz = model.addJoint(py, pin.JointModelRZ(), pin.SE3.Identity(), "alpha")
    model.appendBodyToJoint(rz, _inertia(P.platform_mass, 0.0, P.platform_inertia), pin.SE3.Identity())
    legs, tips = [], []
    for i in range(3):
        a = np.r_[P.base_points[i], 0.0]
        r = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), a), f"phi_{i + 1}")
        model.appendBodyToJoint(r, _inertia(P.cylinder_mass, P.cylinder_com, P.cylinder_inertia), pin.SE3.Identity())
        s = model.addJoint(r, pin.JointModelPX(), pin.SE3.Identity(), f"rho_{i + 1}")
        model.appendBodyToJoint(s, _inertia(P.rod_mass, -P.rod_com, P.rod_inertia), pin.SE3.Identity())
        legs.append((r, s))
        tips.append(s)
    data = model.createData()
    cmodels = pin.StdVec_RigidConstraintModel()
    for i, s in enumerate(tips):
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, s, pin.SE3.Identity(), rz,
                                      pin.SE3(np.eye(3), np.r_[P.platform_points[i], 0.0]), pin.ReferenceFrame.LOCAL)
        cm.name = f"pivot{i + 1}"
        cmodels.append(cm)
    cdatas, prox = constraint_solver(model, data, cmodels, accuracy, mu, max_iter)
    j = model.joints
    return PinocchioThreeRPR(P, model, data, cmodels, cdatas, prox, rz,
                             np.array([j[px].idx_q, j[py].idx_q, j[rz].idx_q]),
                             np.array([j[r].idx_q for r, _ in legs]), np.array([j[s].idx_q for _, s in legs]), tips,
                             dict(mu=mu, accuracy=accuracy, max_iter=max_iter, pinocchio=pin.__version__))


def to_pinocchio(sys: PinocchioThreeRPR, x, xdot=None):
    """Pinocchio (q, v) of the pose x = (x, y, alpha) and its rate; the legs by the closed-form IK. (Every
    joint here has one coordinate, so q and v share their indices.)"""
    x = np.asarray(x, float)
    xdot = np.zeros(3) if xdot is None else np.asarray(xdot, float)
    rho, phi = ik(sys.params, x)
    rhod, phid = ik_velocity(sys.params, x, xdot)
    q, v = np.zeros(sys.model.nq), np.zeros(sys.model.nv)
    q[sys.pose], v[sys.pose] = x, xdot
    q[sys.phi], v[sys.phi] = phi, phid
    q[sys.rho], v[sys.rho] = rho, rhod
    return q, v


def forward_dynamics(sys: PinocchioThreeRPR, q, v, forces=None):
    """Joint accelerations by ``pin.constraintDynamics`` with leg forces (N) on the PX joints."""
    require(__name__)
    tau = np.zeros(sys.model.nv)
    if forces is not None:
        tau[sys.rho] = np.asarray(forces, float)
    return pin.constraintDynamics(sys.model, sys.data, q, v, tau, sys.cmodels, sys.cdatas, sys.prox)


def loop_closure(sys: PinocchioThreeRPR, q):
    """Largest distance (m) between a leg tip and its platform pivot."""
    pin.forwardKinematics(sys.model, sys.data, q)
    oMp = sys.data.oMi[sys.platform]
    gaps = [sys.data.oMi[s].translation - oMp.act(np.r_[sys.params.platform_points[i], 0.0])
            for i, s in enumerate(sys.tips)]
    return float(np.max(np.abs(gaps)))


def simulate_rk4(sys: PinocchioThreeRPR, x0, xdot0=None, *, t_end=0.5, dt=1e-3, forces=None, samples=50):
    """Fixed-step RK4 of the closed-loop dynamics (q, v) from the pose x0 under leg forces (N): None, a
    constant (3,) or a function ``forces(t)``; ``samples`` output intervals (``samples + 1`` points).
    Returns an :class:`~pmdyn.peers.pinocchio_common.RK4Result` (``run.legs``: the leg lengths)."""
    require(__name__)
    nq = sys.model.nq

    def f(t, y):
        u = forces(t) if callable(forces) else forces
        return np.concatenate([y[nq:], forward_dynamics(sys, y[:nq], y[nq:], u)])

    return sampled_rk4(f, np.concatenate(to_pinocchio(sys, x0, xdot0)), nq, t_end=t_end, dt=dt, samples=samples,
                       outputs=lambda q, v: (q[sys.pose], q[sys.rho], loop_closure(sys, q)), actuated="legs")
