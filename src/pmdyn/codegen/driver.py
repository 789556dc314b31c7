"""GSL's own rkf45 driver around a compiled right-hand side: the integration loop and the per-output samples in C.

:func:`library` builds (once per content hash, in :mod:`pmdyn.codegen.cache`) the small generic C file
``driver.c`` of this package, linked with ``-lgsl -lgslcblas``: ``pmdyn_rkf45`` calls
``gsl_odeiv2_driver_apply`` once per output time (``gsl_odeiv2_step_rkf45``, the standard control, the thesis's
``hstart``, ``epsabs``, ``epsrel``), calling a generated right-hand side through its address, and evaluates
generated kernels at every output (the coordinates and rates, then the model's energy: :class:`Sampler`). Without
GSL's headers or libraries (or a compiler) :func:`library` returns None, once per process, and the caller keeps
the Python port :func:`pmdyn.ode.rkf45` (same step sequence: GSL semantics).

The library also holds generic right-hand sides around generated kernels (``tracked.c``: Newton tracking of a
model's dependent coordinates, the multipliers, a closed-form map; ``actuated.c``: the ECS mapped to actuator
space by the per-leg block structure, :class:`Actuated`, with ``kinematics.h``, numerics it shares with the
control library).

:func:`run` returns the raw arrays and codes; :mod:`pmdyn.simulation.compiled` turns them into a
:class:`~pmdyn.ode.Solution` or the named error.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from . import cache, keys, probes
from ..errors import CompilerError
from .kernel import CFLAGS, compile_c, compiler, generate

#: the C files of the driver library (``kinematics.h`` is included by ``actuated.c`` and the control library)
SOURCES = ("driver.c", "tracked.c", "actuated.c", "kinematics.h")
#: failure codes of the driver besides a right-hand side's own (> 0)
NONFINITE, SAMPLE_GUARD, NO_PROGRESS_COLLAPSE, NO_PROGRESS_BUDGET = -1, -2, -3, -4
#: GSL status codes the driver can return (gsl_errno.h)
GSL_SUCCESS, GSL_FAILURE, GSL_EDOM, GSL_EBADFUNC, GSL_EMAXITER, GSL_ENOPROG = 0, -1, 1, 9, 11, 27

_LIB: dict = {}           # "lib": the loaded driver, or None (probed once per process); "why": the reason


def _gsl_flags():
    """(compile flags, link flags, version) from gsl-config if present (its answers kept per gsl-config script,
    :func:`pmdyn.codegen.probes.answer`), else the plain library names."""
    cfg = shutil.which("gsl-config")
    if cfg:
        try:
            cflags = probes.answer([cfg, "--cflags"]).split()
            libs = probes.answer([cfg, "--libs"]).split()
            version = probes.answer([cfg, "--version"]).strip()
            return cflags, libs, version
        except (OSError, subprocess.SubprocessError):
            pass
    return [], ["-lgsl", "-lgslcblas", "-lm"], "unknown"


class Driver:
    """The loaded driver library: ``rkf45`` (the integration) and ``loop`` (a right-hand side timed in a C loop)."""

    def __init__(self, entry: Path, meta: dict):
        self.entry, self.meta = Path(entry), meta
        lib = ctypes.CDLL(str(self.entry / "driver.so"))
        self._lib = lib
        P, I, L, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double
        self.rkf45 = lib.pmdyn_rkf45
        self.rkf45.restype = I
        self.rkf45.argtypes = [P, P, I, P, I, P, D, D, D, L, P, P, P, P, P]
        self.tracked_rhs = address(lib, "pmdyn_tracked_rhs")
        self.tracked_coordinates = address(lib, "pmdyn_tracked_coordinates")
        self.multipliers_rhs = address(lib, "pmdyn_multipliers_rhs")
        self.mapped_rhs = address(lib, "pmdyn_mapped_rhs")
        self.mapped_coordinates = address(lib, "pmdyn_mapped_coordinates")
        self.identity_coordinates = address(lib, "pmdyn_identity_coordinates")
        self.actuated_rhs = address(lib, "pmdyn_actuated_rhs")
        self.actuated_coordinates = address(lib, "pmdyn_actuated_coordinates")
        self.loop = lib.pmdyn_rhs_loop
        self.loop.restype = D
        self.loop.argtypes = [P, P, P, P, L]


def _source(name) -> str:
    """The text of one of this package's C files (beside this module: read without importlib.resources)."""
    return (Path(__file__).parent / name).read_text()


