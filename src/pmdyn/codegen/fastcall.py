"""One evaluation of a compiled right-hand side from Python, checked in C (``fastcall.c``).

A ctypes call costs microseconds around a kernel that takes two: converting the arguments, copying the state in
and the result out, and checking both in Python. :func:`bind` returns a function ``f(t, y)`` written against
CPython's and numpy's C interfaces (built once per Python, numpy and compiler, in :mod:`pmdyn.codegen.cache`)
that does all of it in C for the common call and returns a new array, or None for anything it does not pass
(the caller's full checks then decide and word the error). Without a compiler or Python's headers,
:func:`bind` returns None and the caller keeps its Python path.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sysconfig
import time
from pathlib import Path

from . import cache, keys
from ..errors import CacheError, CompilerError
from .kernel import CFLAGS, compile_c, compiler

_MODULE: dict = {}          # "module": the loaded extension, or None (probed once per process)
_NAME = "pmdyn_fastcall"


def _headers():
    """(Python's include folder, numpy's, numpy's version), or None without Python.h."""
    import numpy as np
    include = sysconfig.get_paths().get("include")
    if not include or not os.path.isfile(os.path.join(include, "Python.h")):
        return None
    if not os.path.isfile(os.path.join(np.get_include(), "numpy", "arrayobject.h")):
        return None
    return include, np.get_include(), np.__version__


def module():
    """The compiled extension (its ``bind``), or None (no compiler, no headers, or it failed to build)."""
    if "module" in _MODULE:
        return _MODULE["module"]
    _MODULE["module"] = None
    cc, headers = compiler(), _headers()
    if cc is None or headers is None:
        return None
    text = Path(__file__).with_name("fastcall.c").read_text()
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    key = keys.key("fastcall", [text, *headers, suffix], generators=(__name__,), cc=cc, flags=CFLAGS)
    so = _NAME + suffix

    def build(tmp: Path):
        (tmp / "fastcall.c").write_text(text)
        t0 = time.perf_counter()
        compile_c([cc, *CFLAGS, "-I", headers[0], "-I", headers[1], "-o", str(tmp / so), str(tmp / "fastcall.c")],
                  "the checked call of compiled right-hand sides")
        return dict(generator=__name__, so=so, seconds=dict(compile=time.perf_counter() - t0))

    def load(entry, meta):
        path = str(Path(entry) / meta["so"])
        loader = importlib.machinery.ExtensionFileLoader(_NAME, path)
        spec = importlib.util.spec_from_file_location(_NAME, path, loader=loader)
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
        return mod

    try:
        _MODULE["module"] = cache.load(key, build, load, "the checked call of compiled right-hand sides")
    except (CompilerError, CacheError, ImportError, OSError):
        pass                        # (the Python path: slower, the same numbers and errors)
    return _MODULE["module"]


def bind(rhs_address: int, y, out, ctx, keep):
    """``f(t, y)`` around ``int rhs(const double *y, double *dydt, double *ctx)`` (its address) and the kernel's
    float64 buffers ``y``, ``out`` (the state's size each) and ``ctx``: the kernel's dy/dt as a new array for a
    finite float time and a finite float64 state of the right size, else None. ``keep`` (the owner of the buffers
    and of the library) lives as long as ``f``. None without the extension."""
    mod = module()
    if mod is None:
        return None
    n = len(y)
    if len(out) != n or any(b.dtype.char != "d" or not b.dtype.isnative or not b.flags.c_contiguous for b in (y, out, ctx)):
        raise ValueError("bind needs contiguous float64 buffers, y and out of one size")
    return mod.bind(rhs_address, y.ctypes.data, out.ctypes.data, ctx.ctypes.data, n, keep)
