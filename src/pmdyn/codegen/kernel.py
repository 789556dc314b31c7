"""One jointly CSE'd kernel for a set of symbolic outputs, written as C (compiled with the system C
compiler and loaded with ctypes) or, where no compiler is available, as plain Python.

A kernel has named *inputs* (vectors of symbols, e.g. q, qdot, u, parameters) and named *outputs*
(matrices). Only the structurally nonzero entries of each output are computed -- for a symmetric output
only those on or above the diagonal -- and written into one flat vector in a fixed order; the sparsity
pattern travels with the kernel so callers can scatter the values into dense arrays or keep them sparse.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
import shutil
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ..lazy import sympy as sp

from ..errors import CompilerError
from . import cache, keys
from .progress import stage

# sympy's cse(order="none") depends on hash order, so the generated code (and its operation count) would differ
# a little from process to process; "canonical" makes it reproducible
CSE_ORDER = "canonical"
#: the modules whose source the lowering is made of (part of every key of lowered code)
LOWERING = (__name__, "pmdyn.symbolic.graph")

CFLAGS = ("-O2", "-fPIC", "-shared", "-fno-math-errno")
BACKENDS = ("c", "python")


@dataclass(frozen=True)
class Block:
    """The layout of one output inside the kernel's flat result vector.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> kern = generate("doc-example", "diag", [("x", [x])], [("D", sp.diag(x, 2 * x), True)], backend="python")
    >>> block = kern.blocks["D"]
    >>> block.shape, block.dense(kern(1.5)).tolist()
    ((2, 2), [[1.5, 0.0], [0.0, 3.0]])
    """

    name: str
    shape: tuple
    rows: np.ndarray        # row index of each computed entry
    cols: np.ndarray        # column index of each computed entry
    offset: int             # position of the first entry in the flat vector
    symmetric: bool         # only entries with row <= col are computed; the rest mirror them
    constant: np.ndarray    # True where the entry does not depend on the kernel's first input (e.g. q)

    @property
    def size(self):
        return len(self.rows)

    def dense(self, flat, out=None):
        """Scatter this block's entries of the flat vector into a dense array."""
        if out is None:
            out = np.zeros(self.shape)
        vals = flat[self.offset:self.offset + self.size]
        out[self.rows, self.cols] = vals
        if self.symmetric:
            out[self.cols, self.rows] = vals
        return out

    def to_json(self):
        return dict(name=self.name, shape=list(self.shape), rows=self.rows.tolist(), cols=self.cols.tolist(),
                    offset=self.offset, symmetric=self.symmetric, constant=self.constant.tolist())

    @classmethod
    def from_json(cls, d):
        return cls(d["name"], tuple(d["shape"]), np.array(d["rows"], dtype=np.intp),
                   np.array(d["cols"], dtype=np.intp), d["offset"], d["symmetric"],
                   np.array(d["constant"], dtype=bool))


def _layout(outputs, first_input):
    """Pick the computed entries of each output; returns the blocks and the flat list of expressions."""
    blocks, exprs, offset = [], [], 0
    first = set(first_input)
    for name, mat, symmetric in outputs:
        mat = sp.Matrix(mat)
        rows, cols, picked = [], [], []
        for i in range(mat.rows):
            for j in range(mat.cols):
                if symmetric and j < i:
                    continue
                e = mat[i, j]
                if e == 0:
                    continue
                rows.append(i)
                cols.append(j)
                picked.append(e)
        # symbols found on the expression graph (shared sub-trees once), not by walking every tree
        from ..symbolic.graph import free_symbols_each
        const = [not (syms & first) for syms in free_symbols_each(picked)]
        exprs += picked
        blocks.append(Block(name, mat.shape, np.array(rows, dtype=np.intp), np.array(cols, dtype=np.intp),
                            offset, bool(symmetric), np.array(const, dtype=bool)))
        offset += len(rows)
    return blocks, exprs


def _rename(inputs):
    """Map every input symbol to a plain C/Python identifier ``<group>_<index>``."""
    mapping, decls = {}, []
    for gname, syms in inputs:
        for i, s in enumerate(syms):
            new = sp.Symbol(f"{gname}_{i}", real=True)
            mapping[s] = new
            decls.append((gname, i, new.name))
    return mapping, decls