def library():
    """The driver library (:class:`Driver`), or None without a C compiler or GSL (probed once per process;
    :func:`unavailable` says why)."""
    if "lib" in _LIB:
        return _LIB["lib"]
    cc = compiler()
    if cc is None:
        _LIB.update(lib=None, why="no C compiler")
        return None
    texts = {name: _source(name) for name in SOURCES}
    cflags, libs, version = _gsl_flags()
    key = keys.key("driver", [list(texts.items()), cflags, libs, version], generators=(__name__,), cc=cc,
                   flags=CFLAGS)

    def build(tmp: Path):
        for name, text in texts.items():
            (tmp / name).write_text(text)
        t0 = time.perf_counter()
        compile_c([cc, *CFLAGS, *cflags, "-o", str(tmp / "driver.so"),
                   *[str(tmp / name) for name in SOURCES if name.endswith(".c")], *libs], "the GSL driver")
        return dict(generator=__name__, gsl=version, seconds=dict(compile=time.perf_counter() - t0))

    try:
        lib = cache.load(key, build, Driver, "the GSL driver")
    except CompilerError as exc:
        lines = [ln for ln in str(exc).splitlines()[1:] if ln.strip()]
        _LIB.update(lib=None, why=f"GSL's headers or libraries were not found ({(lines or [str(exc)])[0][:120]})")
        return None
    _LIB.update(lib=lib, why="")
    return lib


def unavailable() -> str:
    """Why :func:`library` is None ("" when it is loaded or not probed yet)."""
    return _LIB.get("why", "")


def address(lib, name) -> int:
    """The address of the C function ``name`` of a loaded ``ctypes.CDLL``."""
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value


class _SamplerC(ctypes.Structure):
    P, I = ctypes.c_void_p, ctypes.c_int
    _fields_ = [("coords", P), ("coords_p", P), ("nx", I), ("p", P), ("lim", P), ("n_flat", I), ("dst", P), ("flat", P),
                ("n", I), ("qq", P), ("energy", P), ("n_energy", I), ("energy_sum", P), ("energy_flat", P),
                ("n_pose", I), ("pose", P), ("n_legs", I), ("legs", P)]


class Sampler:
    """The outputs of one row in C: a *coordinates* function (x, xd, p, lim) -> flat (at its address; e.g. a
    generated kernel) scattered into q, qd by ``dst`` (negative: a guard, which must be positive), the model's
    energy kernel (q, qd, p) -> T, V, and the indices of the pose and actuated coordinates in q. ``coords_p``
    (an address) replaces p as the coordinates function's third input (e.g. a tracked right-hand side's context).
    ``bind(p, lim)`` gives the structure the driver reads (it keeps the arrays it points to alive)."""

    def __init__(self, coords_address, dst, energy, n, nx, pose, legs, coords_p=None):
        self.coords_address, self.energy, self.n, self.nx = coords_address, energy, n, nx
        self.dst = np.asarray(dst, dtype=np.int32)
        self.coords_p = coords_p
        self.pose, self.legs = np.asarray(pose, dtype=np.int32), np.asarray(legs, dtype=np.int32)
        self.n_cols = len(self.pose) + len(self.legs) + 1
        eb = energy.blocks
        self.energy_sum = np.array([eb[k].offset for k in ("T", "V") if eb[k].size], dtype=np.int32)

    @classmethod
    def from_kernel(cls, coords, energy, n, nx, pose, legs):
        """From a generated coordinates kernel whose outputs are q, qd and guard (:func:`sample_kernel`)."""
        b = coords.blocks
        dst = np.zeros(coords.n_out, dtype=np.int32)
        for nm, first in (("q", 0), ("qd", n)):
            dst[b[nm].offset:b[nm].offset + b[nm].size] = first + b[nm].rows
        g = b["guard"]
        dst[g.offset:g.offset + g.size] = -1 - g.rows
        return cls(coords.address, dst, energy, n, nx, pose, legs)

    def bind(self, p, lim):
        keep = dict(p=np.ascontiguousarray(p, dtype=float), lim=np.ascontiguousarray(lim if len(lim) else [0.0],
                                                                                        dtype=float),
                    flat=np.zeros(max(self.dst.size, 1)), qq=np.zeros(2 * self.n),
                    energy_flat=np.zeros(max(self.energy.n_out, 1)))
        s = _SamplerC(self.coords_address, self.coords_p, self.nx, keep["p"].ctypes.data, keep["lim"].ctypes.data,
                      self.dst.size, self.dst.ctypes.data, keep["flat"].ctypes.data, self.n, keep["qq"].ctypes.data,
                      self.energy.address, self.energy_sum.size, self.energy_sum.ctypes.data,
                      keep["energy_flat"].ctypes.data, self.pose.size, self.pose.ctypes.data, self.legs.size,
                      self.legs.ctypes.data)
        return s, keep


