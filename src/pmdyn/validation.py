"""The argument checks of pmdyn's public entries (simulate, the formulations, kinematics, control, the CLI).

Each function checks one argument once, at the entry, and returns it in the form the numerics use (a float
array of the right shape, a float, an int), or raises :class:`~pmdyn.errors.InputError` with a message that
names the argument in the caller's terms (``xdot0[2] must be finite, got nan``). Nothing here runs inside an
integration loop. This module sits beside :mod:`pmdyn.errors` and imports nothing else from pmdyn.
"""

from __future__ import annotations

import math
import numbers
import sys

import numpy as np

from .errors import InputError, PoseError

EPS = sys.float_info.epsilon
#: Tolerances must leave room above the rounding of one step: 100 eps relative (scipy's DOP853 floor too).
TOLERANCE_FLOOR = 100.0 * EPS

__all__ = ["pose", "task", "vector", "number", "count", "choice", "tolerances", "finite", "flag", "EPS", "TOLERANCE_FLOOR"]


def _fmt(value):
    text = np.array2string(np.asarray(value), precision=6, threshold=12).replace("\n", "") \
        if isinstance(value, np.ndarray) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def vector(value, name, size, *, labels=None, error=InputError):
    """``value`` as a new float array of shape ``(size,)`` with finite entries.

    ``labels`` (optional, ``size`` names) describe the entries in the message of a wrong size."""
    if value is None:
        raise _make(error, f"{name} is required: {size} numbers{_labels(labels)}", name)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _make(error, f"{name} must be {size} real numbers{_labels(labels)}, got {_fmt(value)} ({exc})",
                    name) from None
    if arr.shape != (size,):
        what = _labels(labels)
        got = "a single number" if arr.ndim == 0 else f"shape {arr.shape}"
        raise _make(error, f"{name} must be {size} numbers{what}, got {got}", name)
    if np.isfinite(arr).all():
        return arr
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        label = f" ({labels[i]})" if labels else ""
        raise _make(error, f"{name}[{i}]{label} must be finite, got {float(arr[i])!r}", f"{name}[{i}]")
    return arr


POSE_LABELS = ("x", "y", "z", "c1", "c2", "c3")
#: the entries of a pose (order 0), of its rate (1) and of its acceleration (2)
_POSE_LABELS = (POSE_LABELS, tuple(f"d{v}/dt" for v in POSE_LABELS), tuple(f"d2{v}/dt2" for v in POSE_LABELS))


def pose(value, name, order=0):
    """A platform pose (``order`` 0: x, y, z in m and the Cayley parameters c1, c2, c3), its rate (1) or
    acceleration (2) as a float array of shape (6,); raises :class:`~pmdyn.errors.PoseError`."""
    return vector(value, name, 6, labels=_POSE_LABELS[order], error=PoseError)


def task(value, name, labels, order=0):
    """Task coordinates (``order`` 0, named ``labels``), their rates (1) or accelerations (2) as a float array of
    shape ``(len(labels),)``; a platform pose (labels x, y, z, c1, c2, c3) is checked by :func:`pose`. Raises
    :class:`~pmdyn.errors.PoseError`.

    Examples
    --------
    >>> task([1, 2], "x0", ("s", "phi")).tolist()
    [1.0, 2.0]
    """
    labels = tuple(labels)
    if labels == POSE_LABELS:
        return pose(value, name, order)
    named = labels if order == 0 else tuple(f"d{v}/dt" if order == 1 else f"d2{v}/dt2" for v in labels)
    return vector(value, name, len(labels), labels=named, error=PoseError)


def _labels(labels):
    return f" ({', '.join(labels)})" if labels else ""


def _make(error, message, argument):
    return error(message, argument=argument) if issubclass(error, InputError) else error(message)


def number(value, name, *, low=None, high=None, low_open=False, unit=""):
    """``value`` as a finite float within ``[low, high]`` (``low_open``: strictly above ``low``)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise InputError(f"{name} must be a real number{unit and ' (' + unit + ')'}, got {_fmt(value)}",
                         argument=name)
    v = float(value)
    unit_text = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v!r}", argument=name)
    if low is not None and (v <= low if low_open else v < low):
        rel = ">" if low_open else ">="
        raise InputError(f"{name} must be {rel} {low:g}{unit_text}, got {v!r}", argument=name)
    if high is not None and v > high:
        raise InputError(f"{name} must be <= {high:g}{unit_text}, got {v!r}", argument=name)
    return v


def count(value, name, minimum=1, maximum=None):
    """``value`` as an int in ``[minimum, maximum]``; floats are accepted only when whole (``2.0``, not ``2.7``)."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be a whole number >= {minimum}, got {value!r}", argument=name)
    if isinstance(value, (numbers.Integral, np.integer)):
        n = int(value)
    elif isinstance(value, (numbers.Real, np.floating)) and math.isfinite(value) and float(value).is_integer():
        n = int(value)
    else:
        raise InputError(f"{name} must be a whole number >= {minimum}, got {_fmt(value)}", argument=name)
    if n < minimum:
        raise InputError(f"{name} must be a whole number >= {minimum}, got {n}", argument=name)
    if maximum is not None and n > maximum:
        raise InputError(f"{name} must be at most {maximum}, got {n}", argument=name)
    return n


def choice(value, name, options):
    """``value`` if it is one of ``options``."""
    try:
        ok = value in options
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"unknown {name} {value!r}; choose one of {sorted(options)}", argument=name)
    return value


def flag(value, name):
    """``value`` as a bool (True/False, or 0/1)."""
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, (numbers.Integral, np.integer)) and value in (0, 1)):
        return bool(value)
    raise InputError(f"{name} must be True or False, got {_fmt(value)}", argument=name)


def tolerances(rtol, atol, scale=1.0):
    """(rtol, atol) as floats: finite, >= 0, not both zero, and not both below what double precision can
    give for a state of magnitude ``scale`` (``max |y|``): a tolerance under ``100 eps`` relative makes an
    adaptive method shrink its steps into rounding noise and grind without progress."""
    rtol = number(rtol, "rtol", low=0.0)
    atol = number(atol, "atol", low=0.0)
    if rtol == 0.0 and atol == 0.0:
        raise InputError("rtol and atol must not both be zero", argument="rtol")
    scale = float(scale) if math.isfinite(scale) else 0.0
    if rtol < TOLERANCE_FLOOR and atol < TOLERANCE_FLOOR * scale:
        raise InputError(
            f"rtol = {rtol:.3g} and atol = {atol:.3g} ask for more than double precision can give: with the state "
            f"of magnitude {scale:.3g}, use rtol >= {TOLERANCE_FLOOR:.2g} (100 eps) or atol >= "
            f"{TOLERANCE_FLOOR * scale:.2g}", argument="rtol")
    return rtol, atol


def finite(result, name, t=None):
    """``result`` if every entry is finite; otherwise raise (so that NaN never leaves a public function).
    ``t`` (s, optional) is the time the result belongs to, for the message."""
    arr = np.asarray(result)
    if arr.dtype.kind in "fc" and not np.isfinite(arr).all():
        where = f" at t = {t:.6g} s" if t is not None else ""
        i = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise InputError(f"{name} is not finite{where}: entry {i} is {arr.ravel()[i]!r} (the inputs are outside "
                         "the range where the model is defined in double precision)", argument=name)
    return result
