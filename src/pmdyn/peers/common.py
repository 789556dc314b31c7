"""What the peers share: the optional import of their engine and its guard; for the Pinocchio peers the
constraint solver set-up, the free flyer's quaternion, the fixed-step RK4 run and its result.

:mod:`pmdyn.mechanisms.srspm.pinocchio`, :mod:`pmdyn.mechanisms.six_rss.pinocchio` and
:mod:`pmdyn.mechanisms.three_rpr.pinocchio` each build a closed-loop model and a right-hand side ``f(t, y)`` of the
plain vector ODE in Pinocchio's ``(q, v)``; :func:`run_rk4` steps it with :func:`pmdyn.ode.rk4_step` (so
there is one RK4 in the package), applies the peer's per-step correction (a renormalised quaternion, a
projection onto the loop-closure manifold) and records ``samples + 1`` outputs (``samples`` intervals, as in
:func:`pmdyn.simulate`). Each peer imports its engine through :func:`optional` into a module-level ``pin`` (or
``mujoco``) for its own calls; :func:`available` and :func:`require` name the engine they ask about.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import time
from dataclasses import dataclass

import numpy as np

from ..ode import rk4_step

@functools.cache
def optional(name):
    """``(module, None)`` if the engine ``name`` imports, else ``(None, the ImportError)`` (imported once).

    Examples
    --------
    >>> optional("no_such_engine")[0] is None
    True
    """
    try:  # the peers are optional (pip install -e '.[peers]')
        return importlib.import_module(name), None
    except ImportError as exc:  # pragma: no cover - depends on the environment
        return None, exc


#: engine -> its PyPI name
PYPI = {"pinocchio": "pin", "mujoco": "mujoco"}

__all__ = ["ClosedLoop", "RK4Result", "optional", "available", "require", "constraint_solver", "normalize_quaternion",
           "quaternion_rate", "output_steps", "run_rk4", "PYPI"]


def available(engine="pinocchio") -> bool:
    """True when the peer engine (``"pinocchio"``, PyPI ``pin``; ``"mujoco"``) is importable.

    Examples
    --------
    >>> isinstance(available(), bool), isinstance(available("mujoco"), bool)
    (True, True)
    """
    return optional(engine)[0] is not None


def require(module: str = __name__, engine="pinocchio"):
    """Raise ImportError, naming ``module`` (the peer that needs it), when ``engine`` is not importable.

    Examples
    --------
    >>> require("pmdyn.mechanisms.srspm.pinocchio") if available() else None
    """
    error = optional(engine)[1]
    if error is not None:
        raise ImportError(f"{module} needs {'Pinocchio' if engine == 'pinocchio' else 'MuJoCo'}: pip install -e "
                          f"'.[peers]' (PyPI name {PYPI[engine]!r}); import failed with: {error}")


@dataclass
class ClosedLoop:
    """The part of a built closed-loop Pinocchio model every peer has: the mechanism's parameters, the
    Pinocchio model and data, the loop constraints' models and data and the proximal settings of
    ``pin.constraintDynamics``. Each peer's model adds its index maps.

    Examples
    --------
    >>> [f.name for f in dataclasses.fields(ClosedLoop)]
    ['params', 'model', 'data', 'cmodels', 'cdatas', 'prox']
    """

    params: object
    model: object
    data: object
    cmodels: object
    cdatas: object
    prox: object


def constraint_solver(model, data, cmodels, accuracy, mu, max_iter):
    """``(cdatas, prox)``: the loop constraints' data and the proximal settings, after
    ``pin.initConstraintDynamics`` (the common end of the Pinocchio peers' ``build``).

    Examples
    --------
    >>> pin = optional("pinocchio")[0]
    >>> if pin is not None:
    ...     m = pin.Model()
    ...     cdatas, prox = constraint_solver(m, m.createData(), pin.StdVec_RigidConstraintModel(), 1e-14, 0.0, 10)
    ...     assert len(cdatas) == 0
    """
    pin = optional("pinocchio")[0]
    cdatas = pin.StdVec_RigidConstraintData()
    for cm in cmodels:
        cdatas.append(cm.createData())
    pin.initConstraintDynamics(model, data, cmodels)
    return cdatas, pin.ProximalSettings(accuracy, mu, max_iter)


def normalize_quaternion(y, start):
    """Scale ``y[start:start + 4]`` (a free flyer's quaternion) to unit length, in place; returns y.

    Examples
    --------
    >>> import numpy as np
    >>> normalize_quaternion(np.array([0.0, 0.0, 0.0, 2.0]), 0).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    y[start:start + 4] /= np.sqrt(y[start:start + 4] @ y[start:start + 4])
    return y


def quaternion_rate(quat, omega):
    """``d quat / dt`` of the quaternion ``(x, y, z, w)`` under the body angular velocity omega:
    ``quat (x) (0, omega) / 2``.

    Examples
    --------
    >>> import numpy as np
    >>> quaternion_rate(np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 2.0])).tolist()
    [0.0, 0.0, 1.0, -0.0]
    """
    qv, w = quat[:3], quat[3]
    return np.r_[0.5 * (w * omega + np.cross(qv, omega)), -0.5 * (qv @ omega)]


@dataclass
class RK4Result:
    """A fixed-step RK4 run of a Pinocchio peer.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Output times (s), ``K = samples + 1``.
    pose : ndarray, shape (K, n)
        pmdyn's task coordinates at the outputs.
    actuators : ndarray, shape (K, m)
        The actuated coordinates at the outputs (leg lengths m, crank angles rad); also readable under the
        peer's own name, :attr:`actuated` (``run.legs``, ``run.cranks``).
    violation : ndarray, shape (K,) or (K, 2)
        Loop-closure violation at the outputs: position (m) and, where measured, velocity (m/s).
    q, v : ndarray or None
        Final Pinocchio configuration and velocity.
    seconds : float
        Wall time (s) of the integration loop, outputs excluded.
    dt : float
        Step (s).
    steps : int
        Number of steps.
    actuated : str
        The peer's name of :attr:`actuators`.

    Examples
    --------
    >>> import numpy as np
    >>> run = RK4Result(np.zeros(1), np.zeros((1, 3)), np.ones((1, 3)), np.zeros(1), None, None, 0.0, 1e-3, 0)
    >>> run.legs.tolist()
    [[1.0, 1.0, 1.0]]
    """

    t: np.ndarray
    pose: np.ndarray
    actuators: np.ndarray
    violation: np.ndarray
    q: np.ndarray | None
    v: np.ndarray | None
    seconds: float
    dt: float
    steps: int
    actuated: str = "legs"

    def __getattr__(self, name):
        if name != "actuated" and name == self.__dict__.get("actuated"):
            return self.actuators
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def output_steps(t_end, dt, samples, tol=1e-12):
    """``(n, every)``: the number of steps of size dt in t_end and the steps per output interval.

    Raises ValueError if t_end is not a multiple of dt (to ``tol`` relative to max(1, t_end)) or the steps
    cannot be split into ``samples`` intervals.

    Examples
    --------
    >>> output_steps(1.0, 1e-3, 100)
    (1000, 10)
    """
    n = int(round(t_end / dt))
    if abs(n * dt - t_end) > tol * max(1.0, t_end):
        raise ValueError(f"t_end = {t_end} is not a multiple of dt = {dt}")
    every = n // samples
    if every * samples != n:
        raise ValueError(f"{n} steps cannot be split into {samples} output intervals")
    return n, every


def run_rk4(f, y, *, t_end, dt, samples, record, after_step=None):
    """Integrate ``y' = f(t, y)`` from t = 0 by fixed RK4 steps; ``record(k, y)`` at the ``samples + 1`` outputs.

    Parameters
    ----------
    f : callable
        ``f(t, y) -> ydot``, stage times ``(step - 1) dt + {0, dt/2, dt}``.
    y : ndarray
        Initial state.
    t_end, dt, samples
        Span (s), step (s) and output intervals (see :func:`output_steps`).
    record : callable
        ``record(k, y)`` stores output k (k = 0 .. samples); its time is not counted in the wall time.
    after_step : callable, optional
        ``after_step(y) -> y`` applied after every step (renormalisation, projection).

    Returns
    -------
    (y, times, seconds, n)
        Final state, output times (s), wall time of the stepping (s), number of steps.

    Examples
    --------
    >>> import numpy as np
    >>> out = np.zeros(3)
    >>> y, T, _, n = run_rk4(lambda t, y: -y, np.array([1.0]), t_end=0.2, dt=0.1, samples=2,
    ...                      record=lambda k, y: out.__setitem__(k, y[0]))
    >>> n, T.tolist(), bool(abs(out[-1] - np.exp(-0.2)) < 1e-5)
    (2, [0.0, 0.1, 0.2], True)
    """
    n, every = output_steps(t_end, dt, samples)
    record(0, y)
    seconds = 0.0
    t0 = time.perf_counter()
    for step in range(1, n + 1):
        y = rk4_step(f, (step - 1) * dt, y, dt)
        if after_step is not None:
            y = after_step(y)
        if step % every == 0:
            seconds += time.perf_counter() - t0
            record(step // every, y)
            t0 = time.perf_counter()
    seconds += time.perf_counter() - t0
    return y, np.linspace(0.0, n * dt, samples + 1), seconds, n


def sampled_rk4(f, y0, nq, *, t_end, dt, samples, outputs, after_step=None, actuated="legs") -> RK4Result:
    """:func:`run_rk4` of a peer's state ``y = (q, v)`` (``nq`` configuration entries), with its outputs as an
    :class:`RK4Result`: ``outputs(q, v) -> (pose, actuators, violation)`` at each of the ``samples + 1`` output
    times, ``actuated`` the peer's name of its actuated coordinates ("legs", "cranks").

    Examples
    --------
    >>> import numpy as np
    >>> run = sampled_rk4(lambda t, y: np.r_[y[1], -y[0]], np.array([1.0, 0.0]), 1, t_end=0.2, dt=0.1, samples=2,
    ...                   outputs=lambda q, v: (q, -q, abs(v)), actuated="cranks")
    >>> run.pose.shape, run.cranks[:, 0].tolist() == (-run.pose[:, 0]).tolist(), run.steps
    ((3, 1), True, 2)
    """
    rows = []

    def record(k, y):
        rows.append(tuple(np.asarray(a, dtype=float) for a in outputs(y[:nq], y[nq:])))

    y, T, seconds, n = run_rk4(f, y0, t_end=t_end, dt=dt, samples=samples, record=record, after_step=after_step)
    pose, act, viol = (np.array([r[i] for r in rows]) for i in range(3))
    return RK4Result(T, pose, act, viol, y[:nq].copy(), y[nq:].copy(), seconds, dt, n, actuated)