def sample_kernel(key, name, x_symbols, xd_symbols, p_symbols, lim_symbols, outputs, prologue, energy, n, pose,
                  legs, backend=None):
    """A :class:`Sampler` from the generated coordinates kernel of inputs (x, xd, p, lim) whose ``outputs()``
    are [("q", column), ("qd", column), ("guard", column)] with the ``prologue()`` definitions
    (:func:`pmdyn.codegen.kernel.lower`), and the model's energy kernel; None without a C backend."""
    kern = generate(key, name, [("x", x_symbols), ("xd", xd_symbols), ("p", p_symbols), ("lim", lim_symbols)],
                    outputs, backend, prologue=prologue)
    if kern.address is None or energy.address is None:
        return None
    sampler = Sampler.from_kernel(kern, energy, n, len(x_symbols), pose, legs)
    sampler.kernel = kern           # its library stays loaded; its entry is what a warm start loads again
    return sampler


def run(lib: Driver, rhs_address, ctx, y0, t_eval, h0, atol, rtol, max_steps, sampler: Sampler | None, p, lim):
    """Integrate with :func:`library`'s ``pmdyn_rkf45``: returns a dict of the states ``y`` (K, n), samples
    ``out`` (K, n_cols) or None, ``rows`` done, ``nfev``, ``nsteps``, ``nrejected``, GSL ``status``, failure
    ``code`` and ``index``, ``t_fail``, ``t_last``, ``value`` and ``y_fail``."""
    y0 = np.ascontiguousarray(y0, dtype=float)
    T = np.ascontiguousarray(t_eval, dtype=float)
    n, K = y0.size, T.size
    Y = np.zeros((K, n))
    stats = np.zeros(8, dtype=np.int64)
    fail = np.zeros(3 + n)
    if sampler is not None:
        s, keep = sampler.bind(p, lim)
        OUT = np.zeros((K, sampler.n_cols))
        s_arg = ctypes.addressof(s)
    else:
        OUT, s_arg, keep = np.zeros((K, 1)), None, None
    status = lib.rkf45(rhs_address, ctx.ctypes.data, n, y0.ctypes.data, K, T.ctypes.data, float(h0), float(atol),
                       float(rtol), int(max_steps or 0), s_arg, Y.ctypes.data, OUT.ctypes.data,
                       stats.ctypes.data, fail.ctypes.data)
    del keep
    return dict(y=Y, out=OUT if sampler is not None else None, rows=int(stats[0]), nfev=int(stats[1]),
                nsteps=int(stats[2]), nrejected=int(stats[3]), status=int(status), code=int(stats[5]),
                index=int(stats[6]), extra=int(stats[7]), t_fail=float(fail[0]), t_last=float(fail[1]), value=float(fail[2]),
                y_fail=fail[3:].copy())


def _tracked_fields():
    P, I, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    fields = [("n", I), ("k", I), ("na", I), ("indep", P), ("dep", P), ("cons", P), ("n_eta", I), ("eta_rows", P),
              ("eta_off", I), ("n_J", I), ("J_rows", P), ("J_cols", P), ("J_off", I), ("dyn", P),
              ("n_M", I), ("M_rows", P), ("M_cols", P), ("M_off", I)]
    for nm in ("h", "G", "Q", "g"):
        fields += [(f"n_{nm}", I), (f"{nm}_rows", P), (f"{nm}_off", I)]
    return fields + [("p", P), ("u", P), ("guess", P), ("tol", D), ("cond_limit", D), ("max_iter", I),
                     ("cflat", P), ("dflat", P), ("info", P)]


class _TrackedC(ctypes.Structure):
    _fields_ = _tracked_fields()


class _MappedC(ctypes.Structure):
    _fields_ = [("base", _TrackedC), ("map", ctypes.c_void_p), ("lim", ctypes.c_void_p), ("n_map", ctypes.c_int),
                ("map_dst", ctypes.c_void_p), ("map_flat", ctypes.c_void_p)]


