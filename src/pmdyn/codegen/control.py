"""Compiled control steps and closed loops on the generated kernels (beyond the thesis, issue 15).

The control laws of :mod:`pmdyn.control` are compositions of generated kernels: the actuator kinematics
(the actuated coordinates, their rates, ``Jdot xdot`` and ``J = dtheta/dx`` from the closed-form IK) and the
ECS->task inverse dynamics and right-hand side (:mod:`pmdyn.codegen.reduced`). This module compiles one small
C library that calls those kernels through their function pointers -- the generated expressions stay in the
kernels, parameters stay run-time arrays -- and adds only generic dense linear algebra and the loop:

* ``pmdyn_control_step``: one step of actuator-space computed torque (``CTC``) or of operational-space
  control (``OSC``) from the measured state, the reference ``(x_d, xd_d, xdd_d)``, the gains and the
  parameters, returning the inputs;
* ``pmdyn_control_input_map``: the affine map ``u = G xdd + g`` of the inverse dynamics at a state (the MPC's
  linearisation) in one call;
* ``pmdyn_control_loop``: the whole sampled closed loop of :func:`pmdyn.control.loop.run_loop`
  (zero-order hold, measurement delay, pre-drawn noise on the actuated coordinates with Newton forward
  kinematics, saturation, fixed-step RK4 on the plant's right-hand side), filling the result arrays.

Failures return a code (:data:`CODES`) and, for the loop, the step and the state where it happened, so that the
Python side raises the error of the numpy path there. The library depends on no model: it is compiled once
and cached by the hash of its source (:mod:`pmdyn.codegen.cache`).
"""

from __future__ import annotations

import ctypes
from importlib import resources
from pathlib import Path

import numpy as np

from . import cache, keys
from ..errors import CompilerError
from .kernel import CFLAGS, compile_c, compiler

__all__ = ["CTC", "OSC", "CODES", "MAXN", "MAXK", "Side", "Law", "Step", "Loop",
           "ControlLibrary", "library", "address"]


#: the control laws
CTC, OSC = 0, 1
MAXN = 16          # largest task / actuator dimension
MAXK = 2048        # largest flat output of the actuator-kinematics kernel

#: return codes (an inverse-dynamics failure adds its :mod:`~pmdyn.codegen.reduced` code to 10, a plant
#: right-hand-side failure to 20)
CODES = {1: "closed-form IK guard at the reference", 2: "closed-form IK guard at the measured pose",
         3: "actuator Jacobian singular", 4: "closed-form IK guard of the plant (measurement)",
         5: "forward-kinematics Jacobian singular", 10: "inverse dynamics", 20: "plant right-hand side"}

