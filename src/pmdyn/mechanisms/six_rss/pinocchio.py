"""The 6-RSS as a closed-loop Pinocchio model (peer engine for cross-validation, issue 14 point 3).

Model (built from a :class:`~pmdyn.mechanisms.six_rss.description.SixRSSParameters`, no typed-in numbers):

* joint ``platform``: a ``FreeFlyer`` carrying the platform (mass, inertia about its centre, body frame);
* per leg i the crank: a revolute ``RX`` joint ``crank{i}`` placed at ``SE3(R_z(rho_i), b_i)``, so the crank
  frame is ``R_z(rho_i) R_x(theta_i)`` (x the joint axis, z along the crank); its body has the COM ``d_l`` up
  the crank's z axis and the inertia ``I_l`` in that frame;
* per leg i the coupler, a chain of its own from the world: a ``Translation`` joint (the position of the
  coupler's lower end, in world axes), then its orientation. With ``coupler="free"`` (the default, the
  mechanism as built) that is a ``Spherical`` joint (a quaternion, three rotations): the coupler may turn in
  every way, its spin about its own axis included, and its body carries its full inertia ``I_r``. With
  ``coupler="slaved"`` it is ``RY`` (``phi_i``) then ``RX`` (``psi_i``), the coupler frame the world-axes
  ``R_y(phi_i) R_x(psi_i)`` with its spin tied to the two angles (the ``"slaved"`` model of
  :func:`pmdyn.mechanisms.six_rss.description.extended_mechanism`, kept to show what the slaving changes). The
  coupler body has the COM ``d_r`` up its z axis;
* 12 ``RigidConstraintModel(CONTACT_3D)``: the crank tip ``(0, 0, L)`` (crank frame) meets the coupler's
  lower end (its frame origin), and the coupler's upper end ``(0, 0, r)`` meets the platform vertex ``a_i``.
  A 3D point constraint leaves every relative rotation free: the two ends are spherical joints.

So nv = 6 + 6 (1 + 3 + 3) = 48 velocities (free) or 6 + 6 (1 + 3 + 2) = 42 (slaved), and 36 constraints
leave the 6 degrees of freedom of the platform plus, in the free model, the six passive coupler spins. The
engine shares none of pmdyn's derivation (in particular not the Routh reduction of the spin): its dynamics
are Pinocchio's recursive algorithms with the loops closed by ``pin.constraintDynamics`` (exact KKT solve at
mu = 0).

The companion's coupler (``coupler="companion"``: placed by the world-axes angles, turning with
``R_z(rho) R_x(theta) R_y(phi) R_x(psi)``) is no rigid-body system, so no engine can build it; comparing it
with this model measures what its slip changes.

State conventions (as for :mod:`pmdyn.mechanisms.srspm.pinocchio`): free-flyer ``q = (p, quaternion xyzw)`` with
``quat = (c, 1) / sqrt(1 + c.c)`` for the Cayley parameters c; ``v = (R^T pdot, omega_body)``; the motor
torques are the crank joints' generalised forces. The free coupler starts with its spin at rest: its angular
velocity is ``v_i x vdot_i`` (no component along the axis ``v_i``), its orientation ``R_y(phi_i) R_x(psi_i)``.

The fixed-step RK4 integrates the plain vector ODE ``(q, v)`` (quaternions renormalised when evaluated and
after each step), which is a genuine 4th-order method; the loop closure is held by the exact acceleration
constraints (its drift is reported, measured < 1e-11 m over a 1 s run at dt = 1 ms).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...kinematics.rotations import cayley, cayley_rate_body, rot_x, rot_y, rot_z, skew
from .description import SixRSSParameters, ik
from ...peers.common import (ClosedLoop, RK4Result, available, constraint_solver, normalize_quaternion, optional,
                     quaternion_rate, require, sampled_rk4)

pin, IMPORT_ERROR = optional("pinocchio")


__all__ = ["PinocchioSixRSS", "RK4Result", "build", "to_pinocchio", "from_pinocchio", "cranks", "coupler_spin",
           "task_acceleration", "forward_dynamics", "loop_closure", "simulate_rk4", "available", "IMPORT_ERROR"]


COUPLERS = ("free", "slaved")


@dataclass
class PinocchioSixRSS(ClosedLoop):
    """A built closed-loop 6-RSS: Pinocchio model/data, the 12 loop constraints and index maps."""

    ff: int
    cranks: list                  # crank joint ids
    couplers: list                # [(translation, *rotation joints)] joint ids; the last one carries the body
    q_ff: slice
    v_ff: slice
    q_theta: np.ndarray
    v_theta: np.ndarray
    q_s: np.ndarray               # (6, 3): q indices of the coupler's lower-end position
    v_s: np.ndarray
    q_rot: np.ndarray             # (6, 4) quaternion (free) or (6, 2) (phi, psi) (slaved): the coupler rotation
    v_rot: np.ndarray             # (6, 3) body angular velocity (free) or (6, 2) (phidot, psidot) (slaved)
    coupler: str = "free"
    settings: dict = field(default_factory=dict)

    @property
    def coupler_bodies(self):
        """The joint ids that carry the six coupler bodies."""
        return [c[-1] for c in self.couplers]


def build(params: SixRSSParameters | None = None, *, coupler="free", mu=0.0, accuracy=1e-14,
          max_iter=10) -> PinocchioSixRSS:
    """Build the 6-RSS's Pinocchio model from ``params`` (default: ``SixRSSParameters.thesis()``).

    Parameters
    ----------
    coupler : {"free", "slaved"}
        ``"free"``: each coupler hangs on a spherical joint (three rotations, its spin free); ``"slaved"``: on
        RY then RX (its spin tied to the two world-axes angles).
    mu, accuracy, max_iter
        ``pin.ProximalSettings``; mu = 0 solves the KKT system of the 36 loop constraints exactly.

    Examples
    --------
    >>> sys = build() if available() else None
    >>> (sys.model.nv, len(sys.cmodels)) if sys is not None else (48, 12)
    (48, 12)
    """
    require(__name__)
    if coupler not in COUPLERS:
        raise ValueError(f"coupler must be one of {COUPLERS}, got {coupler!r}")
    P = params if params is not None else SixRSSParameters.thesis()
    model = pin.Model()
    model.name = "six-rss" if coupler == "free" else f"six-rss-{coupler}"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(P.gravity)]), np.zeros(3))
    I3 = np.eye(3)
    ff = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
    model.appendBodyToJoint(ff, pin.Inertia(float(P.platform_mass), np.zeros(3), np.asarray(P.platform_inertia)),
                            pin.SE3.Identity())
    rho = P.crank_axis_angles
    cranks, couplers = [], []
    for i in range(6):
        n = i + 1
        c = model.addJoint(0, pin.JointModelRX(), pin.SE3(rot_z(float(rho[i])), np.asarray(P.base_points[i], float)),
                           f"crank{n}")
        model.appendBodyToJoint(c, pin.Inertia(float(P.crank_mass), np.array([0.0, 0.0, float(P.crank_com)]),
                                               np.asarray(P.crank_inertia)), pin.SE3.Identity())
        cranks.append(c)
    for i in range(6):
        n = i + 1
        t = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), f"coupler{n}_s")
        if coupler == "free":
            chain = (t, model.addJoint(t, pin.JointModelSpherical(), pin.SE3.Identity(), f"coupler{n}_rotation"))
        else:
            ry = model.addJoint(t, pin.JointModelRY(), pin.SE3.Identity(), f"coupler{n}_phi")
            chain = (t, ry, model.addJoint(ry, pin.JointModelRX(), pin.SE3.Identity(), f"coupler{n}_psi"))
        model.appendBodyToJoint(chain[-1], pin.Inertia(float(P.coupler_mass),
                                                       np.array([0.0, 0.0, float(P.coupler_com)]),
                                                       np.asarray(P.coupler_inertia)), pin.SE3.Identity())
        couplers.append(chain)
    data = model.createData()
    cmodels = pin.StdVec_RigidConstraintModel()
    tip = pin.SE3(I3, np.array([0.0, 0.0, float(P.crank_length)]))
    top = pin.SE3(I3, np.array([0.0, 0.0, float(P.coupler_length)]))
    for i in range(6):
        body = couplers[i][-1]
        lower = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, cranks[i], tip, body,
                                         pin.SE3.Identity(), pin.ReferenceFrame.LOCAL)
        lower.name = f"crank_tip{i + 1}"
        upper = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, body, top, ff,
                                         pin.SE3(I3, np.asarray(P.platform_points[i], float)), pin.ReferenceFrame.LOCAL)
        upper.name = f"platform_vertex{i + 1}"
        cmodels.append(lower)
        cmodels.append(upper)
    cdatas, prox = constraint_solver(model, data, cmodels, accuracy, mu, max_iter)
    j = model.joints
    iq = np.array([j[k].idx_q for k in range(model.njoints)])
    iv = np.array([j[k].idx_v for k in range(model.njoints)])
    tr = [c[0] for c in couplers]
    if coupler == "free":
        sph = [c[1] for c in couplers]
        q_rot, v_rot = iq[sph][:, None] + np.arange(4), iv[sph][:, None] + np.arange(3)
    else:
        q_rot = np.column_stack([iq[[c[1] for c in couplers]], iq[[c[2] for c in couplers]]])
        v_rot = np.column_stack([iv[[c[1] for c in couplers]], iv[[c[2] for c in couplers]]])
    return PinocchioSixRSS(
        P, model, data, cmodels, cdatas, prox, ff, cranks, couplers,
        slice(iq[ff], iq[ff] + 7), slice(iv[ff], iv[ff] + 6),
        iq[cranks], iv[cranks],
        iq[tr][:, None] + np.arange(3), iv[tr][:, None] + np.arange(3),
        q_rot, v_rot, coupler,
        dict(mu=mu, accuracy=accuracy, max_iter=max_iter, pinocchio=pin.__version__, coupler=coupler))


# ---------------------------------------------------------------------------------------------------------
# state maps
def _quat(c):
    c = np.asarray(c, float)
    return np.append(c, 1.0) / np.sqrt(1.0 + c @ c)


def _crank_tip(P, theta):
    """Crank tips s_i (6, 3) and their derivatives ds_i/dtheta_i."""
    rho = P.crank_axis_angles
    L = P.crank_length
    st, ct = np.sin(theta), np.cos(theta)
    w = np.column_stack([np.sin(rho) * st, -np.cos(rho) * st, ct])
    dw = np.column_stack([np.sin(rho) * ct, -np.cos(rho) * ct, -st])
    return P.base_points + L * w, L * dw


def _coupler_rate(phi, psi, v, vdot):
    """(phidot, psidot) of v = R_y(phi) R_x(psi) e_z = (sin phi cos psi, -sin psi, cos phi cos psi)."""
    sphi, cphi, spsi, cpsi = np.sin(phi), np.cos(phi), np.sin(psi), np.cos(psi)
    psid = -vdot[:, 1] / cpsi
    # v_x cos phi - v_z sin phi = 0 differentiated: phidot cos psi = vdot_x cos phi - vdot_z sin phi
    phid = (vdot[:, 0] * cphi - vdot[:, 2] * sphi) / cpsi
    return phid, psid


def _coupler_frames(phi, psi):
    """The coupler frames R_y(phi_i) R_x(psi_i), shape (6, 3, 3)."""
    return np.array([rot_y(f) @ rot_x(s) for f, s in zip(phi, psi)])


def to_pinocchio(sys: PinocchioSixRSS, x, xdot=None):
    """Pinocchio (q, v) of the pmdyn pose x = (p, c) and rate xdot; the joints by the 6-RSS closed-form IK
    (:func:`pmdyn.mechanisms.six_rss.description.ik`) and the velocities from the loop closure, solved here in
    numpy. A free coupler is given the orientation R_y(phi) R_x(psi) and the angular velocity v x vdot: its
    spin about its own axis at rest."""
    P = sys.params
    x = np.asarray(x, float)
    xdot = np.zeros(6) if xdot is None else np.asarray(xdot, float)
    theta, phi, psi = ik(P, x)
    R = cayley(x[3:])
    wb = cayley_rate_body(x[3:]) @ xdot[3:]
    a_w = P.platform_points @ R.T                          # R a_i
    vert_dot = xdot[:3] + np.cross(R @ wb, a_w)            # velocity of the platform vertices
    s, ds = _crank_tip(P, theta)
    v_dir = (x[:3] + a_w - s) / P.coupler_length
    # vertex_dot = s_dot + r v_dot with v . v_dot = 0: thetadot from v . (vertex_dot - ds thetadot) = 0
    thd = np.einsum("ij,ij->i", v_dir, vert_dot) / np.einsum("ij,ij->i", v_dir, ds)
    sd = ds * thd[:, None]
    vd = (vert_dot - sd) / P.coupler_length
    q = np.zeros(sys.model.nq)
    v = np.zeros(sys.model.nv)
    q[sys.q_ff] = np.concatenate([x[:3], _quat(x[3:])])
    v[sys.v_ff] = np.concatenate([R.T @ xdot[:3], wb])
    q[sys.q_theta], v[sys.v_theta] = theta, thd
    q[sys.q_s], v[sys.v_s] = s, sd
    if sys.coupler == "free":
        frames = _coupler_frames(phi, psi)
        omega = np.cross(v_dir, vd)                        # no spin: omega . v = 0
        q[sys.q_rot] = np.array([pin.Quaternion(F).coeffs() for F in frames])
        v[sys.v_rot] = np.einsum("kji,kj->ki", frames, omega)   # body axes: F^T omega
    else:
        phid, psid = _coupler_rate(phi, psi, v_dir, vd)
        q[sys.q_rot] = np.column_stack([phi, psi])
        v[sys.v_rot] = np.column_stack([phid, psid])
    return q, v


def coupler_spin(sys: PinocchioSixRSS, q, v):
    """The six couplers' spin rates about their own axes, ``omega_i . v_i`` (rad/s)."""
    pin.forwardKinematics(sys.model, sys.data, q, v)
    spins = []
    for body in sys.coupler_bodies:
        w = sys.data.v[body].angular          # body-frame angular velocity
        spins.append(float(w[2]))                                 # z is the coupler's axis
    return np.array(spins)