class Mapped:
    """The right-hand side of a model in coordinates x that a generated closed-form *map kernel* (x, xd, p, lim)
    -> q (n), S = dq/dx (n x na), c = (dS/dt) xd and guards takes to the model's coordinates (tracked.c:
    ``pmdyn_mapped_rhs``): M_x xdd = S^T (Q - h - G - M c), M_x = S^T M S, around the model's dynamics kernel."""

    def __init__(self, lib: Driver, model, map_kernel, na, p, lim):
        self.lib, self.model, self.na = lib, model, na
        n = model.n
        self.base = Tracked(lib, model, list(range(na)), [], p, 0.0, 0, 1e12)
        self.lim = np.ascontiguousarray(lim if len(lim) else [0.0], dtype=float)
        b = map_kernel.blocks
        dst = np.zeros(map_kernel.n_out, dtype=np.int32)
        for nm, first, width in (("q", 0, 1), ("S", n, na), ("c", n + n * na, 1)):
            blk = b[nm]
            dst[blk.offset:blk.offset + blk.size] = first + blk.rows * width + (blk.cols if width > 1 else 0)
        g = b["guard"]
        dst[g.offset:g.offset + g.size] = -1 - g.rows
        self.dst = dst
        self.flat = np.zeros(max(map_kernel.n_out, 1))
        self.u, self.info = self.base.u, self.base.info
        self.struct = _MappedC(self.base.struct, map_kernel.address, self.lim.ctypes.data, dst.size, dst.ctypes.data,
                               self.flat.ctypes.data)
        self.ctx = _Address(ctypes.addressof(self.struct), self)
        self.rhs_address = lib.mapped_rhs

    def sampler(self, energy, pose, legs):
        """The driver's :class:`Sampler`: q and qd = S xd from the map, then the energy."""
        n = self.model.n
        dst = np.r_[np.arange(2 * n), -1].astype(np.int32)
        return Sampler(self.lib.mapped_coordinates, dst, energy, n, self.na, pose, legs,
                       coords_p=ctypes.addressof(self.struct))


def mapped(model, map_kernel, na, p, lim):
    """A :class:`Mapped` right-hand side (None without the C kernels or the driver library)."""
    lib = library()
    if lib is None or map_kernel is None or map_kernel.address is None or model.kernel.address is None \
            or model.energy_kernel.address is None:
        return None
    return Mapped(lib, model, map_kernel, na, p, lim)


#: failure codes of the tracked right-hand side (tracked.c)
TRACK_DIVERGED, TRACK_SINGULAR, TRACK_NOT_CONVERGED, TRACK_NOT_SPD = 1, 2, 3, 4


class Tracked:
    """The right-hand side of a model in its independent coordinates ``indep`` with Newton-Raphson tracking of the
    dependent ones ``dep`` (tracked.c in the driver library), around the model's compiled constraint and
    dynamics kernels (:class:`pmdyn.codegen.model.Model`). ``p``, ``u`` and ``guess`` (the tracker's warm
    start, updated by every successful call) are arrays the C code reads and writes; ``info`` the context of a
    failure. None-safe: :func:`tracked` returns None without the C kernels or the driver."""

    def __init__(self, lib: Driver, model, indep, dep, p, tol, max_iter, cond_limit, multipliers=False):
        ck, dk = model.constraint_kernel, model.kernel
        self.lib, self.model = lib, model
        i32 = lambda a: np.ascontiguousarray(a, dtype=np.int32)     # noqa: E731
        self.indep, self.dep = i32(indep), i32(dep)
        self.p = np.ascontiguousarray(p, dtype=float).copy()
        self.u = np.zeros(max(model.n_inputs, 1))
        self.guess = np.zeros(max(len(dep), 1))
        self.info = np.zeros(4)
        self.cflat, self.dflat = np.zeros(max(ck.n_out, 1)), np.zeros(max(dk.n_out, 1))
        cb, db = ck.blocks, dk.blocks
        keep = [self.indep, self.dep]

        def rows(b, cols=False):
            a = i32(b.cols if cols else b.rows)
            keep.append(a)
            return a.ctypes.data

        args = [model.n, model.k, len(indep), self.indep.ctypes.data, self.dep.ctypes.data, ck.address,
                cb["eta"].size, rows(cb["eta"]), cb["eta"].offset, cb["J"].size, rows(cb["J"]), rows(cb["J"], True),
                cb["J"].offset, dk.address, db["M"].size, rows(db["M"]), rows(db["M"], True), db["M"].offset]
        for nm in ("h", "G", "Q", "gamma"):
            args += [db[nm].size, rows(db[nm]), db[nm].offset]
        args += [self.p.ctypes.data, self.u.ctypes.data, self.guess.ctypes.data, float(tol), float(cond_limit),
                 int(max_iter), self.cflat.ctypes.data, self.dflat.ctypes.data, self.info.ctypes.data]
        self._keep = keep
        self.struct = _TrackedC(*args)
        #: the context block the right-hand side takes (the structure's address, as an array's ``ctypes.data``)
        self.ctx = _Address(ctypes.addressof(self.struct), self)
        self.multipliers = multipliers
        self.rhs_address = lib.multipliers_rhs if multipliers else lib.tracked_rhs

    def sampler(self, energy, pose, legs):
        """The driver's :class:`Sampler` of this tracked model: q, qd by the same tracking (or, for the
        multipliers' state (q, qd), the state itself), then the energy."""
        n = self.model.n
        dst = np.r_[np.arange(2 * n), -1].astype(np.int32)
        coords = self.lib.identity_coordinates if self.multipliers else self.lib.tracked_coordinates
        return Sampler(coords, dst, energy, n, n if self.multipliers else len(self.indep), pose, legs,
                       coords_p=ctypes.addressof(self.struct))