_SOURCE = r"""
/* generic compiled control steps and closed loop (pmdyn.codegen.control); the model is in the kernels */
#include <math.h>
#include <string.h>
#include <time.h>

#define MAXN @MAXN@
#define MAXK @MAXK@
#define MAXD (3 * MAXN + MAXN * MAXN + MAXK)

typedef int (*rhs_fn)(const double *, const double *, const double *, const double *, double *, double *);
typedef int (*inv_fn)(const double *, const double *, const double *, const double *, double *, double *);
typedef void (*kin_fn)(const double *, const double *, const double *, const double *, const double *, double *);

typedef struct {            /* one model: the controller's or the plant's */
    void *rhs, *inv, *kin;  /* reduced right-hand side and inverse dynamics; actuator kinematics kernel */
    const double *p, *lim;  /* run-time parameters and limits */
    const int *kidx;        /* flat kinematics output k -> slot of the dense buffer (a, ad, add, J, guards) */
    int nk, n, m, na, ng;   /* kinematics outputs, task coordinates, inputs, actuated coordinates, guards */
} side_t;

typedef struct {
    const side_t *model;
    int law;                /* 0 computed torque (actuator space), 1 operational space */
    double kp, kv, cond_limit;
} law_t;

typedef struct {            /* one step called from Python: pointers to fixed buffers */
    const law_t *law;
    const double *x, *xd, *ref;   /* ref: x_d, xd_d, xdd_d */
    double *u, *info;
} step_t;

typedef struct {
    const law_t *law;
    const side_t *plant;
    int steps, substeps, delay, noisy, limited;
    double dt, force_limit;
    const double *ref;      /* steps x 3n */
    const double *noise;    /* steps x na */
    const double *y0;       /* 2n */
    double *Y, *D, *U, *S, *C;   /* steps x 2n, steps x m, steps x m, steps, steps */
    double *meas;           /* steps x 2n: the measured states */
    double *fail;           /* step, stage, 2n state, info[4] */
} loop_t;

@KINEMATICS@

/* dense buffer of the actuator kinematics: a, ad, add (na each), J (na x n), guards (ng); 0 or failing guard + 1 */
static int kin_eval(const side_t *s, const double *x, const double *xd, const double *xdd, double *D, double *info)
{
    double flat[MAXK];
    return pmdyn_kin_dense((pmdyn_kin_fn)s->kin, s->p, s->lim, s->kidx, s->nk, s->n, s->na, s->ng, x, xd, xdd, flat,
                           D, info);
}

#define invert pmdyn_invert
#define solve pmdyn_solve

static int law_step(const law_t *L, const double *x, const double *xd, const double *ref, double *u, double *info)
{
    const side_t *s = L->model;
    int n = s->n, na = s->na;
    double xdd[MAXN], y[2 * MAXN], out[2 * MAXN];
    if (L->law == 0) {
        double Dd[MAXD], Dm[MAXD], zero[MAXN], tau[MAXN], Ji[MAXN * MAXN];
        memset(zero, 0, sizeof zero);
        if (kin_eval(s, ref, ref + n, ref + 2 * n, Dd, info)) return 1;
        if (kin_eval(s, x, xd, zero, Dm, info)) return 2;
        for (int i = 0; i < na; i++)
            tau[i] = Dd[2 * na + i] + L->kp * (Dd[i] - Dm[i]) + L->kv * (Dd[na + i] - Dm[na + i]);
        double cond = invert(na, Dm + 3 * na, Ji);
        if (!(cond < L->cond_limit)) { info[0] = cond; return 3; }
        for (int i = 0; i < n; i++) {
            double t = 0.0;
            for (int j = 0; j < na; j++) t += Ji[i * na + j] * (tau[j] - Dm[2 * na + j]);
            xdd[i] = t;
        }
    } else {
        for (int i = 0; i < n; i++)
            xdd[i] = ref[2 * n + i] + L->kv * (ref[n + i] - xd[i]) + L->kp * (ref[i] - x[i]);
    }
    memcpy(y, x, (size_t)n * sizeof(double));
    memcpy(y + n, xd, (size_t)n * sizeof(double));
    int c = ((inv_fn)s->inv)(y, xdd, s->p, s->lim, out, info);
    if (c) return 10 + c;
    for (int i = 0; i < s->m; i++) u[i] = out[n + i];
    return 0;
}

int pmdyn_control_step(const step_t *c)
{
    return law_step(c->law, c->x, c->xd, c->ref, c->u, c->info);
}

/* the affine map u = G xdd + g of the inverse dynamics at the state y (exact: affine in xdd), from n + 1 calls
   (the MPC's linearisation); G row-major (m x n) */
int pmdyn_control_input_map(const side_t *s, const double *y, double *G, double *g, double *info)
{
    int n = s->n, m = s->m;
    double e[MAXN], out[2 * MAXN];
    memset(e, 0, sizeof e);
    int c = ((inv_fn)s->inv)(y, e, s->p, s->lim, out, info);
    if (c) return 10 + c;
    for (int i = 0; i < m; i++) g[i] = out[n + i];
    for (int j = 0; j < n; j++) {
        e[j] = 1.0;
        c = ((inv_fn)s->inv)(y, e, s->p, s->lim, out, info);
        e[j] = 0.0;
        if (c) return 10 + c;
        for (int i = 0; i < m; i++) G[i * n + j] = out[n + i] - g[i];
    }
    return 0;
}

static double now(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void failed(const loop_t *L, int k, int stage, const double *y, int len, const double *info)
{
    L->fail[0] = k; L->fail[1] = stage;
    for (int i = 0; i < len; i++) L->fail[2 + i] = y[i];
    for (int i = 0; i < 4; i++) L->fail[2 + 2 * MAXN + i] = info[i];
}

int pmdyn_control_loop(const loop_t *L)
{
    const side_t *P = L->plant, *M = L->law->model;
    int n = P->n, m = P->m, na = P->na, n2 = 2 * n;
    double y[2 * MAXN], k1[2 * MAXN], k2[2 * MAXN], k3[2 * MAXN], k4[2 * MAXN], ys[2 * MAXN];
    double u[MAXN], est[MAXN], zero[MAXN], info[8], D[MAXD];
    memset(zero, 0, sizeof zero);
    memset(info, 0, sizeof info);
    memcpy(y, L->y0, (size_t)n2 * sizeof(double));
    memcpy(est, L->y0, (size_t)n * sizeof(double));
    double h = L->dt / L->substeps, h2 = h / 2, h6 = h / 6;
    for (int k = 0; k < L->steps; k++) {
        memcpy(L->Y + (size_t)k * n2, y, (size_t)n2 * sizeof(double));
        double *me = L->meas + (size_t)k * n2;
        if (L->noisy) {
            double l[MAXN], ld[MAXN], lm[MAXN], r[MAXN], dx[MAXN];
            if (kin_eval(P, y, y + n, zero, D, info)) { failed(L, k, 4, y, n2, info); return 4; }
            for (int i = 0; i < na; i++) { l[i] = D[i]; ld[i] = D[na + i]; lm[i] = l[i] + L->noise[(size_t)k * na + i]; }
            for (int it = 0; it < 2; it++) {
                if (kin_eval(M, est, zero, zero, D, info)) { failed(L, k, 2, est, n, info); return 2; }
                for (int i = 0; i < na; i++) r[i] = lm[i] - D[i];
                if (!solve(na, D + 3 * na, r, dx)) { failed(L, k, 5, est, n, info); return 5; }
                for (int i = 0; i < n; i++) est[i] = est[i] + dx[i];
            }
            if (kin_eval(M, est, zero, zero, D, info)) { failed(L, k, 2, est, n, info); return 2; }
            if (!solve(na, D + 3 * na, ld, me + n)) { failed(L, k, 5, est, n, info); return 5; }
            memcpy(me, est, (size_t)n * sizeof(double));
        } else {
            memcpy(me, y, (size_t)n2 * sizeof(double));
        }
        const double *xm = L->meas + (size_t)(k > L->delay ? k - L->delay : 0) * n2;
        /* the step's wall time (CLOCK_MONOTONIC is read without a system call); its CPU time is not measured:
           CLOCK_THREAD_CPUTIME_ID costs a system call of a few microseconds, as long as the step itself */
        double w0 = now(CLOCK_MONOTONIC);
        int code = law_step(L->law, xm, xm + n, L->ref + (size_t)k * 3 * n, u, info);
        L->S[k] = now(CLOCK_MONOTONIC) - w0;
        L->C[k] = NAN;
        if (code) { failed(L, k, 0, xm, n2, info); return code; }
        for (int i = 0; i < m; i++) {
            L->D[(size_t)k * m + i] = u[i];
            if (L->limited) u[i] = u[i] < -L->force_limit ? -L->force_limit : (u[i] > L->force_limit ? L->force_limit : u[i]);
            L->U[(size_t)k * m + i] = u[i];
        }
        for (int s = 0; s < L->substeps; s++) {
            rhs_fn f = (rhs_fn)P->rhs;
            int c;
            if ((c = f(y, u, P->p, P->lim, k1, info))) { failed(L, k, 1, y, n2, info); return 20 + c; }
            for (int i = 0; i < n2; i++) ys[i] = y[i] + h2 * k1[i];
            if ((c = f(ys, u, P->p, P->lim, k2, info))) { failed(L, k, 1, ys, n2, info); return 20 + c; }
            for (int i = 0; i < n2; i++) ys[i] = y[i] + h2 * k2[i];
            if ((c = f(ys, u, P->p, P->lim, k3, info))) { failed(L, k, 1, ys, n2, info); return 20 + c; }
            for (int i = 0; i < n2; i++) ys[i] = y[i] + h * k3[i];
            if ((c = f(ys, u, P->p, P->lim, k4, info))) { failed(L, k, 1, ys, n2, info); return 20 + c; }
            for (int i = 0; i < n2; i++) y[i] = y[i] + h6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
        }
    }
    return 0;
}
"""