@functools.lru_cache(maxsize=None)
def _printers():
    """(C printer class, Python printer class), defined on first use (sympy is imported only to generate)."""
    from sympy.printing.c import C99CodePrinter
    from sympy.printing.pycode import PythonCodePrinter

    class _CPrinter(C99CodePrinter):
        def _print_Pow(self, expr):
            # small integer powers as products: exact and cheaper than pow()
            if expr.exp.is_Integer and 2 <= expr.exp <= 4:
                b = self.parenthesize(expr.base, 100)
                return "(" + "*".join([b] * int(expr.exp)) + ")"
            if expr.exp.is_Integer and -4 <= expr.exp <= -1:
                b = self.parenthesize(expr.base, 100)
                return "(1.0/(" + "*".join([b] * int(-expr.exp)) + "))"
            # half-integer powers through sqrt: pow() is several times slower
            if expr.exp == sp.Rational(-1, 2):
                return f"(1.0/sqrt({self._print(expr.base)}))"
            if expr.exp == sp.Rational(3, 2):
                b = self.parenthesize(expr.base, 100)
                return f"({b}*sqrt({self._print(expr.base)}))"
            if expr.exp == sp.Rational(-3, 2):
                b = self.parenthesize(expr.base, 100)
                return f"(1.0/({b}*sqrt({self._print(expr.base)})))"
            return super()._print_Pow(expr)

    return _CPrinter, PythonCodePrinter


def _emit_c(func, inputs, decls, subexprs, results):
    p = _printers()[0]()
    args = ", ".join(f"const double *restrict {g}" for g, _ in inputs) + ", double *restrict out"
    lines = ["#include <math.h>", "/* made by pmdyn.codegen.kernel; do not edit */",
             f"void {func}({args})", "{"]
    lines += [f"    const double {nm} = {g}[{i}];" for g, i, nm in decls]
    lines += [f"    const double {s} = {p.doprint(e)};" for s, e in subexprs]
    lines += [f"    out[{k}] = {p.doprint(e)};" for k, e in enumerate(results)]
    lines.append("}")
    return "\n".join(lines) + "\n"


def _emit_py(func, inputs, decls, subexprs, results):
    p = _printers()[1]({"fully_qualified_modules": False})
    names = ", ".join(g for g, _ in inputs)
    lines = ["# made by pmdyn.codegen.kernel; do not edit",
             "from math import *", "", f"def {func}({names}, out):"]
    for g, syms in inputs:
        if len(syms):
            lines.append(f"    {', '.join(f'{g}_{i}' for i in range(len(syms)))}, = {g}")
    lines += [f"    {s} = {p.doprint(e)}" for s, e in subexprs]
    lines += [f"    out[{k}] = {p.doprint(e)}" for k, e in enumerate(results)]
    lines.append("    return out")
    return "\n".join(lines) + "\n"


#: compilers that failed in this process (path -> reason): not tried again, the Python kernels are used
_BROKEN: dict[str, str] = {}
_NOTICES: set[str] = set()
SLOWDOWN = "about 40x slower (37x measured for the SRSPM free fall)"


