"""Every cache key and in-process memo key of pmdyn, built from what its artifact is made of.

A key is the sha256 of one canonical text (:func:`text`) of

* the artifact's *kind* (``"kernel"``, ``"reduced"``, ``"driver"``, ...) and its *inputs*: every expression
  handed to its generator (a description's fingerprint, closed-form IK values and guards, projections, limit
  symbols, output lists), written by ``sympy.srepr`` (symbols by name, with their assumptions), and every option
  baked into it (condition limit, backend, index tables, tolerances), written by ``repr``;
* the *generators*: the source text of the modules (and the C files they include) that produce it
  (:func:`sources`), so that editing the generator, not bumping a version string, gives a new key;
* the sympy version, the toolchain (the compiler's path and its ``--version`` output, :func:`toolchain`, computed
  once per process) and the compiler flags.

Nothing in the key depends on the process: no ``hash()`` (randomised per process), no ``id()``, no dict order
other than the caller's own. The same inputs give the same key in every process; any changed input gives a new
one. The in-process memos (the loaded kernels of :mod:`pmdyn.formulations.extended`, ...) use the same keys, so
a kernel served from memory is exactly the one the disk cache would serve.

The warm path. A key never costs a derivation: the derivations the cache spares (the Lagrangian, the
inverse-dynamics system, CSE, compilation) are what a key is *of*, and run only when the entry is built. Its
inputs are cheap: the description and the closed-form IK are built (milliseconds) and fingerprinted once per
builder object and arguments in a process (:func:`once_per_callable`); a repeated construction (e.g. ``simulate``
called in a loop) costs a few dictionary lookups. Where even one build becomes too costly (a latency target), the
same :func:`key` takes cheaper inputs instead: the source text of the mechanism module that builds the
expressions (``sources(module)``) plus the arguments it is called with, with the expression fingerprint recorded
in the entry's metadata and compared when the entry is built (a mismatch is a bug in the module's purity, not a
stale kernel). :func:`fingerprint` and :func:`sources` are the two halves of that choice.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol("x", real=True)
>>> key("demo", [sp.sin(x)]) == key("demo", [sp.sin(x)])
True
>>> key("demo", [sp.sin(x)]) == key("demo", [sp.cos(x)])
False
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import os
import re
import subprocess
import sys
import types

import numpy as np
from ..lazy import sympy as sp
from . import probes

__all__ = ["text", "fingerprint", "sources", "toolchain", "sympy_version", "key", "key_of", "ik_fingerprint"]


def text(obj) -> str:
    """A canonical, process-independent text of ``obj``: sympy objects by ``sympy.srepr``, sequences and
    mappings item by item in their order, numbers and strings by ``repr``, numpy arrays by their values and
    dtype. Anything else raises TypeError (its ``repr`` could name an address)."""
    kind = type(obj)
    if kind is int or kind is str or kind is bool or obj is None:      # the common leaves first: a key is built
        return repr(obj)                                                 # on every formulation's construction
    if kind is float:
        return repr(obj)
    if (kind is list or kind is tuple) and all(type(e) is int for e in obj):
        return "[" + ",".join(map(repr, obj)) + "]"                      # the same text as item by item below
    if _SYMPY in sys.modules:                     # (no sympy object exists before sympy is imported)
        if isinstance(obj, sp.MatrixBase):
            return f"Matrix{obj.shape}[" + ",".join(text(e) for e in obj) + "]"
        if isinstance(obj, sp.Basic):
            return _expression(obj)
    if isinstance(obj, (bool, int, str)):
        return repr(obj)
    if isinstance(obj, float):
        return repr(float(obj))
    if isinstance(obj, np.generic):
        return text(obj.item())
    if isinstance(obj, np.ndarray):
        return f"array[{obj.dtype.str}{obj.shape}](" + text(obj.tolist()) + ")"
    if isinstance(obj, (list, tuple)):
        return "[" + ",".join(text(e) for e in obj) + "]"
    if isinstance(obj, dict):
        return "{" + ",".join(f"{text(k)}:{text(v)}" for k, v in obj.items()) + "}"
    raise TypeError(f"no canonical text for a {type(obj).__name__} in a cache key")


#: expression -> its text, in this process (sympy's structural equality: an equal expression has the same text);
#: the IK's expressions come back from sympy's cache as the same objects, so a repeated key costs a lookup
_TEXTS: dict = {}
_MAX_TEXTS = 4096


def _expression(e) -> str:
    """``sympy.srepr`` of an expression as a DAG: every distinct node once, in post-order (the order of its
    ``args``, which sympy keeps canonical), atoms by ``srepr`` (symbols by name with their assumptions), compound
    nodes by their class and the numbers of their arguments; then its sha256. The same expression gives the same
    text in every process; a different one (any node, symbol, number or assumption) a different text. Shared
    subexpressions are written once, so a closed form with deep sharing costs its distinct nodes, not its tree."""
    memo = _TEXTS.get((type(e), e))        # with its type: 1 and 1.0 may compare equal, their texts differ
    if memo is not None:
        return memo
    ids, lines, stack = {}, [], [(e, False)]
    while stack:
        node, ready = stack.pop()
        tag = (type(node), node)
        if tag in ids:
            continue
        args = node.args
        if not args:
            ids[tag] = len(lines)
            lines.append(sp.srepr(node))
        elif ready:
            ids[tag] = len(lines)
            lines.append(f"{type(node).__name__}({','.join(str(ids[(type(a), a)]) for a in args)})")
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in reversed(args) if (type(a), a) not in ids)
    out = "expr:" + hashlib.sha256("\n".join(lines).encode()).hexdigest()
    if len(_TEXTS) >= _MAX_TEXTS:
        _TEXTS.clear()
    _TEXTS[(type(e), e)] = out
    return out


def fingerprint(*parts) -> str:
    """sha256 of :func:`text` of the parts: the content hash of some inputs (e.g. a closed form's expressions)."""
    return hashlib.sha256(text(list(parts)).encode()).hexdigest()


#: id(callable) -> (the callable, {arguments' text: its result's fingerprint}); the callable is held, so its id is
#: not reused while the entry lives
_CALLABLES: dict = {}


def once_per_callable(fn, args, compute):
    """``compute()`` (a fingerprint of what ``fn(*args)`` builds) once per callable object and arguments in this
    process: the warm path's cheap input. A mechanism's builders (its description, its closed-form IK) are pure
    functions of their code and arguments; a changed mechanism is a new callable (a new
    :class:`~pmdyn.formulations.extended.Specification`, e.g. by ``dataclasses.replace`` and ``register(...,
    replace=True)``), fingerprinted again, and a new process fingerprints every one afresh."""
    entry = _CALLABLES.get(id(fn))
    if entry is None or entry[0] is not fn:
        entry = _CALLABLES[id(fn)] = (fn, {})
    k = text(args)
    if k not in entry[1]:
        entry[1][k] = compute()
    return entry[1][k]


def ik_fingerprint(inverse_kinematics) -> str:
    """The fingerprint of a closed-form IK, ``inverse_kinematics() -> (values, guards)``: every value (its
    coordinate and expression, in order) and every guard (its labels and expression); computed once per callable
    (:func:`once_per_callable`)."""
    def compute():
        values, guards = inverse_kinematics()
        return fingerprint(list(values.items()), [list(g) for g in guards])
    return once_per_callable(inverse_kinematics, (), compute)


def _module_file(thing):
    """The file of a module, of a function's or class's module, or a file of this package (``"tracked.c"``)."""
    if isinstance(thing, str):
        if thing.endswith((".c", ".h")):
            return os.path.join(os.path.dirname(__file__), thing)     # (this package's folder)
        spec = importlib.util.find_spec(thing)
        if spec is None or spec.origin is None:
            raise ValueError(f"no source for {thing!r}")
        return spec.origin
    if not isinstance(thing, types.ModuleType):
        thing = inspect.getmodule(thing)
    path = getattr(thing, "__file__", None)
    if path is None:
        raise ValueError(f"no source file for {thing!r}")
    return path


@functools.lru_cache(maxsize=None)
def _file_digest(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def sources(*things) -> str:
    """The content hash of the source text of generators: modules (or their dotted names, the safer spelling: a
    function may be wrapped by a caller, e.g. a test's memo, and its module would be the wrapper's), the modules
    of classes, and C files of :mod:`pmdyn.codegen` by name (``"kinematics.h"``). Each file is read once per
    process. Named by file name and content only, so moving the package gives the same hash."""
    if all(isinstance(t, str) for t in things):
        return _sources_by_name(things)
    return _sources(things)


@functools.lru_cache(maxsize=None)
def _sources_by_name(names):
    return _sources(names)


def _sources(things) -> str:
    files = sorted({_module_file(t) for t in things})
    return fingerprint([(f.rsplit("/", 1)[-1], _file_digest(f)) for f in files])


_SYMPY = "sympy"


@functools.lru_cache(maxsize=None)
def sympy_version() -> str:
    """The version of sympy that derives the expressions (part of every key): the imported module's, else the
    one its ``sympy/release.py`` states (where ``sympy.__version__`` comes from; read without importing sympy).

    >>> import sympy
    >>> sympy_version() == sympy.__version__
    True
    """
    module = sys.modules.get(_SYMPY)
    if module is not None:
        return module.__version__
    spec = importlib.util.find_spec(_SYMPY)
    if spec is not None and spec.origin is not None:
        release = os.path.join(os.path.dirname(spec.origin), "release.py")
        try:
            with open(release) as fh:
                found = re.search(r"""^__version__\s*=\s*['"]([^'"]+)['"]""", fh.read(), re.M)
            if found:
                return found.group(1)
        except OSError:
            pass
    return importlib.import_module(_SYMPY).__version__


@functools.lru_cache(maxsize=None)
def toolchain(cc=None) -> str:
    """The compiler's identity: its path and the output of ``cc --version`` (asked once per compiler binary and
    locale, :func:`pmdyn.codegen.probes.answer`, and once per process), or ``"python"`` for the Python kernels
    (``cc`` None)."""
    if cc is None:
        return "python"
    try:
        version = probes.answer([cc, "--version"]).strip()
    except subprocess.CalledProcessError as exc:     # (not kept: asked again next time)
        version = (exc.stdout or "").strip() or (exc.stderr or "").strip()
    except (OSError, subprocess.SubprocessError) as exc:
        version = f"unknown ({type(exc).__name__})"
    return f"{cc}\n{version}"


def key(kind, inputs=(), *, generators=(), cc=None, flags=()) -> str:
    """The key of an artifact of ``kind`` made of ``inputs`` (anything :func:`text` accepts, e.g. a list of
    expressions, fingerprints and options) by the ``generators`` (:func:`sources`), compiled by ``cc`` (a path,
    or None) with ``flags``."""
    return fingerprint(kind, inputs, sources(*generators) if generators else "", sympy_version(), toolchain(cc),
                       list(flags))


#: (kind, frozen inputs, generators, cc, flags) -> key, in this process
_KEYS: dict = {}


def _frozen(obj):
    """A hashable stand-in of :func:`text`'s inputs that is equal exactly when their texts are: tuples for
    sequences (with their type), sorted items for mappings; sympy objects and numbers as they are (a sympy
    object's equality is structural, like its text)."""
    kind = type(obj)
    if kind in (list, tuple):
        return (kind.__name__, *map(_frozen, obj))
    if kind is dict:
        return ("dict", *((_frozen(k), _frozen(v)) for k, v in obj.items()))
    if isinstance(obj, np.ndarray):
        return ("array", obj.dtype.str, obj.shape, obj.tobytes())
    if _SYMPY in sys.modules and isinstance(obj, sp.MatrixBase):
        return ("Matrix", obj.shape, *map(_frozen, obj))
    if kind is float:
        return ("float", repr(obj))          # -0.0 == 0.0 and nan != nan, their texts are what counts
    return (kind, obj)            # with its type: 1 == 1.0 == True, their texts differ


def key_of(kind, inputs=(), **options) -> str:
    """:func:`key` memoised in this process by the inputs' values, for keys computed on every construction of a
    formulation (the same inputs give the same key without walking their text again)."""
    memo = (kind, _frozen(inputs), tuple(sorted((k, _frozen(v)) for k, v in options.items())))
    found = _KEYS.get(memo)
    if found is None:
        found = _KEYS[memo] = key(kind, inputs, **options)
    return found