class _ActuatedC(ctypes.Structure):
    P, I, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    _fields_ = [("n", I), ("na", I), ("kp", P), ("klim", P), ("kin", P), ("kidx", P), ("nk", I), ("ng", I),
                ("kflat", P), ("kdense", P), ("task", P), ("task_ctx", P), ("nq", I), ("act", P), ("coords", P),
                ("cp", P), ("clim", P), ("n_coords", I), ("guess", P), ("last", P), ("primed", I), ("tol", D), ("cond_limit", D), ("max_iter", I), ("info", P),
                ("evaluations", ctypes.c_long)]


#: failure codes of the ECS -> actuator right-hand side by the block structure (actuated.c); a code above
#: ACTUATED_TASK is ACTUATED_TASK + the ECS -> task right-hand side's own code
ACTUATED_DIVERGED, ACTUATED_SINGULAR, ACTUATED_NOT_CONVERGED, ACTUATED_GUARD, ACTUATED_TASK = 1, 2, 3, 5, 10


_SLOTS = {}                  # Newton kernel's address -> its dense slots


def _dense_slots(kernel, n, na):
    """flat output k of a part of the actuator kinematics -> its slot in the dense buffer a, ad, add (na each),
    J (na x n), guards."""
    start = dict(a=0, ad=na, add=2 * na, J=3 * na, guards=3 * na + na * n)
    slots = np.empty(kernel.n_out, dtype=np.intc)
    for name, b in kernel.blocks.items():
        slots[b.offset:b.offset + b.size] = start[name] + (b.rows * n + b.cols if name == "J" else b.rows)
    return slots