def compiler():
    """The C compiler to use ($CC, else cc/gcc/clang on PATH), or None (also if it failed in this process).

    Examples
    --------
    >>> c = compiler()
    >>> c is None or isinstance(c, str)
    True
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            found = shutil.which(cand)
            return None if found in _BROKEN else found
    return None


def _once(message):
    if message not in _NOTICES:
        _NOTICES.add(message)
        cache.notice(message)


def compile_c(cmd, what):
    """Run the compiler command ``cmd``; a failure raises :class:`~pmdyn.errors.CompilerError`."""
    try:
        res = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise CompilerError(f"compiling {what} failed: cannot run {cmd[0]}: {exc}") from None
    if res.returncode != 0:
        raise CompilerError(f"compiling {what} failed ({cmd[0]} exit status {res.returncode}):\n"
                            f"{res.stderr[-2000:]}")


def compiler_failed(cc, exc: CompilerError, instead=f"the pure-Python kernels, {SLOWDOWN}"):
    """Remember that ``cc`` failed (so no further kernel tries it) and say once what runs ``instead``."""
    first = next((ln for ln in str(exc).splitlines()[1:] if ln.strip()), str(exc).splitlines()[0])
    _BROKEN[cc] = first
    _once(f"the C compiler {cc} failed ({first.strip()[:120]}); using {instead}: fix the compiler or set CC, "
          "or set PMDYN_BACKEND=python to choose the Python kernels")


def _requested_backend(backend):
    backend = backend or os.environ.get("PMDYN_BACKEND") or "auto"
    if backend not in ("auto",) + BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {('auto',) + BACKENDS}")
    return backend


def _topological(assignments, results):
    """The (symbol, expression) assignments that the results use, each after those whose symbols it uses."""
    defined = {s for s, _ in assignments}
    deps = {s: (e.free_symbols & defined) - {s} for s, e in assignments}
    expr = dict(assignments)
    done, order = set(), []
    roots = set().union(*[e.free_symbols & defined for e in results]) if results else set()
    for s, _ in assignments:
        if s not in roots:
            continue
        stack = [(s, False)]
        while stack:
            node, ready = stack.pop()
            if node in done:
                continue
            if ready:
                done.add(node)
                order.append((node, expr[node]))
                continue
            stack.append((node, True))
            stack.extend((d, False) for d in deps[node] if d not in done)
    return order


def lower(name, inputs, outputs, func="kernel", prologue=()):
    """Layout, joint CSE and printing of a set of outputs (no compilation).

    ``prologue``: ordered (symbol, expression) definitions evaluated before the outputs, each in the inputs and
    the earlier definitions (e.g. a closed-form map and its derivatives as a computational graph); the outputs
    may use their symbols.

    Returns a dict with the blocks, the C and Python sources, the raw and CSE'd operation counts and the
    time of each step; :func:`generate` writes these sources, and the book uses it to measure the size of
    single objects (e.g. M alone) the way the thesis's Tables 4.1 and 5.1 do.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> low = lower("demo", [("x", [x]), ("y", [y])], [("f", sp.Matrix([x * y, x + y]), False)])
    >>> [b.name for b in low["blocks"]]
    ['f']
    """
    first = inputs[0][1] if inputs else ()
    blocks, exprs = _layout(outputs, first)
    mapping, decls = _rename(inputs)
    pro = []
    for k, (sym, e) in enumerate(prologue):
        new = sp.Symbol(f"v_{k}", real=True)
        pro.append((new, sp.sympify(e).xreplace(mapping)))
        mapping[sym] = new
    # substituted and counted on the expression graph: the same expressions and tree counts as xreplace and
    # count_ops, without walking each shared sub-tree once per path (composed derivations share many)
    from ..symbolic.graph import replace_all, tree_ops
    exprs = replace_all(exprs, mapping)
    pro_ops = tree_ops(e for _, e in pro)
    raw_ops = tree_ops(exprs) + pro_ops
    t1 = time.perf_counter()
    with stage(f"common-subexpression elimination of {name!r} ({len(exprs)} nonzeros)"):
        subexprs, results = sp.cse([e for _, e in pro] + exprs, symbols=sp.numbered_symbols("w"), order=CSE_ORDER)
        results_pro = results[:len(pro)]
    if pro:
        # one joint CSE over the definitions and the outputs; then emit every assignment after the ones it uses
        results = results[len(pro):]
        subexprs = _topological(list(subexprs) + [(s, e) for (s, _), e in zip(pro, results_pro)], results)
    t_cse = time.perf_counter() - t1
    cse_ops = tree_ops([e for _, e in subexprs] + list(results))
    t2 = time.perf_counter()
    with stage(f"printing {name!r}"):
        py_src = _emit_py(func, inputs, decls, subexprs, results)
        c_src = _emit_c(func, inputs, decls, subexprs, results)
    t_print = time.perf_counter() - t2
    return dict(blocks=blocks, exprs=exprs, subexprs=subexprs, results=results, raw_ops=raw_ops, cse_ops=cse_ops,
                c_src=c_src, py_src=py_src, c_bytes=len(c_src.encode()), py_bytes=len(py_src.encode()),
                nonzeros=len(exprs), cse_s=t_cse, print_s=t_print)


def generate(key, name, inputs, outputs, backend=None, prologue=()):
    """Generate (or fetch from the cache) the kernel ``name`` and return a loaded :class:`Kernel`.

    Parameters
    ----------
    key : str, content hash of everything the outputs and the prologue are made of (built by
        :mod:`pmdyn.codegen.keys`: the description's fingerprint, the expressions and options handed to the
        derivation, the deriving modules' source); the cache entry's key adds the name, the inputs, the backend,
        this module's source, the compiler and its flags (:func:`kernel_key`). ``outputs`` may be a callable
        returning the output list, so that on a cache hit the symbolic work is skipped entirely.
    inputs : list of (group name, sequence of symbols)
    outputs : list of (name, sympy Matrix, symmetric) or a callable returning it
    prologue : ordered (symbol, expression) definitions the outputs use (:func:`lower`), or a callable
        returning them (called after ``outputs``, only when the kernel is generated)

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> kern = generate("doc-example", "demo", [("x", [x]), ("y", [y])],
    ...                 [("f", sp.Matrix([x * y, x + y]), False)], backend="python")
    >>> kern(2.0, 3.0).tolist()
    [6.0, 5.0]
    """
    backend = _requested_backend(backend)
    want_c = backend in ("auto", "c")
    cc = compiler() if want_c else None
    if backend == "c" and cc is None:
        why = "it failed: " + "; ".join(f"{cc}: {r}" for cc, r in _BROKEN.items()) if _BROKEN else "none was found"
        raise CompilerError(f"backend 'c' requested but no working C compiler is available ({why}; set CC or "
                            "install gcc)")
    if backend == "auto" and cc is None and not _BROKEN:
        _once(f"no C compiler found (set CC or install gcc): using the pure-Python kernels, {SLOWDOWN}")
    if cc is not None:
        try:
            return _generate(key, name, inputs, outputs, "c", cc, prologue)
        except CompilerError as exc:
            if backend == "c":
                raise
            compiler_failed(cc, exc)
    return _generate(key, name, inputs, outputs, "python", None, prologue)


def kernel_key(key, name, inputs, kind, cc):
    """The on-disk key of kernel ``name`` of content ``key`` with ``inputs`` (group names and symbols) for the
    backend ``kind`` ("c": compiled by ``cc``; "python": ``cc`` is ignored): :func:`pmdyn.codegen.keys.key`."""
    c = cc if kind == "c" else None
    return keys.key("kernel", [key, name, [[g, list(s)] for g, s in inputs], kind, CSE_ORDER],
                    generators=LOWERING, cc=c, flags=CFLAGS if c else ())


def _generate(key, name, inputs, outputs, kind, cc, prologue=()):
    full_key = kernel_key(key, name, inputs, kind, cc)
    func = "pmdyn_" + "".join(ch if ch.isalnum() else "_" for ch in name)

    def build(tmp: Path):
        t0 = time.perf_counter()
        outs = outputs() if callable(outputs) else outputs
        pro = prologue() if callable(prologue) else prologue
        t_derive = time.perf_counter() - t0
        t1 = time.perf_counter()
        low = lower(name, inputs, outs, func, prologue=pro)
        t_lower = time.perf_counter() - t1
        (tmp / "kernel.py").write_text(low["py_src"])
        (tmp / "kernel.c").write_text(low["c_src"])
        blocks, c_src, py_src = low["blocks"], low["c_src"], low["py_src"]
        t_cse, t_print = low["cse_s"], low["print_s"]
        raw_ops, cse_ops, exprs, subexprs = low["raw_ops"], low["cse_ops"], low["exprs"], low["subexprs"]
        t_compile = 0.0
        if kind == "c":
            t3 = time.perf_counter()
            with stage(f"compiling kernel {name!r} ({len(c_src) / 1024:.0f} KiB of C)"):
                compile_c([cc, *CFLAGS, "-o", str(tmp / "kernel.so"), str(tmp / "kernel.c"), "-lm"], f"kernel {name!r}")
            t_compile = time.perf_counter() - t3
        if os.environ.get("PMDYN_TEST_SLOW_GENERATION"):       # lets the tests kill a generation midway
            time.sleep(float(os.environ["PMDYN_TEST_SLOW_GENERATION"]))
        return dict(generator=__name__, name=name, func=func, kind=kind,
                    inputs=[[g, len(s)] for g, s in inputs], blocks=[b.to_json() for b in blocks],
                    n_out=len(exprs), raw_ops=raw_ops, cse_ops=cse_ops, n_subexpressions=len(subexprs),
                    c_bytes=len(c_src.encode()), py_bytes=len(py_src.encode()),
                    seconds=dict(derive=t_derive, cse=t_cse, print=t_print, lower=t_lower, compile=t_compile))

    return cache.load(full_key, build, Kernel, f"kernel {name!r}")


class Kernel:
    """A loaded kernel: ``kernel(*inputs)`` returns the flat vector of computed entries.

    ``kernel.block(name)`` describes where an output sits; ``kernel.dense(name, flat)`` scatters it.

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> kern = generate("doc-example", "square", [("x", [x])], [("f", sp.Matrix([x ** 2]), False)], backend="python")
    >>> type(kern).__name__, kern.kind, kern(3.0).tolist()
    ('Kernel', 'python', [9.0])
    """

    def __init__(self, entry: Path, meta: dict):
        self.entry = Path(entry)
        self.meta = meta
        self.name = meta["name"]
        self.kind = meta["kind"]
        self.inputs = [(g, n) for g, n in meta["inputs"]]
        self.blocks = {b["name"]: Block.from_json(b) for b in meta["blocks"]}
        self.n_out = meta["n_out"]
        # fixed input/output buffers: their addresses are computed once, so a call is a few copies
        # plus one foreign call (a fresh ``.ctypes.data`` per argument costs microseconds)
        self._bufs = [np.zeros(n) for _, n in self.inputs]
        self._out = np.zeros(self.n_out)
        if self.kind == "c":
            lib = ctypes.CDLL(str(self.entry / "kernel.so"))
            fn = getattr(lib, meta["func"])
            fn.restype = None
            fn.argtypes = [ctypes.c_void_p] * (len(self.inputs) + 1)
            self._lib, self._fn = lib, fn
            self._addrs = [b.ctypes.data for b in self._bufs] + [self._out.ctypes.data]
            #: the C function's address (for a caller in C, e.g. :mod:`pmdyn.codegen.driver`); None in Python
            self.address = ctypes.cast(fn, ctypes.c_void_p).value
        else:
            spec = importlib.util.spec_from_file_location(f"pmdyn_kernel_{self.entry.name[:16]}",
                                                          self.entry / "kernel.py")
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            self._fn = getattr(mod, meta["func"])
            self.address = None

    def __repr__(self):
        return (f"<Kernel {self.name!r} ({self.kind}): {self.n_out} nonzeros, "
                f"{self.meta['cse_ops']} ops after CSE>")

    def __call__(self, *args):
        """Evaluate at the given inputs; returns a new flat vector of the computed entries."""
        if len(args) != len(self.inputs):
            raise TypeError(f"kernel {self.name!r} takes {len(self.inputs)} inputs "
                            f"({', '.join(g for g, _ in self.inputs)}), got {len(args)}")
        for buf, a, (g, n) in zip(self._bufs, args, self.inputs):
            try:
                buf[:] = a
            except ValueError:
                raise ValueError(f"kernel {self.name!r}: input {g} must have {n} entries, "
                                 f"got shape {np.shape(a)}") from None
        if self.kind == "c":
            self._fn(*self._addrs)
        else:
            self._fn(*[b.tolist() for b in self._bufs], self._out)
        return self._out.copy()

    def block(self, name) -> Block:
        return self.blocks[name]

    def dense(self, name, flat, out=None):
        return self.blocks[name].dense(flat, out)

    def split(self, flat):
        """All outputs of one evaluation as dense arrays, by name."""
        return {nm: b.dense(flat) for nm, b in self.blocks.items()}