def from_pinocchio(sys: PinocchioSixRSS, q, v=None):
    """pmdyn pose x = (p, c) and, if v is given, xdot = (pdot, cdot), from Pinocchio's (q, v)."""
    qf = np.asarray(q)[sys.q_ff]
    c = qf[3:6] / qf[6]
    x = np.concatenate([qf[:3], c])
    if v is None:
        return x
    vf = np.asarray(v)[sys.v_ff]
    return x, np.concatenate([cayley(c) @ vf[:3], np.linalg.solve(cayley_rate_body(c), vf[3:])])


def cranks(sys: PinocchioSixRSS, q):
    """The crank angles theta_1..6 (rad)."""
    return np.asarray(q)[sys.q_theta]


def task_acceleration(sys: PinocchioSixRSS, q, v, a):
    """pmdyn's xddot = (pddot, cddot) from Pinocchio's (q, v, a = dv/dt) of the free flyer."""
    x, xdot = from_pinocchio(sys, q, v)
    vf, af = np.asarray(v)[sys.v_ff], np.asarray(a)[sys.v_ff]
    c, cd = x[3:], xdot[3:]
    w = vf[3:]
    pdd = cayley(c) @ (af[:3] + np.cross(w, vf[:3]))
    s = 2.0 * (c @ cd) / (1.0 + c @ c)
    return np.concatenate([pdd, np.linalg.solve(cayley_rate_body(c), af[3:] + s * w)])