class Actuated:
    """The right-hand side of the ECS mapped to actuator space by the per-leg block structure (actuated.c): the
    state (theta, thetad); the pose x by Newton on the task coordinates with the residual a(x) - theta and
    J = da/dx of ``newton``, the part (a, J, guards) of the generated actuator kinematics (inputs x, xd, xdd,
    lim, p), warm-started from the previous call's pose (:attr:`guess`) moved by the chord step of its J;
    xd = J^-1 thetad; xdd and every coordinate's acceleration from the compiled ECS -> task right-hand side
    ``task`` (a :class:`pmdyn.codegen.reduced.ReducedKernel`, which may be shared: this object keeps its own
    context block of it, parameters ``p``, limits ``lim`` and the inputs :attr:`u`); thetadd =
    J xdd + Jdot xd is qdd at the actuated coordinates ``act`` (indices into q).

    ``samples``: the ECS -> task per-output :class:`Sampler` (its coordinates kernel is evaluated at the pose
    and rates found the same way)."""

    def __init__(self, lib: Driver, newton, p, lim, task, samples, act, nq, tol, max_iter, cond_limit):
        self.lib = lib
        n, na, ng = newton.block("J").shape[1], newton.block("a").shape[0], newton.block("guards").shape[0]
        self.n, self.na = n, na
        self.kp = np.ascontiguousarray(p, dtype=float).copy()
        self.klim = np.ascontiguousarray(lim if len(lim) else [0.0], dtype=float).copy()
        if newton.address not in _SLOTS:
            _SLOTS[newton.address] = _dense_slots(newton, n, na)
        self.kidx = _SLOTS[newton.address]
        self.kflat = np.zeros(max(newton.n_out, 1))
        self.kdense = np.zeros(3 * na + na * n + ng)
        self.act = np.ascontiguousarray(act, dtype=np.intc)
        # this right-hand side's own context block of the shared ECS -> task kernel: p, lim, u, info
        self.task = task
        self.task_ctx = np.zeros_like(task.ctx)
        n_p, n_lim = task.p.size, task.lim.size
        self.task_p, self.task_lim = self.task_ctx[:n_p], self.task_ctx[n_p:n_p + n_lim]
        self.task_p[:], self.task_lim[:] = p, lim
        self._u = self.task_ctx[n_p + n_lim:n_p + n_lim + task.u.size]
        self.guess = np.zeros(n)
        self.last = np.zeros(na + n * na)
        self.info = np.zeros(4)
        self.samples = samples
        coords = samples.coords_address if samples is not None else None
        n_coords = samples.dst.size if samples is not None else 0
        self.struct = _ActuatedC(n, na, self.kp.ctypes.data, self.klim.ctypes.data,
                                 newton.address, self.kidx.ctypes.data, newton.n_out, ng, self.kflat.ctypes.data,
                                 self.kdense.ctypes.data, task.rhs_qdd_address, self.task_ctx.ctypes.data, int(nq),
                                 self.act.ctypes.data, coords, self.task_p.ctypes.data, self.task_lim.ctypes.data,
                                 n_coords,
                                 self.guess.ctypes.data, self.last.ctypes.data, 0, float(tol), float(cond_limit),
                                 int(max_iter), self.info.ctypes.data, 0)
        #: the context block the right-hand side takes (the structure's address; it keeps this object alive)
        self.ctx = _Address(ctypes.addressof(self.struct), self)
        self.rhs_address = lib.actuated_rhs

    @property
    def u(self):
        """The inputs buffer the right-hand side reads (in its ECS -> task context block)."""
        return self._u

    @property
    def evaluations(self):
        """Calls of Newton's kernel (a, J) so far."""
        return int(self.struct.evaluations)

    def start(self, pose):
        """Start the Newton iterations of the next call from ``pose`` (no predictor step from the last call)."""
        self.guess[:] = pose
        self.struct.primed = 0

    def sampler(self):
        """The driver's :class:`Sampler`: the task samples' coordinates at the pose found by the same Newton,
        then the energy (None without the task samples)."""
        s = self.samples
        if s is None:
            return None
        return Sampler(self.lib.actuated_coordinates, s.dst, s.energy, s.n, self.na, s.pose, s.legs,
                       coords_p=ctypes.addressof(self.struct))


def actuated(newton, p, lim, task, samples, act, nq, tol=1e-13, max_iter=25, cond_limit=1e12):
    """An :class:`Actuated` right-hand side (None without the C kernels or the driver library)."""
    lib = library()
    if lib is None or task is None or newton.address is None:
        return None
    return Actuated(lib, newton, p, lim, task, samples, act, nq, tol, max_iter, cond_limit)


class _Address:
    """An address with the ``ctypes.data`` spelling of an array (what :func:`run` reads of a context); ``owner``,
    if given, is kept alive with it (the structure and the buffers it points to)."""

    def __init__(self, address, owner=None):
        self.ctypes = self
        self.data = address
        self.owner = owner


def tracked(model, indep, dep, p, tol=1e-13, max_iter=25, cond_limit=1e12, multipliers=False):
    """A :class:`Tracked` right-hand side of ``model`` (None without its C kernels or the driver library);
    ``multipliers=True``: the state is (q, qd) and the accelerations come from the Lagrange multipliers
    (``indep`` = every coordinate, ``dep`` empty; nothing is tracked)."""
    lib = library()
    if lib is None or model.kernel.address is None or model.constraint_kernel.address is None \
            or model.energy_kernel.address is None:
        return None
    return Tracked(lib, model, indep, dep, p, tol, max_iter, cond_limit, multipliers)


def loop_seconds(lib: Driver, rhs_address, ctx, y, reps):
    """Seconds of ``reps`` calls of the right-hand side at ``y`` in a C loop (no Python in between)."""
    y = np.ascontiguousarray(y, dtype=float)
    out = np.zeros_like(y)
    return float(lib.loop(rhs_address, ctx.ctypes.data, y.ctypes.data, out.ctypes.data, int(reps)))


__all__ = ["library", "unavailable", "run", "loop_seconds", "sample_kernel", "Sampler", "Driver", "address",
           "Tracked", "tracked", "Mapped", "mapped", "Actuated", "actuated",
           "NONFINITE", "SAMPLE_GUARD"]
