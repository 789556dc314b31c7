"""What the Pinocchio peers share: the optional import and its guard, the fixed-step RK4 run and its result.

:mod:`pmdyn.peers.pinocchio_srspm`, :mod:`pmdyn.peers.pinocchio_six_rss` and
:mod:`pmdyn.peers.pinocchio_three_rpr` each build a closed-loop model and a right-hand side ``f(t, y)`` of the
plain vector ODE in Pinocchio's ``(q, v)``; :func:`run_rk4` steps it with :func:`pmdyn.ode.rk4_step` (so
there is one RK4 in the package), applies the peer's per-step correction (a renormalised quaternion, a
projection onto the loop-closure manifold) and records ``samples + 1`` outputs (``samples`` intervals, as in
:func:`pmdyn.simulate`). The peers keep a module-level ``pin`` (this module's) for their own calls.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..ode import rk4_step

try:  # the peer is optional (pip install -e '.[peers]')
    import pinocchio as pin
except ImportError as exc:  # pragma: no cover - depends on the environment
    pin = None
    IMPORT_ERROR = exc
else:
    IMPORT_ERROR = None

__all__ = ["RK4Result", "available", "require", "output_steps", "run_rk4", "pin", "IMPORT_ERROR"]


def available() -> bool:
    """True when ``pinocchio`` (PyPI ``pin``) is importable.

    Examples
    --------
    >>> from pmdyn.peers import pinocchio_common
    >>> isinstance(pinocchio_common.available(), bool)
    True
    """
    return pin is not None


def require(module: str = __name__):
    """Raise ImportError, naming ``module`` (the peer that needs it), when Pinocchio is not importable.

    Examples
    --------
    >>> from pmdyn.peers.pinocchio_common import available, require
    >>> require("pmdyn.peers.pinocchio_srspm") if available() else None
    """
    if pin is None:
        raise ImportError(f"{module} needs Pinocchio: pip install -e '.[peers]' "
                          f"(PyPI name 'pin'); import failed with: {IMPORT_ERROR}")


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


def output_steps(t_end, dt, samples):
    """``(n, every)``: the number of steps of size dt in t_end and the steps per output interval.

    Raises ValueError if t_end is not a multiple of dt or the steps cannot be split into ``samples`` intervals.

    Examples
    --------
    >>> output_steps(1.0, 1e-3, 100)
    (1000, 10)
    """
    n = int(round(t_end / dt))
    if abs(n * dt - t_end) > 1e-12 * max(1.0, t_end):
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
