"""Experiments for identification: an exciting trajectory, a sampled closed loop on any plant, what a user
measures, and the derivatives a fit needs.

* :func:`fourier` -- a task-space trajectory of a few harmonics about a centre, started and ended at rest by a
  smooth ramp; :func:`design` picks its coefficients to minimise the condition number of the stacked base
  regressor within the workspace and the input limits (a few Nelder-Mead iterations).
* :func:`closed_loop` -- a controller of pmdyn's (e.g. :class:`~pmdyn.control.tracking.ComputedTorque`) driving
  any plant that can hold inputs for one period (``plant.step(u, dt) -> (x, xdot)``, e.g. a peer engine's).
* :func:`measure` -- noise and quantisation on the recorded poses, noise on the inputs.
* :func:`derivatives` -- rates and accelerations from the measured poses (zero-phase low-pass filter, then
  central differences), the inputs through the same filter, row k's input taken as acting over
  [t_k, t_k+1) (as ``pmdyn track`` records it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.tracking import task_trajectory
from ..errors import KinematicsError, ParameterError, SingularityError

__all__ = ["fourier", "design", "Run", "closed_loop", "measure", "derivatives", "position_error"]


def _ramp(t, T):
    """The quintic smoothstep on [0, T] and its two derivatives (0 to 1 at rest at both ends)."""
    s = np.clip(t / T, 0.0, 1.0)
    inside = (t > 0) & (t < T)
    w = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    wd = np.where(inside, (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T, 0.0)
    wdd = np.where(inside, (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2, 0.0)
    return w, wd, wdd


def fourier(centre, coefficients, period, duration=None, ramp=0.5, name="fourier"):
    """x(t) = centre + w(t) sum_k (a_k sin(k w0 t) + b_k (cos(k w0 t) - 1)), w0 = 2 pi / period, with w(t) the
    ramp from rest over ``ramp`` s at the start and back to rest over the last ``ramp`` s of ``duration``
    (default two periods). ``coefficients`` (task, harmonics, 2): the a_k, b_k of each task coordinate (its unit).

    Examples
    --------
    >>> ref = fourier([0.0, 1.0], np.ones((2, 1, 2)) * 0.1, period=2.0)
    >>> x, xd, xdd = ref(0.0)
    >>> x.tolist(), xd.tolist()
    ([0.0, 1.0], [0.0, 0.0])
    """
    centre = np.asarray(centre, dtype=float)
    C = np.asarray(coefficients, dtype=float)
    if C.ndim != 3 or C.shape[0] != centre.size or C.shape[2] != 2:
        raise ParameterError(f"coefficients must have shape (task {centre.size}, harmonics, 2), got {C.shape}")
    period = float(period)
    duration = 2 * period if duration is None else float(duration)
    if not (period > 0 and duration > 2 * ramp > 0):
        raise ParameterError(f"need period > 0 and duration > 2 ramp > 0, got {period}, {duration}, {ramp}")
    k = np.arange(1, C.shape[1] + 1)
    w0 = 2 * math.pi / period

    def position(t):
        s, c = np.sin(k * w0 * t), np.cos(k * w0 * t)
        f = C[:, :, 0] @ s + C[:, :, 1] @ (c - 1)
        fd = C[:, :, 0] @ (k * w0 * c) - C[:, :, 1] @ (k * w0 * s)
        fdd = -C[:, :, 0] @ ((k * w0) ** 2 * s) - C[:, :, 1] @ ((k * w0) ** 2 * c)
        a, ad, add = _ramp(np.array(t), ramp)
        b, bd, bdd = _ramp(np.array(duration - t), ramp)
        w, wd, wdd = a * b, ad * b - a * bd, add * b - 2 * ad * bd + a * bdd
        return centre + w * f, wd * f + w * fd, wdd * f + 2 * wd * fd + w * fdd

    return task_trajectory(name, duration, position)


def _cost(reg, base, ref, times, limit, nominal):
    try:
        X, Xd, Xdd = ref.samples(times)
        Y = reg.stack(X, Xd, Xdd)
    except (KinematicsError, SingularityError, ParameterError):
        return 1e12
    u = Y @ nominal
    over = np.abs(u).max() / limit if limit is not None else 0.0
    W = base.columns(Y).reshape(-1, base.rank)
    norms = np.linalg.norm(W, axis=0)
    if not (norms > 0).all():
        return 1e12
    c = float(np.linalg.cond(W / norms))
    return c * (1.0 + 100.0 * max(0.0, over - 1.0) ** 2)


def design(reg, base, centre, scale, harmonics=2, period=4.0, limit=None, samples=60, iterations=150, seed=0):
    """The coefficients (:func:`fourier`) of an exciting trajectory: random ones of size ``scale`` (each task
    coordinate's, its unit), then Nelder-Mead on the condition number of the stacked base regressor (columns
    scaled to unit norm) at ``samples`` times over one period, with a penalty on inputs of the model's own
    parameters beyond ``limit``; poses outside the workspace are refused. Returns (coefficients, condition
    number of the start, condition number found)."""
    import scipy.optimize
    centre, scale = np.asarray(centre, float), np.asarray(scale, float)
    rng = np.random.default_rng(seed)
    shape = (centre.size, harmonics, 2)
    times = np.linspace(0.0, period, samples, endpoint=False) + period * 0.5 / samples
    nominal = reg.pi

    def unpack(z):
        return (z.reshape(shape) * scale[:, None, None]) / harmonics

    def cost(z):
        ref = fourier(centre, unpack(z), period, duration=3 * period)
        return _cost(reg, base, ref, times + period, limit, nominal)

    for _ in range(20):
        z0 = rng.uniform(-1, 1, int(np.prod(shape)))
        c0 = cost(z0)
        if c0 < 1e12:
            break
    else:
        raise ParameterError("no random start of the exciting trajectory stays in the workspace")
    res = scipy.optimize.minimize(cost, z0, method="Nelder-Mead",
                                  options={"maxfev": iterations, "xatol": 1e-3, "fatol": 1e-3})
    z = res.x if res.fun < c0 else z0
    return unpack(z), float(c0), float(min(res.fun, c0))


@dataclass
class Run:
    """A sampled run: times ``t`` (K,), poses ``X`` and rates ``Xd`` (K, task) at the start of each period, and
    the inputs ``U`` (K, inputs) held over [t_k, t_k+1)."""

    t: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    U: np.ndarray


def closed_loop(controller, plant, rate, t_end, force_limit=None) -> Run:
    """``controller`` (anything with ``forces_unchecked(t, x, xdot)``) on ``plant`` (``plant.state()`` and
    ``plant.step(u, dt)``, both returning (x, xdot)) at ``rate`` Hz for ``t_end`` s; the controller sees the
    plant's state exactly; its inputs are clipped to +-``force_limit``."""
    dt = 1.0 / float(rate)
    steps = max(1, int(math.floor(t_end * rate + 1e-9)))
    x, xd = plant.state()
    T = np.arange(steps) * dt
    X, Xd, U = np.empty((steps, x.size)), np.empty((steps, x.size)), None
    for k, t in enumerate(T):
        X[k], Xd[k] = x, xd
        u = np.asarray(controller.forces_unchecked(t, x, xd), dtype=float)
        if force_limit is not None:
            u = np.clip(u, -force_limit, force_limit)
        if U is None:
            U = np.empty((steps, u.size))
        U[k] = u
        x, xd = plant.step(u, dt)
    return Run(T, X, Xd, U)


