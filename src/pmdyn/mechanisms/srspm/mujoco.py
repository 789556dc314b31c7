"""The SRSPM as a MuJoCo model with equality-constrained loops (peer engine, issue 8).

Model (an MJCF string written from an :class:`~pmdyn.mechanisms.srspm.parameters.SRSPMParameters`; every
mass, inertia, COM offset, joint point and the gravity come from the parameter object, none is typed in):

* body ``platform`` on a ``freejoint``; its frame is pmdyn's platform frame (origin at the hexagon centre),
  ``<inertial pos="0 0 0" mass=platform_mass fullinertia=platform_inertia>``; a site ``vertex{i}`` at each
  platform point ``a_{l,i}``;
* per leg a body ``leg{i}_cylinder`` at the base point ``b_i`` with the joints ``hinge`` about ``y``
  (``leg{i}_phi``) then ``hinge`` about ``x`` (``leg{i}_psi``). MuJoCo composes the joints of one body in
  the order written, each axis in the frame moved by the earlier ones, so the body's orientation is the
  U-joint's ``R_y(phi) R_x(psi)`` and its ``z`` axis runs along the leg. It carries the cylinder's inertia
  (COM ``cylinder_com`` along ``z``; ``cylinder_inertia`` is given in this leg frame, as MJCF's
  ``fullinertia`` expects);
* its child body ``leg{i}_rod`` with a ``slide`` joint ``leg{i}_l`` along ``z``. The rod's body frame origin
  is the leg tip (site ``tip{i}``); its COM is ``rod_com`` back towards the base (``pos = (0, 0, -rod_com)``).
  **Offset:** the MJCF places the rod body at ``(0, 0, l0)`` with the slide's ``ref = l0``, so the joint
  coordinate *is* the leg length: ``qpos = l + LEG_OFFSET`` with ``LEG_OFFSET = 0`` (``qpos - ref`` is the
  displacement MuJoCo applies). ``l0`` is ``rod_length`` (a non-degenerate leg for ``qpos0``); it only sets
  the reference configuration ``qpos0``, which MuJoCo uses for the constraint regulariser's scale;
* ``<equality><connect site1="tip{i}" site2="vertex{i}">`` closes each loop (site form, so no anchor is
  computed at ``qpos0``, where the loops are open).

No contacts (``<flag contact="disable">``), no damping, armature, friction loss, springs or limits.

Constraint solver. Equalities are *soft* in MuJoCo: the constraint force solves ``(A + R) f = aref - a0`` with
``aref = -b edot - k e``. ``solimp = (0.9999, 0.9999, ...)`` puts the impedance ``d`` at its largest
admissible value (MuJoCo clamps d to [1e-4, 0.9999]), so the regulariser ``R = (1 - d)/d * diagApprox``
(MuJoCo's estimate of diag(A) from ``body_invweight0`` at ``qpos0``) — the compliance that makes the
constraint acceleration ``-R f`` instead of 0 — is as small as MuJoCo allows, independent of the violation
(dmin = dmax). ``solref = (2 dt, 1)`` is the stiffest critically damped reference MuJoCo accepts at the step:
the error dynamics ``e'' + b e' + k e = -R f`` have ``b = 2/(dmax tc)``, ``k = d/(dmax tc dampratio)^2``, a
double pole at ``-1/tc``, and MuJoCo's ``refsafe`` rule clamps ``tc`` to ``>= 2 dt`` so that the pole stays
well inside the integrator's stability region (``dt/tc <= 1/2``). The stiffness ``k ~ 1/(4 dt^2)`` then holds
the drift ``e ~ R f / k`` to ~1e-8 m, and the 1 s pose error is this compliance, O(dt^2) (4x per halved step;
RK4's own error would shrink 16x). Measured at dt = 1e-4 (free fall, 1 s pose deviation from DOP853 1e-12,
with ``refsafe`` disabled to go below 2 dt): tc = 4 dt 1.8e-7, 2 dt 4.8e-8, 1.5 dt 3.2e-8, 1 dt 4.1e-8 (5x the
velocity violation), 0.5 dt 2.6e-6 (near the stability edge); damping ratio 0.7 / 1 / 2 at 2 dt: 3.0e-8 /
4.8e-8 / 1.8e-7. So nothing robust is gained below MuJoCo's own safe limit, and the default stays ``(2 dt,
1)``. The solver is Newton with ``tolerance = 1e-14``: with equalities only (no contacts, limits or friction)
its cost in qacc is a plain quadratic, so one Newton iteration solves it exactly (``solver_niter`` is 1; the
cap of 50 iterations is never reached).

State conventions (the pitfalls, checked by tests/test_peers_mujoco.py):

* the freejoint ``qpos`` is ``(p, quaternion w x y z)``; pmdyn's Cayley parameters are ``c = q_vec / q_w``,
  so ``quat = (1, c) / sqrt(1 + c.c)``;
* the freejoint ``qvel`` is ``(pdot, omega_body)``: the *world*-frame velocity of the body origin, then the
  angular velocity in the *body* frame (``mj_integratePos`` right-multiplies the quaternion); hence
  ``qacc = (pddot, alpha_body)`` with ``omega_b = G_b(c) cdot`` and ``alpha_b = G_b cddot - (2 c.cdot /
  (1 + c.c)) omega_b`` (``pmdyn.kinematics.rotations``);
* the leg forces (N, along the legs, positive extending) are the generalised forces of the slide joints
  (``qfrc_applied``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...kinematics.rotations import cayley_rate_body
from .kinematics import ik_state
from .parameters import SRSPMParameters

from ...peers.common import optional, output_steps, require

mujoco, IMPORT_ERROR = optional("mujoco")

__all__ = ["MujocoSRSPM", "MujocoRun", "build", "mjcf", "to_mujoco", "set_state", "from_mujoco", "legs",
           "set_forces", "forward", "task_acceleration", "loop_closure", "simulate", "available",
           "IMPORT_ERROR", "LEG_OFFSET", "SOLIMP"]

#: slide coordinate minus leg length (m): the slide's ``ref`` equals the rod body's MJCF offset
LEG_OFFSET = 0.0
#: impedance: d = 0.9999 everywhere (the largest MuJoCo admits), width/midpoint/power then play no role
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


def available() -> bool:
    """True when ``mujoco`` is importable."""
    return mujoco is not None


def _f(v) -> str:
    """Shortest exact text of a float (repr), so the MJCF carries the parameters bit for bit."""
    return repr(float(v))


def _vec(v) -> str:
    return " ".join(_f(a) for a in np.ravel(v))


def _full(I) -> str:
    """MJCF ``fullinertia`` order: Ixx Iyy Izz Ixy Ixz Iyz."""
    I = np.asarray(I, float)
    return _vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def mjcf(params: SRSPMParameters | None = None, *, dt=1e-4, integrator="RK4", solref=None, solimp=SOLIMP,
         tolerance=1e-14, iterations=50) -> str:
    """The MJCF text of the SRSPM (see the module docstring). ``solref`` defaults to ``(2 dt, 1)``."""
    P = params if params is not None else SRSPMParameters.thesis()
    solref = (2.0 * dt, 1.0) if solref is None else solref
    l0 = P.rod_length if P.rod_length > 0 else 1.0
    sr, si = _vec(solref), _vec(solimp)
    lines = [
        '<mujoco model="srspm">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{_f(dt)}" integrator="{integrator}" gravity="0 0 {_f(-P.gravity)}" '
        f'solver="Newton" tolerance="{_f(tolerance)}" iterations="{int(iterations)}" ls_tolerance="1e-12" '
        'jacobian="dense">',
        '    <flag contact="disable"/>',
        '  </option>',
        '  <worldbody>',
        '    <body name="platform" pos="0 0 0">',
        '      <freejoint name="platform"/>',
        f'      <inertial pos="0 0 0" mass="{_f(P.platform_mass)}" fullinertia="{_full(P.platform_inertia)}"/>',
    ]
    for i in range(6):
        lines.append(f'      <site name="vertex{i + 1}" pos="{_vec(P.platform_points[i])}"/>')
    lines.append('    </body>')
    for i in range(6):
        n = i + 1
        lines += [
            f'    <body name="leg{n}_cylinder" pos="{_vec(P.base_points[i])}">',
            f'      <joint name="leg{n}_phi" type="hinge" axis="0 1 0" limited="false"/>',
            f'      <joint name="leg{n}_psi" type="hinge" axis="1 0 0" limited="false"/>',
            f'      <inertial pos="0 0 {_f(P.cylinder_com)}" mass="{_f(P.cylinder_mass)}" '
            f'fullinertia="{_full(P.cylinder_inertia)}"/>',
            f'      <body name="leg{n}_rod" pos="0 0 {_f(l0)}">',
            f'        <joint name="leg{n}_l" type="slide" axis="0 0 1" ref="{_f(l0 + LEG_OFFSET)}" limited="false"/>',
            f'        <inertial pos="0 0 {_f(-P.rod_com)}" mass="{_f(P.rod_mass)}" '
            f'fullinertia="{_full(P.rod_inertia)}"/>',
            f'        <site name="tip{n}" pos="0 0 0"/>',
            '      </body>',
            '    </body>',
        ]
    lines += ['  </worldbody>', '  <equality>']
    for i in range(6):
        lines.append(f'    <connect name="loop{i + 1}" site1="tip{i + 1}" site2="vertex{i + 1}" '
                     f'solref="{sr}" solimp="{si}"/>')
    lines += ['  </equality>', '</mujoco>']
    return "\n".join(lines) + "\n"


@dataclass
class MujocoSRSPM:
    """A built model: MuJoCo model/data, its MJCF text and index maps (qpos / qvel addresses)."""

    params: SRSPMParameters
    model: object
    data: object
    xml: str
    q_ff: slice                # freejoint: qpos (7), qvel (6)
    v_ff: slice
    q_phi: np.ndarray
    q_psi: np.ndarray
    q_l: np.ndarray
    v_phi: np.ndarray
    v_psi: np.ndarray
    v_l: np.ndarray
    tips: np.ndarray           # site ids
    vertices: np.ndarray
    settings: dict = field(default_factory=dict)


def build(params: SRSPMParameters | None = None, *, dt=1e-4, integrator="RK4", solref=None, solimp=SOLIMP,
          tolerance=1e-14, iterations=50) -> MujocoSRSPM:
    """Compile the SRSPM's MuJoCo model from ``params`` (default ``SRSPMParameters.thesis()``).

    Parameters
    ----------
    dt : float
        Time step (s).
    integrator : "RK4", "Euler", "implicit" or "implicitfast"
    solref : (timeconst, dampratio), default ``(2 dt, 1)``; the loop constraints' reference dynamics.
    solimp : the loops' impedance, default :data:`SOLIMP` (d = 0.9999).
    tolerance, iterations : of the Newton constraint solver.
    """
    require(__name__, "mujoco")
    P = params if params is not None else SRSPMParameters.thesis()
    solref = (2.0 * dt, 1.0) if solref is None else tuple(map(float, solref))
    xml = mjcf(P, dt=dt, integrator=integrator, solref=solref, solimp=solimp, tolerance=tolerance,
               iterations=iterations)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def sid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)

    ff = jid("platform")
    qa, va = int(model.jnt_qposadr[ff]), int(model.jnt_dofadr[ff])
    idx = {k: np.array([jid(f"leg{i + 1}_{k}") for i in range(6)]) for k in ("phi", "psi", "l")}
    sysm = MujocoSRSPM(
        P, model, data, xml, slice(qa, qa + 7), slice(va, va + 6),
        model.jnt_qposadr[idx["phi"]].copy(), model.jnt_qposadr[idx["psi"]].copy(),
        model.jnt_qposadr[idx["l"]].copy(),
        model.jnt_dofadr[idx["phi"]].copy(), model.jnt_dofadr[idx["psi"]].copy(), model.jnt_dofadr[idx["l"]].copy(),
        np.array([sid(f"tip{i + 1}") for i in range(6)]), np.array([sid(f"vertex{i + 1}") for i in range(6)]),
        dict(dt=float(dt), integrator=integrator, solref=list(solref), solimp=list(map(float, solimp)),
             solver="Newton", tolerance=float(tolerance), iterations=int(iterations), leg_offset=LEG_OFFSET,
             mujoco=mujoco.__version__))
    return sysm


# ---------------------------------------------------------------------------------------------------------
# state maps
def quat_from_cayley(c):
    """Unit quaternion (w, x, y, z), w > 0, of Cayley parameters c (MuJoCo's order)."""
    c = np.asarray(c, float)
    return np.concatenate([[1.0], c]) / np.sqrt(1.0 + c @ c)


def cayley_from_quat(quat):
    """Cayley parameters of a quaternion (w, x, y, z): c = q_vec / q_w."""
    quat = np.asarray(quat, float)
    return quat[1:] / quat[0]


def to_mujoco(sys: MujocoSRSPM, x, xdot=None):
    """MuJoCo (qpos, qvel) of the pmdyn pose x = (p, c) and rate xdot = (pdot, cdot); legs by pmdyn's IK."""
    x, xdot, (l, phi, psi), (ld, phid, psid) = ik_state(sys.params, x, xdot)
    q = np.zeros(sys.model.nq)
    v = np.zeros(sys.model.nv)
    q[sys.q_ff] = np.concatenate([x[:3], quat_from_cayley(x[3:])])
    v[sys.v_ff] = np.concatenate([xdot[:3], cayley_rate_body(x[3:]) @ xdot[3:]])
    q[sys.q_phi], q[sys.q_psi], q[sys.q_l] = phi, psi, l + LEG_OFFSET
    v[sys.v_phi], v[sys.v_psi], v[sys.v_l] = phid, psid, ld
    return q, v


def set_state(sys: MujocoSRSPM, x, xdot=None, data=None):
    """Write the pmdyn state into ``data`` (default ``sys.data``): qpos, qvel, time 0, warm start cleared."""
    d = sys.data if data is None else data
    q, v = to_mujoco(sys, x, xdot)
    mujoco.mj_resetData(sys.model, d)
    d.qpos[:], d.qvel[:] = q, v
    return d


def from_mujoco(sys: MujocoSRSPM, qpos, qvel=None):
    """pmdyn pose x = (p, c) and, if qvel is given, xdot = (pdot, cdot), from MuJoCo's (qpos, qvel)."""
    qf = np.asarray(qpos)[sys.q_ff]
    x = np.concatenate([qf[:3], cayley_from_quat(qf[3:])])
    if qvel is None:
        return x
    vf = np.asarray(qvel)[sys.v_ff]
    return x, np.concatenate([vf[:3], np.linalg.solve(cayley_rate_body(x[3:]), vf[3:])])


def legs(sys: MujocoSRSPM, qpos):
    """Leg lengths (m) from the slide coordinates."""
    return np.asarray(qpos)[sys.q_l] - LEG_OFFSET


def task_acceleration(sys: MujocoSRSPM, qpos, qvel, qacc):
    """pmdyn's xddot = (pddot, cddot) from MuJoCo's freejoint (qpos, qvel, qacc)."""
    x, xdot = from_mujoco(sys, qpos, qvel)
    w, af = np.asarray(qvel)[sys.v_ff][3:], np.asarray(qacc)[sys.v_ff]
    c, cd = x[3:], xdot[3:]
    s = 2.0 * (c @ cd) / (1.0 + c @ c)
    return np.concatenate([af[:3], np.linalg.solve(cayley_rate_body(c), af[3:] + s * w)])


# ---------------------------------------------------------------------------------------------------------
# dynamics
def set_forces(sys: MujocoSRSPM, forces=None, data=None):
    """Leg forces (N, positive extending) as the slide joints' applied generalised forces (zero: None)."""
    d = sys.data if data is None else data
    d.qfrc_applied[:] = 0.0
    if forces is not None:
        d.qfrc_applied[sys.v_l] = np.asarray(forces, float)
    return d


def forward(sys: MujocoSRSPM, x, xdot=None, forces=None):
    """``mj_forward`` at the pmdyn state: returns (qpos, qvel, qacc) (joint accelerations of the soft-constrained
    dynamics at a state that closes the loops exactly)."""
    require(__name__, "mujoco")
    d = set_state(sys, x, xdot)
    set_forces(sys, forces, d)
    mujoco.mj_forward(sys.model, d)
    return d.qpos.copy(), d.qvel.copy(), d.qacc.copy()


def loop_closure(sys: MujocoSRSPM, qpos=None, qvel=None, data=None):
    """Largest loop-closure violation, the max tip-to-vertex distance (m), at ``qpos`` (or at ``data``'s
    state); with ``qvel`` (or ``qvel=True`` for data's) also the largest relative tip-vertex speed (m/s)."""
    m = sys.model
    if qpos is not None:
        d = mujoco.MjData(m)
        d.qpos[:] = qpos
        if qvel is not None and qvel is not True:
            d.qvel[:] = qvel
    else:
        d = sys.data if data is None else data
    mujoco.mj_kinematics(m, d)
    gap = d.site_xpos[sys.tips] - d.site_xpos[sys.vertices]
    pos = float(np.max(np.linalg.norm(gap, axis=1)))
    if qvel is None:
        return pos
    mujoco.mj_comPos(m, d)
    jt, jv = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    vel = 0.0
    for a, b in zip(sys.tips, sys.vertices):
        mujoco.mj_jacSite(m, d, jt, None, int(a))
        Jt = jt.copy()
        mujoco.mj_jacSite(m, d, jv, None, int(b))
        vel = max(vel, float(np.linalg.norm((Jt - jv) @ d.qvel)))
    return pos, vel


@dataclass
class MujocoRun:
    """A MuJoCo run: output times, pmdyn poses (K, 6), leg lengths (K, 6), loop-closure violations at the
    outputs (K, 2: m, m/s) and their maxima, final (qpos, qvel), wall time (s) of the stepping loop only."""

    t: np.ndarray
    pose: np.ndarray
    legs: np.ndarray
    violation: np.ndarray
    max_violation: float
    max_velocity_violation: float
    qpos: np.ndarray
    qvel: np.ndarray
    seconds: float
    dt: float
    steps: int


def simulate(sys: MujocoSRSPM, x0, xdot0=None, *, t_end=1.0, forces=None, samples=100) -> MujocoRun:
    """Step the model (its own time step and integrator) from the pmdyn pose x0 (rates xdot0) under constant
    leg forces (N), recording every ``t_end / samples`` (a multiple of the step)."""
    require(__name__, "mujoco")
    m = sys.model
    dt = float(m.opt.timestep)
    n, every = output_steps(t_end, dt, samples, tol=1e-9)
    d = set_state(sys, x0, xdot0)
    set_forces(sys, forces, d)
    K = samples + 1
    T = np.arange(K) * (every * dt)
    pose, L, viol = np.zeros((K, 6)), np.zeros((K, 6)), np.zeros((K, 2))

    def record(k):
        pose[k] = from_mujoco(sys, d.qpos)
        L[k] = legs(sys, d.qpos)
        viol[k] = loop_closure(sys, data=d, qvel=True)

    record(0)
    step = mujoco.mj_step
    seconds = 0.0
    for k in range(1, K):
        t0 = time.perf_counter()
        step(m, d, every)
        seconds += time.perf_counter() - t0
        if not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError(f"MuJoCo state not finite at t = {d.time:.6g} s (dt = {dt:g})")
        record(k)
    return MujocoRun(T, pose, L, viol, float(viol[:, 0].max()), float(viol[:, 1].max()), d.qpos.copy(),
                     d.qvel.copy(), seconds, dt, n)
