"""The size of generated code, computed once: what :func:`~pmdyn.codegen.kernel.lower` counts -- operations
before and after the joint common-subexpression elimination, bytes of C and Python -- kept in the cache under the
content key of what was lowered (the expressions, their inputs, the options and the lowering code's own source).

The book measures single objects this way (e.g. the configuration-space M alone, thesis Tables 4.1 and 5.1):
the counts depend only on the expressions, so a second reading of a chapter need not eliminate common
subexpressions of a large matrix again.
"""

from __future__ import annotations

from . import cache, keys
from .kernel import LOWERING, lower

#: what :func:`code_size` reports of :func:`~pmdyn.codegen.kernel.lower`'s result (no timings: those are not kept)
FIELDS = ("raw_ops", "cse_ops", "c_bytes", "py_bytes", "nonzeros")


def code_size(name, inputs, outputs, func="kernel", prologue=()) -> dict:
    """``{field: count}`` of :func:`~pmdyn.codegen.kernel.lower` ``(name, inputs, outputs, func, prologue)`` for
    the :data:`FIELDS`, lowered once and then read from the cache.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> code_size("demo", [("x", [x]), ("y", [y])], [("f", sp.Matrix([x * y, x * y + 1]), False)])["cse_ops"]
    2
    """
    key = keys.key("sizes", [name, [(n, list(s)) for n, s in inputs], [list(o) for o in outputs], func,
                             [list(d) for d in prologue]], generators=(*LOWERING, __name__))

    def measure():
        low = lower(name, inputs, outputs, func, prologue)
        return {field: int(low[field]) for field in FIELDS}

    return dict(cache.remember(key, measure, f"the size of {name!r}"))