def source():
    """The C source of the control library (with the actuator-kinematics numerics it shares with the GSL driver,
    ``kinematics.h``, written in)."""
    shared = resources.files("pmdyn.codegen").joinpath("kinematics.h").read_text()
    return _SOURCE.replace("@MAXN@", str(MAXN)).replace("@MAXK@", str(MAXK)).replace("@KINEMATICS@", shared)


class Side(ctypes.Structure):
    """One model for the library: function pointers, parameter arrays and the kinematics layout."""

    _fields_ = [("rhs", ctypes.c_void_p), ("inv", ctypes.c_void_p), ("kin", ctypes.c_void_p),
                ("p", ctypes.c_void_p), ("lim", ctypes.c_void_p), ("kidx", ctypes.c_void_p),
                ("nk", ctypes.c_int), ("n", ctypes.c_int), ("m", ctypes.c_int), ("na", ctypes.c_int),
                ("ng", ctypes.c_int)]


class Law(ctypes.Structure):
    """A control law: the model (a :class:`Side`), the law's number (:data:`CTC`, :data:`OSC`), the gains and
    the condition limit of the actuator Jacobian."""

    _fields_ = [("model", ctypes.POINTER(Side)), ("law", ctypes.c_int), ("kp", ctypes.c_double),
                ("kv", ctypes.c_double), ("cond_limit", ctypes.c_double)]


