"""Computed-torque trajectory tracking of a parallel manipulator (thesis Chapter 7, conventions §7).

The plant is the ECS model mapped to task space (:class:`pmdyn.formulations.extended.TaskSpace`: the SRSPM's
:class:`~pmdyn.mechanisms.srspm.specification.ExtendedTask`, the 6-RSS's :class:`~pmdyn.mechanisms.six_rss.specification.SixRSSTask`, or
any other specification's). The control law is the companion code's, in **actuator space**: with the actuated
coordinates ``theta = theta(x)`` (the SRSPM's leg lengths, the 6-RSS's crank angles),

    e = theta_d - theta,   tau' = thetadd_d + Kp e + Kv edot,   u = M_theta tau' + C_theta thetadot + G_theta.

Here ``u`` is computed without forming ``M_theta``: since ``thetadd = J xdd + Jdot xdot`` (``J = dtheta/dx``),
the task acceleration that gives ``thetadd = tau'`` is ``xdd* = J^-1 (tau' - Jdot xdot)``, and the inputs are the
model's inverse dynamics at ``(x, xdot, xdd*)`` (:meth:`TaskSpace.inverse_dynamics`). With a perfect model the
closed loop is then exactly ``e'' + Kv e' + Kp e = 0`` (:func:`error_ode_solution`). The actuator-space
kinematics (theta, its rates and J at a task state) are generated from the mechanism's description and
closed-form IK (:class:`pmdyn.formulations.extended.ActuatorKinematics`), the same code for every mechanism.

Example
-------
>>> import numpy as np
>>> from pmdyn.control import ComputedTorque, circle, simulate_tracking
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> ref = circle()
>>> res = simulate_tracking(ComputedTorque(ExtendedTask(), ref), *ref(0.0)[:2], t_end=0.1, samples=10)
>>> bool(res.error.max() < 1e-7)
True

Reference trajectories return ``(x_d, xd_d, xdd_d)``, vectors of the model's task dimension in the units of
its task coordinates (:func:`pmdyn.control.workspace.units`; per second, per second squared). The thesis's
(:func:`circle`, :func:`lissajous`, :func:`rectangle` with their defaults) move a platform's centre (m) and
keep it parallel to the base (Cayley parameters zero): 6-vectors. :func:`placed` puts the same shapes in any
model's workspace, for any task dimension (:func:`pmdyn.control.study.reference`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import validation as check
from ..errors import ParameterError, SingularityError
from ..numerics import COND_LIMIT, condition_number
from ..formulations.extended import TaskSpace
from ..ode import integrate

__all__ = ["ReferenceTrajectory", "task_trajectory", "circle", "lissajous", "rectangle", "placed", "SHAPES",
           "ComputedTorque", "TrackingResult", "simulate_tracking", "error_ode_solution", "KP", "KV"]

KP = 2000.0                       # 1/s^2, the thesis's gain (conventions §7)
KV = 2.0 * math.sqrt(2000.0)      # 1/s, critical damping: omega_n = sqrt(Kp) = 44.72 rad/s


# ---- reference trajectories -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceTrajectory:
    """A desired motion: ``traj(t) -> (x_d, xd_d, xdd_d)``, each of shape (n,): the task dimension with
    ``task=True`` (any mechanism's), else a platform pose (6,) whose orientation stays zero.

    ``duration`` is the thesis's run time (s); ``breakpoints`` the times (s) in ``(0, duration)`` where the
    reference is not smooth (velocity jumps): the closed-loop run restarts the integrator there.
    ``position(t)`` returns the platform centre, its rate and acceleration (each shape (3,)); with
    ``task=True`` it returns the whole task-coordinate vectors instead (any mechanism's, e.g. a planar one's
    (x, y, phi)), see :func:`task_trajectory`.

    Examples
    --------
    >>> ref = circle(radius=0.05, height=0.35)                  # a ReferenceTrajectory
    >>> x, xd, xdd = ref(0.0)
    >>> type(ref).__name__, x.shape, ref.breakpoints
    ('ReferenceTrajectory', (6,), ())
    """

    name: str
    duration: float
    position: object = field(repr=False)          # t -> (p, pd, pdd), each shape (3,) (or the task vectors)
    breakpoints: tuple = ()
    task: bool = False
    vectorised: bool = False                      # position(t) also takes a column (K, 1) of times

    def __call__(self, t):
        t = float(t)
        if not math.isfinite(t):
            raise ParameterError(f"{self.name}: time must be finite, got {t!r}")
        p, pd, pdd = self.position(t)
        if self.task:
            return np.asarray(p, float), np.asarray(pd, float), np.asarray(pdd, float)
        z = np.zeros(3)
        return np.concatenate([p, z]), np.concatenate([pd, z]), np.concatenate([pdd, z])

    def path(self, times):
        """Desired task coordinates at many times, shape (K, n)."""
        return self.samples(times)[0]

    def samples(self, times):
        """``(x_d, xd_d, xdd_d)`` at many times, each shape (K, n): one vectorised call of ``position`` where
        it takes an array of times (the shipped references), else one call per time."""
        times = np.asarray(times, float)
        if self.vectorised and len(times) and np.isfinite(times).all():
            p, pd, pdd = (np.asarray(v, float) for v in self.position(times[:, None]))
            if not self.task:
                z = np.zeros((len(times), 3))
                p, pd, pdd = (np.hstack([v, z]) for v in (p, pd, pdd))
            return p, pd, pdd
        rows = [self(t) for t in times]
        return tuple(np.array([r[i] for r in rows]).reshape(len(times), -1) for i in range(3))


def task_trajectory(name, duration, position, breakpoints=()):
    """A reference in any mechanism's task coordinates: ``position(t) -> (x_d, xd_d, xdd_d)``, arrays of the
    task dimension (e.g. a planar manipulator's (x, y, phi)).

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.control.tracking import task_trajectory
    >>> ref = task_trajectory("still", 1.0, lambda t: (np.array([0.1, 0.2, 0.0]), np.zeros(3), np.zeros(3)))
    >>> ref(0.5)[0].tolist()
    [0.1, 0.2, 0.0]
    """
    return ReferenceTrajectory(name, float(duration), position, tuple(breakpoints), task=True)


def _sines(amp, omega, phase, offset):
    amp, omega, phase, offset = (np.asarray(v, float) for v in (amp, omega, phase, offset))

    def position(t):
        s, c = np.sin(omega * t - phase), np.cos(omega * t - phase)
        return offset + amp * s, amp * omega * c, -amp * omega ** 2 * s
    return position


def circle(radius=0.3, height=1.0, period=math.pi):
    """The companion code's circle: ``x = r sin(w t - pi/2)``, ``y = r sin(w t)``, ``z = height``, ``w = 2 pi / period``.

    Defaults: radius 0.3 m at z = 1 m, one revolution in pi s, starting at (-r, 0, z), clockwise seen from +z.
    (The thesis text says radius 0.4 m in 1.57 s.)

    Examples
    --------
    >>> x, xd, xdd = circle()(0.0)
    >>> x.tolist()                                             # starts at (-r, 0, z)
    [-0.3, 0.0, 1.0, 0.0, 0.0, 0.0]
    """
    w = 2.0 * math.pi / period
    return ReferenceTrajectory("circle", period,
                               _sines([radius, radius, 0.0], [w, w, 0.0], [math.pi / 2, 0.0, 0.0], [0, 0, height]),
                               vectorised=True)


def lissajous(duration=math.pi):
    """The thesis's 3-D Lissajous curve (§7.2.2, Table A.2): ``x = 0.4 sin(2t - pi/2)``, ``y = 0.2 sin(8t)``,
    ``z = 1 + (0.4/3) sin(4t - pi/2)``; run for pi s by default (one period).

    Examples
    --------
    >>> ref = lissajous()
    >>> bool(abs(ref(0.0)[0][0] + 0.4) < 1e-15), len(ref(0.0))
    (True, 3)
    """
    return ReferenceTrajectory("lissajous", duration,
                               _sines([0.4, 0.2, 0.4 / 3], [2.0, 8.0, 4.0], [math.pi / 2, 0.0, math.pi / 2], [0, 0, 1.0]),
                               vectorised=True)


RECTANGLE_CORNERS = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])


def rectangle(side_time=1.0, corners=RECTANGLE_CORNERS, height=1.0):
    """Straight sides at constant speed through ``corners`` (m, in the plane z = ``height``) and back to the
    first, ``side_time`` s per side; ``xdd_d = 0``, the velocity jumps at the corners (right-continuous).
    Periodic beyond one lap. Default: the companion code's (0.5, 0.5) -> (-0.5, 0.5) -> (-0.5, -0.5) ->
    (0.5, -0.5) -> (0.5, 0.5).

    Examples
    --------
    >>> ref = rectangle()
    >>> ref(0.0)[0][:3].tolist(), ref.duration
    ([0.5, 0.5, 1.0], 4.0)
    """
    side_time = float(side_time)
    if not side_time > 0 or not math.isfinite(side_time):
        raise ParameterError(f"side_time must be a positive number of seconds, got {side_time!r}")
    C = np.asarray(corners, float)
    if C.ndim != 2 or C.shape[1] != 2 or len(C) < 2 or not np.isfinite(C).all():
        raise ParameterError(f"corners must be a finite (n >= 2, 2) array of (x, y) in m, got {corners!r}")
    n = len(C)
    lap = n * side_time

    def position(t):
        if np.ndim(t):                         # a column of times: the same arithmetic, row by row
            s = t[:, 0] % lap
            k = np.minimum((s // side_time).astype(int), n - 1)
            a, b = C[k], C[(k + 1) % n]
            v = (b - a) / side_time
            p = a + v * (s - k * side_time)[:, None]
            z = np.zeros(len(s))
            return (np.column_stack([p, np.full(len(s), float(height))]), np.column_stack([v, z]),
                    np.zeros((len(s), 3)))
        s = t % lap
        k = min(int(s // side_time), n - 1)
        a, b = C[k], C[(k + 1) % n]
        v = (b - a) / side_time
        p = a + v * (s - k * side_time)
        return np.array([p[0], p[1], height]), np.array([v[0], v[1], 0.0]), np.zeros(3)
    return ReferenceTrajectory(f"rectangle-{side_time:g}s", lap, position,
                               tuple(k * side_time for k in range(1, n)), vectorised=True)


#: The named shapes of :func:`placed`, in a box of half-widths (h0, h1, h2) on the first length coordinates:
#: a circle of radius 0.6 min(h0, h1), the thesis's Lissajous curve with amplitudes (0.8 h0, 0.4 h1, 0.8 h2 / 3),
#: squares through the corners (+-h0, +-h1), 1 s and 0.5 s per side. With the SRSPM's box (half-widths 0.5 m
#: about z = 1 m) they are the thesis's circle, Lissajous curve and squares.
SHAPES = ("circle", "lissajous", "square4", "square2")


def placed(shape, centre, half, axes):
    """The reference ``shape`` (:data:`~pmdyn.control.tracking.SHAPES`) in a box of task coordinates:
    ``centre`` (n,) and half-widths ``half`` (n,), moving the task coordinates ``axes`` (indices of lengths, in
    m: the first two for a plane curve, a third for the Lissajous curve's height); the other coordinates stay
    at the centre. Returns a :class:`ReferenceTrajectory` of the task dimension n.

    Examples
    --------
    >>> import numpy as np
    >>> ref = placed("circle", [0.05, -0.05, 0.1], [0.2, 0.2, 0.0], [0, 1])     # a planar pose (x, y, alpha)
    >>> [round(float(v), 12) for v in ref(0.0)[0]]
    [-0.07, -0.05, 0.1]
    """
    centre, half = np.array(centre, float), np.array(half, float)
    axes = [int(a) for a in axes]
    if centre.shape != half.shape or centre.ndim != 1 or len(axes) < 2 or not np.isfinite(centre).all() \
            or not np.isfinite(half).all():
        raise ParameterError(f"placed: centre and half must be finite vectors of one size and axes at least two "
                             f"task indices, got {centre!r}, {half!r}, {axes!r}")
    h = half[axes]
    c = centre[axes]
    if shape == "circle":
        r = 0.6 * min(h[0], h[1])
        base = circle(radius=r, height=0.0)
        k = 2
    elif shape == "lissajous":
        k = min(3, len(axes))
        amp = [0.8 * h[0], 0.4 * h[1], 0.8 * h[2] / 3 if k == 3 else 0.0]
        base = ReferenceTrajectory("lissajous", math.pi, _sines(amp, [2.0, 8.0, 4.0], [math.pi / 2, 0.0, math.pi / 2],
                                                                [0, 0, 0.0]), vectorised=True)
    elif shape in ("square4", "square2"):
        corners = np.array([[h[0], h[1]], [-h[0], h[1]], [-h[0], -h[1]], [h[0], -h[1]]])
        base = rectangle(1.0 if shape == "square4" else 0.5, corners=corners, height=0.0)
        k = 2
    else:
        raise ParameterError(f"reference must be one of {', '.join(SHAPES)}, got {shape!r}")
    idx = axes[:k]
    offset = c[:k]

    def position(t):
        p, pd, pdd = base.position(t)
        shape_ = (len(t), len(centre)) if np.ndim(t) else (len(centre),)
        x, xd, xdd = np.broadcast_to(centre, shape_).copy(), np.zeros(shape_), np.zeros(shape_)
        x[..., idx] = offset + p[..., :k]
        xd[..., idx] = pd[..., :k]
        xdd[..., idx] = pdd[..., :k]
        return x, xd, xdd
    return ReferenceTrajectory(base.name, base.duration, position, base.breakpoints, task=True, vectorised=True)


def error_ode_solution(t, e0, ed0, kp=KP):
    """The critically damped error ``e(t) = (e0 + (ed0 + w e0) t) exp(-w t)``, ``w = sqrt(kp)``
    (solution of ``e'' + 2 w e' + w^2 e = 0``); ``t`` shape (K,), ``e0, ed0`` shape (n,); returns (K, n).

    Examples
    --------
    >>> import numpy as np
    >>> e = error_ode_solution(np.array([0.0, 1.0]), np.ones(6), np.zeros(6), kp=4.0)
    >>> e.shape, e[0].tolist() == [1.0] * 6, bool(np.allclose(e[1], 3 * np.exp(-2.0)))
    ((2, 6), True, True)
    """
    w = math.sqrt(kp)
    t = np.asarray(t, float)[:, None]
    return (np.asarray(e0) + (np.asarray(ed0) + w * np.asarray(e0)) * t) * np.exp(-w * t)


# ---- controller ----------------------------------------------------------------------------------------
class ComputedTorque:
    """Feedback linearisation plus PD in actuator space on the ECS->task model.

    Parameters
    ----------
    task : TaskSpace
        The model used by the controller (here also the plant of :func:`simulate_tracking`): any mechanism's
        :class:`~pmdyn.formulations.extended.TaskSpace` (the SRSPM's ExtendedTask, the 6-RSS's SixRSSTask, ...).
    trajectory : ReferenceTrajectory
    kp, kv : float
        Scalar gains (1/s^2, 1/s): ``Kp = kp I``, ``Kv = kv I``.
    cond_limit : float
        Condition number of ``J = dtheta/dx`` above which it is treated as singular.

    Examples
    --------
    >>> from pmdyn.control import ComputedTorque, circle
    >>> from pmdyn.mechanisms.six_rss.specification import SixRSSTask
    >>> ctl = ComputedTorque(SixRSSTask(), circle(radius=0.05, height=0.35))
    >>> x, xd, _ = ctl.trajectory(0.0)
    >>> ctl.forces(0.0, x, xd).shape
    (6,)
    """

    def __init__(self, task, trajectory, kp=KP, kv=KV, cond_limit=COND_LIMIT):
        if not isinstance(task, TaskSpace):
            raise ParameterError(f"task must be a TaskSpace (e.g. an ExtendedTask), got {type(task).__name__}")
        kp, kv = float(kp), float(kv)
        if not (kp > 0 and kv > 0 and math.isfinite(kp) and math.isfinite(kv)):
            raise ParameterError(f"gains must be positive and finite, got kp = {kp!r}, kv = {kv!r}")
        self.task, self.trajectory, self.kp, self.kv, self.cond_limit = task, trajectory, kp, kv, cond_limit
        self.params = task.params
        self.kinematics = task.kinematics

    def desired(self, t):
        """(theta_d, thetad_d, thetadd_d) and x_d at time t, from the IK of the desired pose."""
        xd, xdd, xddd = self.trajectory(t)
        l, ld, ldd, _ = self.kinematics(xd, xdd, xddd)
        return l, ld, ldd, xd

    def actuator_state(self, x, xdot):
        """(theta, thetadot, J) at the pose x and its rate."""
        l, ld, _, J = self.kinematics(x, xdot)
        return l, ld, J

    def forces(self, t, x, xdot):
        """The inputs (the SRSPM's leg forces in N, the 6-RSS's motor torques in N m) of the control law at time
        t and state (x, xdot)."""
        t = check.number(t, "t", unit="s")
        x, xdot = self.task.check_task(x, "x"), self.task.check_task(xdot, "xdot", 1)
        return check.finite(self.forces_unchecked(t, x, xdot), "forces", t)

    def forces_unchecked(self, t, x, xdot):
        """:meth:`forces` without the argument checks (x, xdot float arrays): the closed loop's inner call."""
        th_d, thd_d, thdd_d, _ = self.desired(t)
        th, thd, Jd_xd, J = self.kinematics(x, xdot)
        tau = thdd_d + self.kp * (th_d - th) + self.kv * (thd_d - thd)
        try:
            Jinv = np.linalg.inv(J)
            cond = condition_number(J, Jinv)
        except np.linalg.LinAlgError:
            cond = np.inf
        if not cond < self.cond_limit:
            raise SingularityError(
                f"computed torque at t = {t:.6g} s: the actuator Jacobian dtheta/dx is singular (1-norm condition number "
                f"{cond:.3g} >= {self.cond_limit:.3g}) at pose x = {np.array2string(x, precision=5)}",
                matrix="dl/dx", cond=cond, time=t, state=np.concatenate([x, xdot]))
        xdd = Jinv @ (tau - Jd_xd)
        return self.task.inverse_unchecked(t, np.concatenate([x, xdot]), xdd)[0]


# ---- closed loop ---------------------------------------------------------------------------------------
@dataclass
class TrackingResult:
    """A closed-loop run; arrays sampled at ``t`` (K,).

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> ref = circle()
    >>> res = simulate_tracking(ComputedTorque(ExtendedTask(), ref), *ref(0.0)[:2], t_end=0.01, samples=1)
    >>> type(res).__name__, res.pose.shape, res.forces.shape
    ('TrackingResult', (2, 6), (2, 6))
    """

    t: np.ndarray              # s
    pose: np.ndarray           # (K, n) actual task coordinates (units: pmdyn.control.workspace.units)
    velocity: np.ndarray       # (K, n) their rates
    legs: np.ndarray           # (K, m) actuated coordinates (the SRSPM's leg lengths in m, crank angles in rad)
    desired: np.ndarray        # (K, n) desired task coordinates
    error: np.ndarray          # (K,) |p_d - p| over the task coordinates that are lengths (the position), m
    actuator_error: np.ndarray  # (K, m) theta_d - theta, in the actuated coordinates' units
    forces: np.ndarray         # (K, m) applied inputs (N or N m; the held value with a zero-order hold)
    wall_time: float           # s, the integration alone
    nfev: int
    hold: float | None
    trajectory: str

    def after(self, t0):
        """Boolean mask of the samples at t >= t0."""
        return self.t >= t0 - 1e-12

    @property
    def errors(self):
        """(K, n) ``desired - pose``, per task coordinate in its own unit."""
        return self.desired - self.pose


def position_error(task, desired, pose):
    """(K,) the norm of ``desired - pose`` over the task coordinates that are lengths (m) of ``task``'s model."""
    from .workspace import position_index
    idx = position_index(task.spec)
    return np.linalg.norm(np.asarray(desired)[:, idx] - np.asarray(pose)[:, idx], axis=1)


def _pieces(t_end, breakpoints):
    edges = [0.0] + [b for b in breakpoints if 0.0 < b < t_end] + [t_end]
    return list(zip(edges[:-1], edges[1:]))


def simulate_tracking(controller, x0, xdot0=None, t_end=None, samples=314, method="dop853", rtol=1e-10,
                      atol=1e-10, hold=None):
    """Integrate the closed loop (plant = ``controller.task``) from the pose x0 and rate xdot0.

    ``hold=None``: the forces are recomputed at every right-hand-side call (continuous control). ``hold=dt``:
    zero-order hold with sampling time dt (s): the forces are computed at t = k dt from the state there and
    kept constant until the next sample (the integration restarts at every sample). Without hold the
    integration restarts at the reference's breakpoints (corners of the rectangle).
    Outputs at ``samples + 1`` equally spaced times in [0, t_end] (``samples`` output intervals, as in
    :func:`pmdyn.simulate`; default ``t_end``: the trajectory's duration).

    Examples
    --------
    >>> from pmdyn.control.tracking import ComputedTorque, simulate_tracking, circle
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> ref = circle()
    >>> res = simulate_tracking(ComputedTorque(ExtendedTask(), ref), *ref(0.0)[:2], t_end=0.02, samples=2)
    >>> res.t.tolist(), res.pose.shape                          # samples intervals: samples + 1 outputs
    ([0.0, 0.01, 0.02], (3, 6))
    """
    if not isinstance(controller, ComputedTorque):
        raise ParameterError(f"controller must be a ComputedTorque, got {type(controller).__name__}")
    task, ref = controller.task, controller.trajectory
    t_end = check.number(ref.duration if t_end is None else t_end, "t_end", low=0.0, low_open=True, unit="s")
    samples = check.count(samples, "samples")
    check.choice(method, "method", ("rkf45", "dop853"))
    rtol, atol = check.tolerances(rtol, atol)
    if hold is not None:
        hold = check.number(hold, "hold", low=0.0, low_open=True, unit="s")
    y = task.initial_state(x0, xdot0)
    n = task.n_indep
    t_out = np.linspace(0.0, t_end, samples + 1)
    Y = np.empty((len(t_out), 2 * n))
    U = np.empty((len(t_out), task.n_inputs))
    Y[0] = y
    nfev = 0
    opts = {"rtol": rtol, "atol": atol} if method != "rk4" else {}

    def closed(t, yy):
        task.inputs = controller.forces_unchecked(t, yy[:n], yy[n:])
        return task.rhs_unchecked(t, yy)

    def held(t, yy):
        return task.rhs_unchecked(t, yy)

    start = time.perf_counter()
    if hold is None:
        U[0] = controller.forces(0.0, y[:n], y[n:])
        for a, b in _pieces(t_end, ref.breakpoints):
            mask = (t_out > a) & (t_out <= b)
            te = np.concatenate([t_out[mask], [b]]) if not mask.any() or t_out[mask][-1] < b else t_out[mask]
            sol = integrate(closed, (a, b), y, method=method, t_eval=te, **opts)
            nfev += sol.nfev
            Y[mask] = sol.y[1:1 + mask.sum()]
            y = sol.y[-1]
    else:
        dt = float(hold)
        if not dt > 0:
            raise ParameterError(f"hold must be a positive sampling time (s) or None, got {hold!r}")
        steps = int(math.ceil(t_end / dt - 1e-9))
        U[0] = controller.forces(0.0, y[:n], y[n:])
        for k in range(steps):
            a, b = k * dt, min((k + 1) * dt, t_end)
            u = controller.forces(a, y[:n], y[n:])
            task.inputs = u
            mask = (t_out > a + 1e-12) & (t_out <= b + 1e-12)
            te = np.concatenate([np.minimum(t_out[mask], b), [b]])
            sol = integrate(held, (a, b), y, method=method, t_eval=te, **opts)
            nfev += sol.nfev
            Y[mask] = sol.y[1:1 + mask.sum()]
            U[mask] = u
            y = sol.y[-1]
    wall = time.perf_counter() - start

    if hold is None:
        for i in range(1, len(t_out)):
            U[i] = controller.forces(t_out[i], Y[i, :n], Y[i, n:])
    pose = Y[:, :n]
    kin, rest = controller.kinematics, np.zeros(n)
    legs = np.array([kin(x, rest)[0] for x in pose])
    desired = ref.path(t_out)
    th_d = np.array([kin(x, rest)[0] for x in desired])
    return TrackingResult(t=t_out, pose=pose, velocity=Y[:, n:], legs=legs, desired=desired,
                          error=position_error(task, desired, pose), actuator_error=th_d - legs,
                          forces=U, wall_time=wall, nfev=nfev, hold=hold, trajectory=ref.name)
