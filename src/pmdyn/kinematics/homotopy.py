"""A small vectorised path tracker for square polynomial systems (homotopy continuation).

A homotopy ``H(z, t)``, ``z`` in ``C^N``, ``t`` real, deforms a start system ``H(z, t_start) = 0`` with known
solutions into a target system ``H(z, t_end) = 0``. Each start solution is followed along its *path*
``z(t)`` by a predictor-corrector:

* **predictor**: one classical Runge-Kutta (RK4) step of the Davidenko equation
  ``dz/dt = -H_z(z, t)^-1 H_t(z, t)``;
* **corrector**: at most ``max_corrector`` Newton iterations ``z <- z - H_z^-1 H`` at the new ``t``; the step is
  accepted when the last Newton update is below ``corrector_tol * max(1, |z|)`` (max-norm) and the Newton
  updates contract;
* **step control**: a rejected step halves ``h``; after an accepted step ``h`` grows by ``growth`` (up to
  ``h_max``). A path whose step falls below ``h_min`` stops with the status ``"failed"``; one whose ``|z|``
  exceeds ``max_norm`` stops as ``"diverged"``.

All paths advance together: one call of the homotopy evaluates every active path (arrays ``(n, N)``), and the
linear solves are batched ``numpy.linalg.solve`` calls on ``(n, N, N)`` stacks. Each path keeps its own ``t``
and step size, so an easy path is not slowed down by a hard one.

The homotopy is a callable ``homotopy(z, t) -> (H, H_z, H_t)`` with ``z`` of shape ``(n, N)`` (complex),
``t`` of shape ``(n,)`` (real) and results of shapes ``(n, N)``, ``(n, N, N)`` and ``(n, N)``.
:func:`straight_line` builds the classical ``(1 - t) F + t gamma G`` from two systems of that form.

Paths are tracked from ``t_start`` to ``t_end`` in either direction. Nothing here knows about kinematics:
endpoint classification (finite, singular, at infinity) belongs to the caller, which gets the endpoint, the
condition number of ``H_z`` there and the per-path statistics in a :class:`PathResult`.

Errors: bad input raises :class:`pmdyn.errors.KinematicsError`; a path that cannot be continued is *reported*
(status, ``t`` reached) rather than filled with NaNs, and :meth:`PathResult.require` raises
:class:`HomotopyError` naming the failed paths when the caller needs them all.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import KinematicsError

__all__ = ["HomotopyError", "PathResult", "track", "straight_line", "newton_polish", "STATUSES"]

STATUSES = ("converged", "failed", "diverged", "max_steps")
CONVERGED, FAILED, DIVERGED, MAX_STEPS = range(4)


class HomotopyError(KinematicsError):
    """Paths of a homotopy could not be tracked to the end; ``result`` is the :class:`PathResult`."""

    def __init__(self, message, *, result=None):
        super().__init__(message)
        self.result = result


@dataclass
class PathResult:
    """Endpoints and statistics of a batch of tracked paths (one entry per start point).

    Attributes
    ----------
    z : ndarray (n, N), complex
        Last point of each path: at ``t_end`` for converged paths, else where the path stopped.
    t : ndarray (n,)
        Value of ``t`` reached.
    status : ndarray (n,), int
        Index into :data:`STATUSES`: 0 converged, 1 failed (step below ``h_min``), 2 diverged
        (``|z| > max_norm``), 3 max_steps.
    steps, rejected, newton : ndarray (n,), int
        Accepted steps, rejected steps and corrector (Newton) iterations of each path.
    residual : ndarray (n,)
        ``max|H(z, t)|`` at the last point.
    cond : ndarray (n,)
        2-norm condition number of ``H_z`` at the last point (inf if singular).
    seconds : float
        Wall-clock time of the whole batch (s).
    """

    z: np.ndarray
    t: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    rejected: np.ndarray
    newton: np.ndarray
    residual: np.ndarray
    cond: np.ndarray
    seconds: float

    @property
    def converged(self):
        """Boolean mask of the paths that reached ``t_end``."""
        return self.status == CONVERGED

    def counts(self):
        """Number of paths per status, as a dict keyed by the names of :data:`STATUSES`."""
        return {name: int(np.sum(self.status == k)) for k, name in enumerate(STATUSES)}

    def summary(self):
        """One line: paths, statuses, steps (total, max per path), rejected steps, time."""
        c = ", ".join(f"{v} {k}" for k, v in self.counts().items() if v)
        return (f"{len(self.status)} paths ({c}); {int(self.steps.sum())} steps (max {int(self.steps.max(initial=0))} "
                f"per path), {int(self.rejected.sum())} rejected, {int(self.newton.sum())} Newton iterations; "
                f"{self.seconds:.3f} s")

    def require(self, mask=None):
        """Raise :class:`HomotopyError` if any path (of ``mask``, default all) did not converge."""
        bad = ~self.converged if mask is None else (~self.converged & mask)
        if bad.any():
            idx = np.flatnonzero(bad)
            lines = ", ".join(f"path {k}: {STATUSES[self.status[k]]} at t = {self.t[k]:.3g}" for k in idx[:5])
            more = f" and {idx.size - 5} more" if idx.size > 5 else ""
            raise HomotopyError(f"{idx.size} of {len(self.status)} homotopy paths did not reach the end ({lines}{more})",
                                result=self)
        return self


def _solve(J, r):
    """Batched solve J x = r for (n, N, N) and (n, N); rows with a singular J give non-finite x (no exception)."""
    try:
        return np.linalg.solve(J, r[..., None])[..., 0]
    except np.linalg.LinAlgError:          # at least one exactly singular matrix: solve one by one
        out = np.full(r.shape, np.nan + 0j, dtype=np.result_type(J, r))
        for k in range(len(r)):
            try:
                out[k] = np.linalg.solve(J[k], r[k])
            except np.linalg.LinAlgError:
                pass
        return out


def _norm(z):
    return np.max(np.abs(z), axis=-1)


def _cond(J):
    with np.errstate(all="ignore"):
        try:
            return np.linalg.cond(J)
        except np.linalg.LinAlgError:
            return np.array([np.linalg.cond(j) if np.isfinite(j).all() else np.inf for j in J])


def _check_starts(starts):
    try:
        Z = np.array(starts, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise KinematicsError(f"start points must be a complex array of shape (n, N), got {starts!r}") from exc
    if Z.ndim != 2 or Z.shape[0] < 1 or Z.shape[1] < 1:
        raise KinematicsError(f"start points must have shape (n, N) with n, N >= 1, got {Z.shape}")
    if not np.isfinite(Z).all():
        k = int(np.argmax(~np.isfinite(Z).all(axis=1)))
        raise KinematicsError(f"start point {k} is not finite: {Z[k]}")
    return Z


def track(homotopy, starts, *, t_start=1.0, t_end=0.0, h_init=0.02, h_max=0.1, h_min=1e-13, growth=2.0,
          corrector_tol=1e-9, max_corrector=3, max_steps=2000, max_norm=1e8):
    """Track the solution paths of ``homotopy`` from the start points at ``t_start`` to ``t_end``.

    Parameters
    ----------
    homotopy : callable
        ``homotopy(z, t) -> (H, H_z, H_t)`` for ``z`` (n, N) complex and ``t`` (n,) real, returning arrays
        (n, N), (n, N, N), (n, N) (see the module docstring).
    starts : array_like (n, N)
        Solutions of ``H(z, t_start) = 0``.
    t_start, t_end : float
        Ends of the real path parameter; either may be the larger.
    h_init, h_max, h_min : float
        Initial, largest and smallest step in ``|t|``, as fractions of ``|t_end - t_start|``.
    growth : float
        Factor of the step after an accepted step (> 1).
    corrector_tol : float
        Relative size (max-norm, relative to ``max(1, |z|)``) of the last Newton update that accepts a step.
    max_corrector : int
        Newton iterations per step at most.
    max_steps : int
        Accepted steps per path at most (status ``"max_steps"`` beyond).
    max_norm : float
        ``|z|`` (max-norm) beyond which a path is declared ``"diverged"``.

    Returns
    -------
    PathResult

    Raises
    ------
    KinematicsError
        For malformed start points or options. Paths that cannot be continued are reported in the result.
    """
    Z = _check_starts(starts)
    t_start, t_end = float(t_start), float(t_end)
    span = t_end - t_start
    if not (np.isfinite(span) and span != 0.0):
        raise KinematicsError(f"t_start and t_end must be finite and different, got {t_start}, {t_end}")
    if not (0 < h_min <= h_init <= h_max <= 1):
        raise KinematicsError(f"need 0 < h_min <= h_init <= h_max <= 1, got {h_min}, {h_init}, {h_max}")
    if not growth > 1 or int(max_corrector) < 1 or int(max_steps) < 1:
        raise KinematicsError(f"need growth > 1, max_corrector >= 1, max_steps >= 1, got {growth}, "
                              f"{max_corrector}, {max_steps}")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # non-finite steps are rejected below
        return _track(homotopy, Z, t_start, t_end, span, h_init, h_max, h_min, growth, corrector_tol,
                      int(max_corrector), int(max_steps), max_norm)


def _track(homotopy, Z, t_start, t_end, span, h_init, h_max, h_min, growth, corrector_tol, max_corrector,
           max_steps, max_norm):
    t0 = time.perf_counter()
    n, N = Z.shape
    # s in [0, 1] is the fraction of the way from t_start to t_end; t = t_start + s * span
    s = np.zeros(n)
    h = np.full(n, float(h_init))
    status = np.full(n, -1)
    steps = np.zeros(n, dtype=int)
    rejected = np.zeros(n, dtype=int)
    newton = np.zeros(n, dtype=int)

    def velocity(z, ss):
        _, Hz, Ht = homotopy(z, t_start + ss * span)
        return -_solve(Hz, Ht) * span          # dz/ds

    active = np.arange(n)
    while active.size:
        z, sa = Z[active], s[active]
        ha = np.minimum(h[active], 1.0 - sa)
        # RK4 predictor in s
        k1 = velocity(z, sa)
        k2 = velocity(z + 0.5 * ha[:, None] * k1, sa + 0.5 * ha)
        k3 = velocity(z + 0.5 * ha[:, None] * k2, sa + 0.5 * ha)
        s_new = sa + ha
        k4 = velocity(z + ha[:, None] * k3, s_new)
        zp = z + (ha[:, None] / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        # Newton corrector at s_new
        ok = np.isfinite(zp).all(axis=1)
        zc = np.where(ok[:, None], zp, z)
        last = np.full(active.size, np.inf)
        prev = np.full(active.size, np.inf)
        done = np.zeros(active.size, dtype=bool)
        tnew = t_start + s_new * span
        for it in range(max_corrector):
            todo = ok & ~done
            if not todo.any():
                break
            Hv, Hz, _ = homotopy(zc[todo], tnew[todo])
            dz = _solve(Hz, Hv)
            newton[active[todo]] += 1
            fin = np.isfinite(dz).all(axis=1)
            idx = np.flatnonzero(todo)
            ok[idx[~fin]] = False
            idx, dz = idx[fin], dz[fin]
            zc[idx] -= dz
            size = _norm(dz) / np.maximum(1.0, _norm(zc[idx]))
            contracting = (size <= 0.5 * prev[idx]) | (it == 0)
            ok[idx[~contracting]] = False
            prev[idx], last[idx] = size, size
            done[idx] = size <= corrector_tol
        accept = ok & done
        # bookkeeping
        g = active[accept]
        Z[g], s[g] = zc[accept], s_new[accept]
        steps[g] += 1
        h[g] = np.minimum(h[g] * growth, h_max)
        r = active[~accept]
        rejected[r] += 1
        h[r] *= 0.5
        status[g[s[g] >= 1.0]] = CONVERGED
        status[g[_norm(Z[g]) > max_norm]] = DIVERGED
        status[g[(status[g] < 0) & (steps[g] >= max_steps)]] = MAX_STEPS
        status[r[h[r] < h_min]] = FAILED
        active = active[status[active] < 0]
    t_reached = t_start + s * span
    Hv, Hz, _ = homotopy(Z, t_reached)
    return PathResult(z=Z, t=t_reached, status=status, steps=steps, rejected=rejected, newton=newton,
                      residual=_norm(Hv), cond=_cond(Hz), seconds=time.perf_counter() - t0)


def straight_line(target, start, gamma):
    """The homotopy ``H(z, t) = (1 - t) F(z) + t gamma G(z)`` (t = 1: start system G, t = 0: target F).

    ``target`` and ``start`` are callables ``f(z) -> (F, F_z)`` for ``z`` (n, N); ``gamma`` is a complex number
    (choose it at random: then, with probability one, no path meets a singularity for ``t`` in ``(0, 1]``).
    Equations that both systems share exactly (a linear chart, say) may simply appear in both.
    """
    gamma = complex(gamma)

    def H(z, t):
        F, Fz = target(z)
        G, Gz = start(z)
        a, b = (1.0 - t)[:, None], (t * gamma)[:, None]
        return a * F + b * G, a[..., None] * Fz + b[..., None] * Gz, gamma * G - F

    return H


def newton_polish(system, z, *, iterations=5, tol=1e-14):
    """A few Newton iterations on a square system ``system(z) -> (F, F_z)``, batched over the rows of ``z``.

    Stops a row when its update is below ``tol * max(1, |z|)``; rows whose iteration produces non-finite values
    keep their last finite value. Returns ``(z, max|F|, cond F_z)`` at the final points.
    """
    Z = np.array(z, dtype=complex)
    live = np.ones(len(Z), dtype=bool)
    for _ in range(int(iterations)):
        if not live.any():
            break
        F, Fz = system(Z[live])
        dz = _solve(Fz, F)
        fin = np.isfinite(dz).all(axis=1)
        idx = np.flatnonzero(live)
        live[idx[~fin]] = False
        idx, dz = idx[fin], dz[fin]
        Z[idx] -= dz
        live[idx[_norm(dz) <= tol * np.maximum(1.0, _norm(Z[idx]))]] = False
    F, Fz = system(Z)
    return Z, _norm(F), _cond(Fz)
