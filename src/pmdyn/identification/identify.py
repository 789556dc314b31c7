"""From recorded runs to an identified parameter set: :func:`identify` (what ``pmdyn identify`` runs)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..formulations.registry import specification
from .base import Base, base_parameters
from .estimate import Fit, consistent, least_squares, parameter_set, representable
from .experiment import derivatives
from .regressor import ActuatorRegressor

__all__ = ["Identified", "identify", "check_run", "DEFAULT_CUTOFF", "MIN_SAMPLES"]

#: the default cutoff of the low-pass filter (Hz), below a fifth of the Nyquist frequency in any case
DEFAULT_CUTOFF = 10.0
#: the fewest samples a run must have
MIN_SAMPLES = 50
#: the relative spread of the sampling intervals a run may have
SAMPLING_RTOL = 1e-3


@dataclass
class Identified:
    """An identification: the regressor ``reg``, the ``base`` parameters, the weighted least-squares ``fit`` of
    them, the physically consistent standard parameters ``pi`` and the model's parameter set ``params`` written
    from them, with the ``rows`` (samples) used."""

    reg: ActuatorRegressor
    base: Base
    fit: Fit
    pi: np.ndarray
    params: object
    rows: int

    def report(self):
        """The base parameters with their standard deviations, one line each, and the residual."""
        lines = [f"{'base parameter':<58} {'estimate':>13} {'std. dev.':>11}"]
        for text, b, s in zip(self.base.expressions(4), self.fit.beta, self.fit.std):
            lines.append(f"{text[:58]:<58} {b:13.6g} {s:11.3g}")
        unit = self.reg.spec.input_unit
        lines.append(f"{self.rows} samples; residual RMS per input ({unit}): "
                     + " ".join(f"{r:.3g}" for r in self.fit.rms)
                     + f"; condition number of the weighted regressor {self.fit.cond:.3g}")
        return "\n".join(lines)


def check_run(t, X, U, name="run", min_samples=MIN_SAMPLES):
    """Refuse a run that cannot be used, naming why: too short, not finite, or not sampled uniformly."""
    t, X, U = (np.asarray(a, dtype=float) for a in (t, X, U))
    if len(t) < min_samples:
        raise ParameterError(f"{name}: too short: {len(t)} samples (at least {min_samples} needed)")
    for what, a in (("t", t), ("the poses", X), ("the inputs", U)):
        bad = ~np.isfinite(a)
        if bad.any():
            row = int(np.argmax(bad.reshape(len(a), -1).any(axis=1)))
            raise ParameterError(f"{name}: {what} are not finite (row {row + 1} holds NaN or inf)")
    dt = np.diff(t)
    if not (dt > 0).all():
        k = int(np.argmax(~(dt > 0)))
        raise ParameterError(f"{name}: the times do not increase (rows {k + 1} and {k + 2}: t = {t[k]:.6g}, "
                             f"{t[k + 1]:.6g} s)")
    mean = float(np.mean(dt))
    spread = float(np.max(np.abs(dt - mean)))
    if spread > SAMPLING_RTOL * mean:
        raise ParameterError(f"{name}: inconsistent sampling: intervals from {dt.min():.6g} to {dt.max():.6g} s "
                             f"(mean {mean:.6g} s); resample the run to a uniform rate first")
    return t, X, U


def identify(model, runs, prior=None, cutoff=None, every=5, prior_weight=1e-6, samples=None, reg=None):
    """Identify a model's inertial parameters from recorded runs.

    Parameters
    ----------
    model : name or Specification
    runs : sequence of (t, X, U): times (K,), measured task coordinates (K, task), inputs held over
        [t_k, t_k+1) (K, inputs); each checked by :func:`check_run`
    prior : the parameter set whose geometry and gravity are known and whose inertial parameters the estimate
        stays closest to where the data do not decide (default the model's default set)
    cutoff : the low-pass cutoff (Hz) of :func:`~pmdyn.identification.experiment.derivatives`; default
        :data:`DEFAULT_CUTOFF`, or a fifth of the Nyquist frequency if lower
    every : use every ``every``-th filtered sample (the filter has removed what lies between)
    prior_weight : the weight of the prior in the consistent estimate
    (:func:`~pmdyn.identification.estimate.consistent`)
    samples : random states for the base parameters (:func:`~pmdyn.identification.base.base_parameters`)

    Returns an :class:`Identified`. Raises ParameterError for unusable data (too short, NaN, inconsistent
    sampling, too few samples for the base parameters, not exciting).
    """
    spec = specification(model)
    prior = spec.check_parameters(prior)
    reg = ActuatorRegressor(spec, prior) if reg is None else reg
    base = base_parameters(reg, samples)
    Ys, taus = [], []
    for i, run in enumerate(runs):
        t, X, U = check_run(*run, name=f"run {i + 1}")
        if X.shape[1] != len(spec.task) or U.shape[1] != reg.n_actuated:
            raise ParameterError(f"run {i + 1}: {X.shape[1]} task coordinates and {U.shape[1]} inputs, model "
                                 f"{spec.name!r} has {len(spec.task)} and {reg.n_actuated}")
        nyquist = 0.5 / float(np.mean(np.diff(t)))
        fc = min(DEFAULT_CUTOFF, 0.2 * nyquist) if cutoff is None else float(cutoff)
        _, Xf, Xd, Xdd, tau = derivatives(t, X, U, fc)
        if len(Xf) < 2:
            raise ParameterError(f"run {i + 1}: too short for the filter at {fc:.3g} Hz ({len(t)} samples)")
        keep = slice(0, len(Xf), max(1, int(every)))
        Ys.append(reg.stack(Xf[keep], Xd[keep], Xdd[keep]))
        taus.append(tau[keep])
    if not Ys:
        raise ParameterError("no runs to identify from")
    Y, tau = np.concatenate(Ys), np.concatenate(taus)
    fit = least_squares(base.columns(Y), tau)
    # free: what the parameter set can represent, and what has no effect at all (a planar body's inertia about
    # the axes it never turns about: held at the prior, it could make the pseudo-inertia indefinite)
    free = representable(reg.groups) | np.isin(reg.names, base.unused)
    pi = consistent(Y, tau, fit.sigma, reg.pi, base, reg.groups, structure=free, prior_weight=prior_weight)
    params = parameter_set(spec, prior, pi, reg.groups)
    return Identified(reg, base, fit, pi, params, len(tau))