def _tau(sys, torques):
    tau = np.zeros(sys.model.nv)
    if torques is not None:
        tau[sys.v_theta] = np.asarray(torques, float)
    return tau


def forward_dynamics(sys: PinocchioSixRSS, q, v, torques=None):
    """Joint accelerations ``dv/dt`` by ``pin.constraintDynamics`` with motor torques (N m) on the cranks."""
    require(__name__)
    return pin.constraintDynamics(sys.model, sys.data, q, v, _tau(sys, torques), sys.cmodels, sys.cdatas,
                                  sys.prox)


def loop_closure(sys: PinocchioSixRSS, q, v=None):
    """Largest loop-closure violation over the 12 joints: position (m) and, with v, velocity (m/s)."""
    model, data, P = sys.model, sys.data, sys.params
    pin.computeJointJacobians(model, data, q)
    ez = np.array([0.0, 0.0, 1.0])
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    Jp = pin.getJointJacobian(model, data, sys.ff, frame)
    oMp = data.oMi[sys.ff]
    e, Je = [], []
    for i in range(6):
        c, rx = sys.cranks[i], sys.couplers[i][-1]
        oMc, oMr = data.oMi[c], data.oMi[rx]
        Jc = pin.getJointJacobian(model, data, c, frame)
        Jr = pin.getJointJacobian(model, data, rx, frame)
        tip = oMc.rotation @ (P.crank_length * ez)
        top = oMr.rotation @ (P.coupler_length * ez)
        vert = oMp.rotation @ P.platform_points[i]
        e.append(oMc.translation + tip - oMr.translation)
        Je.append((Jc[:3] - skew(tip) @ Jc[3:]) - Jr[:3])
        e.append(oMr.translation + top - oMp.translation - vert)
        Je.append((Jr[:3] - skew(top) @ Jr[3:]) - (Jp[:3] - skew(vert) @ Jp[3:]))
    pos = float(np.max(np.abs(np.concatenate(e))))
    if v is None:
        return pos
    return pos, float(np.max(np.abs(np.vstack(Je) @ np.asarray(v))))


