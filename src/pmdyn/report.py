"""Numbers for the book's text and tables, printed so that they are the same on every machine.

The chapters' stored outputs are compared on re-execution (nbval), on any CPU. A quantity at round-off level (a
constraint residual, the difference between two exact paths, a component that is zero by symmetry) depends on the
CPU's SIMD width, the BLAS kernel and the libm, so it is never printed as digits: it is printed as a *verdict*
against a stated tolerance, "< 1e-12 ✓". Physical results are printed with the digits their accuracy supports, and a
zero never prints with a sign ("-0.000").

* :func:`below`   -- "< tol ✓" when every ``|value| < tol``, else the value, "≥ tol ✗" (a failed check shows digits)
* :func:`fixed`   -- fixed-point text without a signed zero, for scalars and vectors
* :func:`sig`     -- ``digits`` significant digits in e-notation, without a signed zero
* :func:`level`   -- a magnitude with ``digits`` significant digits, or "< floor ✓" when it is at round-off level
* :func:`passes`  -- the boolean behind :func:`below`
* :func:`setting` -- a value the code chose (an end time, a step, a gain) as it was typed, for the prose

Examples
--------
>>> below(3.4e-16, 1e-12)
'< 1e-12 ✓'
>>> below([2e-15, 4e-9], 1e-12)
'4e-9 ≥ 1e-12 ✗'
>>> fixed([-1e-17, 1.0, 2e-18], 3)
'(0.000, 1.000, 0.000)'
>>> sig(-4.7312e-9)
'-4.7e-09'
>>> [level(d, 1e-12) for d in (4.7e-9, 5.9e-14)]
['4.7e-09', '< 1e-12 ✓']
>>> setting(0.47000000000000003), setting(0.5 / 100), setting(400.0)
('0.47', '0.005', '400')
"""

from __future__ import annotations

import math

import numpy as np

PASS = "✓"
FAIL = "✗"


def _e(x: float) -> str:
    """One significant digit, exponent without padding: 3.4e-16 -> "3e-16", 5e-7 -> "5e-7", 0.01 -> "1e-2"."""
    if not math.isfinite(x):
        return str(x)
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _tol_text(tol: float) -> str:
    """1e-12 -> "1e-12", 5e-7 -> "5e-7", 2.5e-3 -> "0.0025": short and exact for the tolerances people write."""
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"a tolerance must be positive and finite, got {tol!r}")
    text = _e(tol)
    return text if float(text) == tol else f"{tol:.3g}"


def passes(value, tol: float) -> bool:
    """True when every entry of ``value`` is finite and ``|value| < tol``."""
    a = np.abs(np.asarray(value, dtype=float))
    return bool(np.all(np.isfinite(a)) and np.all(a < tol))


def below(value, tol: float, unit: str = "") -> str:
    """A round-off-level quantity as a verdict: ``"< 1e-12 m ✓"``, or its largest magnitude and ``"✗"``.

    The passing text carries only the tolerance, so it is the same on every machine; a failing one shows the
    offending magnitude (it is a failure, which nbval and the reader must see).
    """
    unit = f" {unit}" if unit else ""
    if passes(value, tol):
        return f"< {_tol_text(tol)}{unit} {PASS}"
    a = np.abs(np.asarray(value, dtype=float)).ravel()
    worst = float("nan") if np.isnan(a).any() else float(a.max())
    return f"{_e(worst)}{unit} ≥ {_tol_text(tol)}{unit} {FAIL}"


def _unsigned_zero(text: str) -> str:
    """"-0.000" -> "0.000", "-0.0e+00" -> "0.0e+00": a rounded zero has no sign."""
    if text.startswith("-") and not any(ch in "123456789" for ch in text.split("e")[0]):
        return text[1:]
    return text


def fixed(value, decimals: int = 3) -> str:
    """Fixed-point text with ``decimals`` places; a vector prints as ``(a, b, c)``; never ``-0.000``."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return _unsigned_zero(f"{float(a):.{decimals}f}")
    return "(" + ", ".join(_unsigned_zero(f"{float(x):.{decimals}f}") for x in a.ravel()) + ")"


def sig(value, digits: int = 2) -> str:
    """``digits`` significant digits in e-notation (``-4.7e-09``); a vector prints as ``(a, b, c)``."""
    a = np.asarray(value, dtype=float)
    if digits < 1:
        raise ValueError(f"digits must be >= 1, got {digits}")
    if a.ndim == 0:
        return _unsigned_zero(f"{float(a):.{digits - 1}e}")
    return "(" + ", ".join(_unsigned_zero(f"{float(x):.{digits - 1}e}") for x in a.ravel()) + ")"


def setting(value, decimals: int = 9) -> str:
    """A chosen input (an end time, a sampling step, a gain) as short text: rounded to ``decimals`` places, no trailing
    zeros, so that a step computed as ``t[1] - t[0]`` prints as it was typed (0.01, not 0.010000000000000009).

    For inputs only: a computed result is printed with :func:`fixed`, :func:`sig` or :func:`level`.
    """
    x = round(float(value), decimals)
    if not math.isfinite(x):
        raise ValueError(f"a setting is finite, got {value!r}")
    return _unsigned_zero(f"{x:.{decimals}f}".rstrip("0").rstrip("."))


def level(value, floor: float, digits: int = 2) -> str:
    """``sig(|value|)`` for a magnitude above ``floor``, ``below(value, floor)`` for one at round-off level.

    Choose ``floor`` orders of magnitude away from the values, so no machine's round-off moves one across it.
    """
    magnitude = float(np.max(np.abs(np.asarray(value, dtype=float))))
    return below(magnitude, floor) if passes(magnitude, floor) else sig(magnitude, digits)
