"""Operational-space (task-space) computed torque on the ECS->task model (thesis §8.2, beyond the thesis).

The ECS model mapped to task space is ``M_x(x) xdd + h_x(x, xd) = Q_x = A(x)^T u``, with ``A^T = S^T B`` the map
from the inputs u (the SRSPM's leg forces) to the task-space generalised force (for the SRSPM ``A = dl/dx``, so
that ``u = (dl/dx)^-T Q_x``). The operational-space law puts the PD in **task space**:

    e = x_d - x,   F = M_x (xdd_d + Kv edot + Kp e) + h_x,   u = A^-T F,

so that with an exact model the task error obeys ``e'' + Kv e' + Kp e = 0`` itself (actuator-space computed
torque, :class:`~pmdyn.control.tracking.ComputedTorque`, makes the *leg-length* error obey it). ``M_x`` and
``h_x`` are not formed: the model's inverse dynamics at ``(x, xd, xdd*)`` with ``xdd* = xdd_d + Kv edot + Kp e``
returns ``A^-T (M_x xdd* + h_x)`` in one generated call (:meth:`TaskSpace.inverse_unchecked`);
:func:`task_model` forms them when they are wanted (the MPC, :mod:`pmdyn.control.mpc`).

Example
-------
>>> from pmdyn.control import OperationalSpace, circle
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> ctl = OperationalSpace(ExtendedTask(), circle())
>>> x, xd, _ = ctl.trajectory(0.0)
>>> ctl.forces(0.0, x, xd).shape
(6,)
"""

from __future__ import annotations

import numpy as np

from .tracking import ComputedTorque

__all__ = ["OperationalSpace", "task_model", "input_map"]


class _Units(dict):
    def __init__(self, make):
        super().__init__()
        self.make = make

    def __missing__(self, n):
        value = self[n] = self.make(n)
        return value


_ZERO = _Units(lambda n: np.zeros(n))
_EYE = _Units(lambda n: [row.copy() for row in np.eye(n)])


class OperationalSpace(ComputedTorque):
    """Task-space (operational-space) computed torque: PD on the pose error, the ECS->task model's inverse
    dynamics as the feed-forward and linearising term. Same parameters as
    :class:`~pmdyn.control.tracking.ComputedTorque` (gains ``Kp = kp I``, ``Kv = kv I`` on the 6 task
    coordinates; the Cayley parameters' error is the rotational part).

    Examples
    --------
    >>> from pmdyn.control import OperationalSpace, circle
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> ref = circle()
    >>> x, xd, _ = ref(0.0)
    >>> OperationalSpace(ExtendedTask(), ref).forces(0.0, x, xd).shape
    (6,)"""

    def forces_unchecked(self, t, x, xdot):
        xr, xdr, xddr = self.trajectory(t)
        xdd = xddr + self.kv * (xdr - xdot) + self.kp * (xr - x)
        return self.task.inverse_unchecked(t, np.concatenate([x, xdot]), xdd)[0]


def input_map(task, x, xdot, t=None):
    """The affine map from task accelerations to inputs at the state (x, xdot): ``u = G xdd + g`` with
    ``G = A^-T M_x`` and ``g = A^-T h_x`` (shapes (m, n), (m,)), from n + 1 calls of the inverse dynamics
    (exact: the inverse dynamics is affine in xdd).

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> task = ExtendedTask()
    >>> x, xd, xdd = np.array([0, 0, 1.0, 0, 0, 0]), np.zeros(6), np.full(6, 0.1)
    >>> G, g = input_map(task, x, xd)
    >>> bool(np.allclose(G @ xdd + g, task.inverse_dynamics(0.0, x, xd, xdd)[0]))
    True"""
    y = np.concatenate([x, xdot])
    n = task.n_indep
    inverse = task.inverse_unchecked
    g = inverse(t, y, _ZERO[n])[0]
    G = np.empty((len(g), n))
    for j, e in enumerate(_EYE[n]):
        G[:, j] = inverse(t, y, e)[0]
    G -= g[:, None]
    return G, g


def task_model(task, x, xdot, t=None):
    """``(M_x, h_x, A)`` of the ECS->task model at (x, xdot): ``M_x xdd + h_x = A^T u`` (A = dl/dx for the
    SRSPM). M_x and h_x are the columns and constant of the task-space generalised force returned by the
    inverse dynamics; ``A^T`` is the projection of the input matrix, ``S^T B``.

    Examples
    --------
    >>> import numpy as np
    >>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
    >>> M, h, A = task_model(ExtendedTask(), np.array([0, 0, 1.0, 0, 0, 0]), np.zeros(6))
    >>> M.shape, bool(np.all(np.linalg.eigvalsh(M) > 0)), A.shape
    ((6, 6), True, (6, 6))"""
    y = np.concatenate([x, xdot])
    n = task.n_indep
    _, h = task.inverse_unchecked(t, y, np.zeros(n))
    M = np.empty((n, n))
    eye = np.eye(n)
    for j in range(n):
        M[:, j] = task.inverse_unchecked(t, y, eye[j])[1] - h
    G, g = input_map(task, x, xdot, t)
    # A^T G = M  ->  A^T = M G^-1
    At = np.linalg.solve(G.T, M.T).T
    return 0.5 * (M + M.T), h, At.T