def position_error(X, Xref, index):
    """The position error norm (m) over the task coordinates ``index`` (the lengths), per row."""
    return np.linalg.norm(np.asarray(Xref)[:, index] - np.asarray(X)[:, index], axis=1)


def measure(run: Run, pose_noise, pose_step, force_noise, seed=0) -> Run:
    """What is recorded of a run: each pose coordinate with Gaussian noise of ``pose_noise`` (per coordinate,
    its unit) rounded to multiples of ``pose_step`` (an encoder's or a tracker's resolution), and each input
    with Gaussian noise of ``force_noise`` (the input unit); the rates are not measured (NaN)."""
    rng = np.random.default_rng(seed)
    pose_noise = np.broadcast_to(np.asarray(pose_noise, float), run.X.shape[1:])
    pose_step = np.broadcast_to(np.asarray(pose_step, float), run.X.shape[1:])
    X = run.X + rng.normal(size=run.X.shape) * pose_noise
    X = np.where(pose_step > 0, np.round(X / np.where(pose_step > 0, pose_step, 1.0)) * pose_step, X)
    U = run.U + rng.normal(size=run.U.shape) * float(force_noise)
    return Run(run.t.copy(), X, np.full_like(run.X, np.nan), U)


def derivatives(t, X, U, cutoff, trim=None):
    """(t, X, Xd, Xdd, tau) for a fit: X filtered by a zero-phase 4th-order Butterworth low-pass at ``cutoff``
    (Hz), then differentiated twice by central differences; the inputs, taken as held over [t_k, t_k+1), at
    t_k as the mean of the two periods that meet there, through the same filter (so that both sides of
    tau = Y pi see it alike); ``trim`` samples (default one filter time constant's worth, at least 10) dropped
    at both ends, where the filter and the differences are one-sided."""
    import scipy.signal
    t, X, U = (np.asarray(a, dtype=float) for a in (t, X, U))
    dt = float(np.mean(np.diff(t)))
    nyquist = 0.5 / dt
    if not 0 < cutoff < nyquist:
        raise ParameterError(f"the filter cutoff must be in (0, {nyquist:.6g}) Hz (the Nyquist frequency of the "
                             f"sampling), got {cutoff!r}")
    b, a = scipy.signal.butter(4, cutoff / nyquist)
    Xf = scipy.signal.filtfilt(b, a, X, axis=0)
    Xd = np.gradient(Xf, dt, axis=0)
    Xdd = np.gradient(Xd, dt, axis=0)
    tau = U.copy()
    tau[1:] = 0.5 * (U[1:] + U[:-1])
    tau = scipy.signal.filtfilt(b, a, tau, axis=0)
    trim = max(10, int(round(1.0 / (cutoff * dt)))) if trim is None else int(trim)
    keep = slice(trim, len(t) - trim)
    return t[keep], Xf[keep], Xd[keep], Xdd[keep], tau[keep]
