"""Writing inertial parameter values back into a mechanism's parameter set: the inverse of a description's
``parameter_values`` on its masses, inertias and centre-of-mass offsets (what an identified model is written
as, :mod:`pmdyn.identification`)."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["inertial_fields"]

#: the six entries of a symmetric inertia tensor (:func:`pmdyn.description.mechanism.inertia_symbols`)
ENTRIES = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def inertial_fields(params, values, scalars, inertias):
    """The fields of a parameter set to change for inertial parameter values by symbol name: ``scalars`` maps a
    symbol name to its field, ``inertias`` a prefix of :func:`~pmdyn.description.mechanism.inertia_symbols` to
    the field of its 3x3 inertia (whose entries not named are kept). Raises ParameterError for a name in neither.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> P = SimpleNamespace(mass=1.0, inertia=np.eye(3))
    >>> out = inertial_fields(P, {"m": 2.0, "I_xy": 0.1}, {"m": "mass"}, {"I": "inertia"})
    >>> out["mass"], float(out["inertia"][1, 0])
    (2.0, 0.1)
    """
    values = {str(k): float(v) for k, v in dict(values).items()}
    known = set(scalars) | {f"{p}_{e}" for p in inertias for e in ENTRIES}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"no inertial parameter(s) {unknown} in the description (those are {sorted(known)})")
    changes = {field: values[name] for name, field in scalars.items() if name in values}
    for prefix, field in inertias.items():
        I = np.array(getattr(params, field), dtype=float)
        for entry, (r, c) in ENTRIES.items():
            name = f"{prefix}_{entry}"
            if name in values:
                I[r, c] = I[c, r] = values[name]
        changes[field] = I
    return changes
