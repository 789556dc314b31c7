"""Where a model's references go, and in which units its coordinates are: derived from its specification.

* :func:`units` -- the unit of every task and actuated coordinate (``"m"``, ``"rad"``, or ``"1"`` for a
  dimensionless one such as a Cayley parameter), as the specification declares them (``spec.units``) or as
  its description implies: a coordinate that a body rotation holds through a sine or cosine is an angle, one
  that a rotation holds otherwise is dimensionless, any other a length.
* :func:`workspace` -- the box ``(centre, half)`` of task coordinates that the named references of
  :func:`pmdyn.control.study.reference` fill: declared by the specification (``spec.workspace``), else centred
  at its home pose (``spec.home``, else zeros) with half-widths half the reach of the inverse kinematics along
  each length coordinate (the pose stays valid, the actuator Jacobian well conditioned and every actuated
  length within half its value at the centre); angles and dimensionless coordinates stay at the centre.

Examples
--------
>>> from pmdyn.formulations.extended import specification
>>> units(specification("3rpr"))["task"]
('m', 'm', 'rad')
"""

from __future__ import annotations

import numpy as np

from ..errors import PmdynError
from ..numerics import COND_LIMIT, condition_number

__all__ = ["units", "workspace", "position_index", "REACH_FRACTION"]

#: the references' half-widths: this fraction of the reach from the centre along each length coordinate
REACH_FRACTION = 0.5
_UNITS = {}
_WORKSPACES = {}


def units(spec) -> dict:
    """``{"task": (unit per task coordinate), "actuated": (unit per actuated coordinate)}`` of a specification."""
    declared = getattr(spec, "units", None)
    if declared:
        return {"task": tuple(declared[:len(spec.task)]), "actuated": tuple(declared[len(spec.task):])}
    memo = _UNITS.get(id(spec))
    if memo is not None and memo[0] is spec:
        return memo[1]
    import sympy as sp
    mech = spec.mechanism()
    rotations = [b.rotation for b in mech.bodies if getattr(b, "rotation", None) is not None]
    trig = set()
    inside = set()
    for R in rotations:
        for e in sp.Matrix(R):
            inside |= {s.name for s in e.free_symbols}
            for f in e.atoms(sp.sin, sp.cos, sp.tan):
                trig |= {s.name for s in f.free_symbols}

    def unit(name):
        return "rad" if name in trig else "1" if name in inside else "m"
    out = {"task": tuple(unit(c) for c in spec.task), "actuated": tuple(unit(c) for c in spec.actuated)}
    _UNITS[id(spec)] = (spec, out)
    return out


def position_index(spec) -> list:
    """Indices of the task coordinates that are lengths (m): the position whose error norm is stated in m."""
    return [i for i, u in enumerate(units(spec)["task"]) if u == "m"]


def _valid(kin, x, cond_limit, lengths=None, a0=None):
    """Whether the pose x is valid, well conditioned and (``lengths``: indices of the actuated coordinates that
    are lengths) within a factor of two of their values ``a0`` at the centre."""
    try:
        a, _, _, J = kin(x, np.zeros(len(x)))
        if lengths and not (np.abs(a[lengths] - a0[lengths]) <= 0.5 * np.abs(a0[lengths])).all():
            return False
        return bool(condition_number(J) < cond_limit)
    except (PmdynError, np.linalg.LinAlgError):
        return False


def workspace(task, cond_limit=COND_LIMIT ** 0.5):
    """``(centre, half)``: two arrays of the task dimension, the box the named references fill (see the
    module docstring), for the model of ``task`` (a :class:`~pmdyn.formulations.extended.TaskSpace`)."""
    spec = task.spec
    declared = getattr(spec, "workspace", None)
    if declared is not None:
        centre, half = declared
        return np.array(centre, float), np.array(half, float)
    key = (id(spec), id(task.params))
    memo = _WORKSPACES.get(key)
    if memo is not None and memo[0] is spec and memo[1] is task.params:
        return memo[2].copy(), memo[3].copy()
    home = getattr(spec, "home", None)
    centre = np.zeros(len(spec.task)) if home is None else np.array(home, float)
    kin = task.kinematics
    if not _valid(kin, centre, cond_limit):
        from ..errors import PoseError
        raise PoseError(f"model {spec.name!r}: its home pose {centre.tolist()} is not a valid, well-conditioned "
                        "pose; declare spec.workspace (centre, half-widths) for its references")
    a0 = kin(centre, np.zeros(len(centre)))[0]
    lengths = [i for i, u in enumerate(units(spec)["actuated"]) if u == "m"]
    half = np.zeros(len(centre))
    for i in position_index(spec):
        reach = np.inf
        for sign in (1.0, -1.0):
            good, bad = 0.0, 1e-3
            while bad < 1e3:                               # grow until the pose leaves the valid region
                x = centre.copy()
                x[i] += sign * bad
                if not _valid(kin, x, cond_limit, lengths, a0):
                    break
                good, bad = bad, 2 * bad
            for _ in range(20):                            # then bisect the edge
                mid = 0.5 * (good + bad)
                x = centre.copy()
                x[i] += sign * mid
                good, bad = (mid, bad) if _valid(kin, x, cond_limit, lengths, a0) else (good, mid)
            reach = min(reach, good)
        half[i] = REACH_FRACTION * reach
    _WORKSPACES[key] = (spec, task.params, centre, half)
    return centre.copy(), half.copy()
