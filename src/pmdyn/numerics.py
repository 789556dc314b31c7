"""Small numerical helpers shared by every layer (it imports nothing from pmdyn).

* :data:`COND_LIMIT` -- a matrix whose 1-norm condition number exceeds this is treated as singular
* :func:`condition_number` -- the 1-norm condition number of one matrix or a stack of them

Examples
--------
>>> import numpy as np
>>> from pmdyn.numerics import condition_number
>>> condition_number(np.diag([1.0, 1e-3]))
1000.0
>>> condition_number(np.zeros((2, 2)))
inf
"""

from __future__ import annotations

import numpy as np

__all__ = ["COND_LIMIT", "condition_number"]

#: a matrix whose 1-norm condition number exceeds this is treated as singular (everywhere in pmdyn)
COND_LIMIT = 1e12


def condition_number(A, Ainv=None):
    """The 1-norm condition number ``|A|_1 |A^-1|_1`` of a square matrix, or of each of a stack (..., n, n).

    ``Ainv`` (optional) is the inverse if the caller has it already. Returns ``inf`` (a float, or an array for a
    stack) where ``A`` is exactly singular.

    >>> import numpy as np
    >>> condition_number(np.stack([np.eye(2), 2 * np.eye(2)])).tolist()
    [1.0, 1.0]

    Examples
    --------
    >>> import numpy as np
    >>> condition_number(np.diag([1.0, 1e-3]))
    1000.0
    """
    A = np.asarray(A, dtype=float)
    if Ainv is None:
        try:
            Ainv = np.linalg.inv(A)
        except np.linalg.LinAlgError:
            if A.ndim == 2:
                return np.inf
            return np.array([condition_number(a) for a in A])
    cond = np.abs(A).sum(axis=-2).max(axis=-1) * np.abs(Ainv).sum(axis=-2).max(axis=-1)
    return float(cond) if np.ndim(cond) == 0 else cond
