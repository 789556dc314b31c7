"""Names a package exports and imports on first use (``import pmdyn`` stays light).

The one implementation behind the ``__getattr__`` of :mod:`pmdyn`, :mod:`pmdyn.formulations` and
:mod:`pmdyn.mechanisms`.
"""

from __future__ import annotations

import importlib

__all__ = ["exports", "LazyModule", "sympy"]


def exports(package: str, table: dict, namespace: dict):
    """A module ``__getattr__`` importing ``table[name]`` (a module path, absolute or relative to ``package``)
    on first access of ``name`` and caching it in the package's ``namespace`` (its ``globals()``).

    Examples
    --------
    >>> namespace = {}
    >>> getattr_ = exports("pmdyn", {"condition_number": ".numerics"}, namespace)
    >>> getattr_("condition_number").__name__, "condition_number" in namespace
    ('condition_number', True)
    """
    def __getattr__(name):
        if name in table:
            value = getattr(importlib.import_module(table[name], package), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


class LazyModule:
    """A module imported on first attribute access (then its attributes are looked up directly): the symbolic
    layers use ``sympy`` through one, so that loading cached kernels, which needs none of it, never imports it.

    Examples
    --------
    >>> math = LazyModule("math")
    >>> math.sqrt(4.0)
    2.0
    """

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr):
        if attr.startswith("__"):
            raise AttributeError(attr)
        value = getattr(importlib.import_module(self._name), attr)
        setattr(self, attr, value)         # the next access finds it in the instance, without this call
        return value

    def __repr__(self):
        return f"<lazy module {self._name!r}>"


#: sympy, imported on first use
sympy = LazyModule("sympy")