class Step(ctypes.Structure):
    """The buffers of one step called from Python."""

    _fields_ = [("law", ctypes.POINTER(Law)), ("x", ctypes.c_void_p), ("xd", ctypes.c_void_p),
                ("ref", ctypes.c_void_p), ("u", ctypes.c_void_p), ("info", ctypes.c_void_p)]


class Loop(ctypes.Structure):
    """The arguments and result arrays of one closed-loop run."""

    _fields_ = [("law", ctypes.POINTER(Law)), ("plant", ctypes.POINTER(Side)),
                ("steps", ctypes.c_int), ("substeps", ctypes.c_int), ("delay", ctypes.c_int),
                ("noisy", ctypes.c_int), ("limited", ctypes.c_int), ("dt", ctypes.c_double),
                ("force_limit", ctypes.c_double)] + [
        (name, ctypes.c_void_p) for name in ("ref", "noise", "y0", "Y", "D", "U", "S", "C", "meas", "fail")]


class ControlLibrary:
    """The loaded control library: ``step(pointer to Step)`` and ``loop(pointer to Loop)`` return a code."""

    def __init__(self, entry: Path, meta: dict):
        self.entry, self.meta = Path(entry), meta
        lib = ctypes.CDLL(str(self.entry / "control.so"))
        self.lib = lib
        self.step = lib.pmdyn_control_step
        self.step.restype, self.step.argtypes = ctypes.c_int, [ctypes.c_void_p]
        self.loop = lib.pmdyn_control_loop
        self.loop.restype, self.loop.argtypes = ctypes.c_int, [ctypes.POINTER(Loop)]
        self.input_map = lib.pmdyn_control_input_map
        self.input_map.restype, self.input_map.argtypes = ctypes.c_int, [ctypes.c_void_p] * 5


_LIBRARY = []


def library():
    """The compiled control library (built once and cached by the hash of its source), or None without a C
    compiler."""
    if _LIBRARY:
        return _LIBRARY[0]
    cc = compiler()
    if cc is None:
        return None
    src = source()
    key = keys.key("control", [src], generators=(__name__,), cc=cc, flags=CFLAGS)

    def build(tmp: Path):
        (tmp / "control.c").write_text(src)
        compile_c([cc, *CFLAGS, "-o", str(tmp / "control.so"), str(tmp / "control.c"), "-lm"],
                  "the control library")
        return dict(generator=__name__, c_bytes=len(src.encode()))

    try:
        lib = cache.load(key, build, ControlLibrary, "control library")
    except CompilerError:
        return None
    _LIBRARY.append(lib)
    return lib


def address(library_path, name):
    """The address of the function ``name`` of the shared library at ``library_path`` (loaded if needed)."""
    return ctypes.cast(getattr(ctypes.CDLL(str(library_path)), name), ctypes.c_void_p).value
