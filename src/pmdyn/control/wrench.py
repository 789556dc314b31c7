"""The thesis's dynamic wrench-transformation matrix H and the conditioning of the extended-space maps (§8.2).

The thesis maps the extended-space generalised forces to task and actuator space by ``tau_x = J_{q_e x}^T tau_e``
and ``tau_theta = J_{q_e theta}^T tau_e`` and proposes ``H = (J_{q_e x}^# J_{q_e theta})^T`` with a pseudoinverse,
so that the actuator forces are ``T = H F`` for a task wrench F. Here

* ``J_{q_e x} = S_x`` (24 x 6), the velocity basis of the ECS->task map (``q_e' = S_x x'``), and
* ``J_{q_e theta} = S_theta`` (24 x 6), that of the ECS->actuator map (``q_e' = S_theta theta'``),

both from the generated constraint Jacobian ``J = d eta / d q_e`` by the package's block projection
(:class:`~pmdyn.formulations.constrained.Projection`). Since ``q_e(theta) = q_e(x(theta))``,
``S_theta = S_x dx/dtheta``, and ``S_x`` has full column rank (it contains the identity on the pose rows), so
``S_x^#`` is a left inverse and ``H = (dx/dtheta)^T = (dl/dx)^-T`` wherever both sides exist: nothing is lost in
a null space. :func:`wrench_matrices` returns both forms; :func:`conditioning` the condition numbers of
``J_{eta q}`` (the task map's 18 x 18 block-diagonal Jacobian on the passive leg coordinates), ``J_{eta q_x}``
(the actuator map's 18 x 18 Jacobian on the pose and the passive angles) and ``dl/dx``.

Example
-------
>>> import numpy as np
>>> from pmdyn.control.wrench import wrench_matrices
>>> from pmdyn.mechanisms.srspm.specification import ExtendedTask
>>> H, Hl = wrench_matrices(ExtendedTask(), np.array([0.1, 0.0, 1.1, 0.0, 0.05, 0.0]))
>>> bool(np.abs(H - Hl).max() < 1e-10 * np.abs(Hl).max())
True
"""

from __future__ import annotations

import numpy as np

from ..errors import SingularityError
from ..formulations.constrained import Projection
from ..numerics import COND_LIMIT

__all__ = ["jacobians", "wrench_matrices", "conditioning"]


def _projection(task, indep):
    b = task.model.constraint_kernel.block("J")
    return Projection(task.model.n, indep, b.rows, b.cols, task.model.k)


def jacobians(task, x):
    """At the pose x: ``(S_x, S_theta, J_eta_q, J_eta_qx, J)``: the two velocity bases (n_e x 6), the
    dependent-coordinate blocks of the task and actuator maps, and the constraint Jacobian (k x n_e).
    ``S_theta`` is None where ``J_eta_qx`` is numerically singular."""
    x = task.check_task(x, "x")
    task.kinematics(x, np.zeros(len(x)))            # raises the worded KinematicsError outside the IK's domain
    q = np.asarray(task.configuration(x), float)
    _, J = task.model.constraints(q, task.p)
    px = _projection(task, task.task_index)
    pt = _projection(task, task.actuated_index)
    Sx = np.zeros((task.model.n, len(px.indep)))
    Sx[px.indep, np.arange(len(px.indep))] = 1.0
    Sx[px.dep] = -np.linalg.solve(J[:, px.dep], J[:, px.indep])
    Jq, Jqx = J[:, px.dep], J[:, pt.dep]
    try:
        St = np.zeros_like(Sx)
        St[pt.indep, np.arange(len(pt.indep))] = 1.0
        St[pt.dep] = -np.linalg.solve(Jqx, J[:, pt.indep])
        if not np.isfinite(St).all():
            St = None
    except np.linalg.LinAlgError:
        St = None
    return Sx, St, Jq, Jqx, J


def wrench_matrices(task, x):
    """``(H, H_l)`` at the pose x: the thesis's ``H = (S_x^# S_theta)^T`` (numpy's SVD pseudoinverse) and
    ``H_l = (dl/dx)^-T`` from the generated actuator kinematics. H is None where ``S_theta`` does not exist."""
    x = task.check_task(x, "x")
    Sx, St, _, _, _ = jacobians(task, x)
    Jl = task.kinematics(x, np.zeros(len(x)))[3]
    cond = np.linalg.cond(Jl)
    if not cond < COND_LIMIT:
        raise SingularityError(f"wrench matrices: dl/dx is singular at x = {np.array2string(x, precision=5)} "
                               f"(condition number {cond:.3g})", matrix="dl/dx", cond=cond)
    Hl = np.linalg.inv(Jl).T
    H = None if St is None else (np.linalg.pinv(Sx) @ St).T
    return H, Hl


def conditioning(task, poses):
    """2-norm condition numbers at each pose (K, 6): a dict of (K,) arrays ``J_eta_q``, ``J_eta_qx``, ``dl_dx``
    (``inf`` where singular or where the pose is outside the closed-form IK's domain) and ``ok`` (bool)."""
    poses = np.atleast_2d(np.asarray(poses, float))
    out = {k: np.full(len(poses), np.inf) for k in ("J_eta_q", "J_eta_qx", "dl_dx")}
    out["ok"] = np.zeros(len(poses), bool)
    for i, x in enumerate(poses):
        try:
            _, _, Jq, Jqx, _ = jacobians(task, x)
            Jl = task.kinematics(x, np.zeros(len(x)))[3]
        except Exception:          # outside the IK's domain (a leg too short, the gimbal angle): left at inf
            continue
        out["J_eta_q"][i] = np.linalg.cond(Jq)
        out["J_eta_qx"][i] = np.linalg.cond(Jqx)
        out["dl_dx"][i] = np.linalg.cond(Jl)
        out["ok"][i] = True
    return out