def simulate_rk4(sys: PinocchioSixRSS, x0, xdot0=None, *, t_end=1.0, dt=1e-3, torques=None,
                 samples=100) -> RK4Result:
    """Fixed-step RK4 of the closed-loop dynamics from the pmdyn pose x0 (rates xdot0).

    ``torques`` (N m) is None (free fall), a constant (6,) array, or a function ``torques(t) -> (6,)``
    evaluated at the RK4 stage times. Outputs every ``t_end / samples`` (a multiple of dt): ``samples``
    intervals, ``samples + 1`` points, as an :class:`~pmdyn.peers.pinocchio_common.RK4Result`
    (``run.cranks``: the crank angles; violations as (position m, velocity m/s))."""
    require(__name__)
    model, data, cm, cd, prox = sys.model, sys.data, sys.cmodels, sys.cdatas, sys.prox
    const = None if callable(torques) else _tau(sys, torques)
    qf, vf = sys.q_ff, sys.v_ff
    p0, h0 = qf.start, qf.start + 3
    nq = model.nq
    quats = sys.q_rot if sys.coupler == "free" else np.zeros((0, 4), int)
    omegas = sys.v_rot if sys.coupler == "free" else np.zeros((0, 3), int)
    rest_q = np.setdiff1d(np.arange(nq), np.r_[np.arange(qf.start, qf.stop), quats.ravel()])
    rest_v = np.setdiff1d(np.arange(model.nv), np.r_[np.arange(vf.start, vf.stop), omegas.ravel()])

    def normalize(y):
        normalize_quaternion(y, h0)
        for k in quats[:, 0]:
            normalize_quaternion(y, k)
        return y
    cdyn = pin.constraintDynamics

    def f(t, y):
        q = normalize(y[:nq].copy())
        v = y[nq:]
        tau = const if const is not None else _tau(sys, torques(t))
        a = cdyn(model, data, q, v, tau, cm, cd, prox)
        qd = np.empty(nq)
        qd[p0:h0] = cayley(q[h0:h0 + 3] / q[h0 + 3]) @ v[vf.start:vf.start + 3]
        qd[h0:h0 + 4] = quaternion_rate(q[h0:h0 + 4], v[vf.start + 3:vf.start + 6])
        for iq_, iv_ in zip(quats, omegas):
            qd[iq_] = quaternion_rate(q[iq_], v[iv_])
        qd[rest_q] = v[rest_v]
        return np.concatenate([qd, a])

    return sampled_rk4(f, np.concatenate(to_pinocchio(sys, x0, xdot0)), nq, t_end=t_end, dt=dt, samples=samples,
                       outputs=lambda q, v: (from_pinocchio(sys, q), q[sys.q_theta], loop_closure(sys, q, v)),
                       after_step=normalize, actuated="cranks")
