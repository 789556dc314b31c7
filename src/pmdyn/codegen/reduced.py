"""One compiled function for the whole right-hand side of a mechanism reduced to independent coordinates.

The dynamics kernel of :mod:`pmdyn.codegen.model` gives M, h, G, Q, J and gamma in the full coordinates q;
mapping them to the independent coordinates x (thesis Eq. 5.6) in numpy costs some twenty small array
operations per call, an order of magnitude more than the kernel itself. This module generates one C
translation unit that does the whole right-hand side in a single foreign call:

1. the dependent coordinates from a closed-form map ``y = y(x)`` (e.g. the SRSPM's inverse kinematics),
   generated from its symbolic expressions like any kernel, with *guards* (expressions that must be
   positive where the map is valid);
2. the constraint Jacobian J at the numeric q = (x, y(x)) from the model's own constraint kernel and, per block
   of the dependent part J_y (found from the sparsity pattern, e.g. one 3x3 block per leg), its inverse with an
   infinity-norm condition check;
3. S = [I; -J_y^-1 J_x], qdot = S xdot, then M, h, G, Q and gamma at (q, qdot) from the model's own dynamics
   kernel;
4. c = [0; -J_y^-1 gamma], M_x = S^T M S, b_x = S^T (Q - h - G - M c), a Cholesky factorisation of M_x
   and the solve for xddot.

Only the map is generated here: the model's kernels, generated once for every formulation of the model, are
called through function pointers bound when the library is loaded. Substituting the closed form into the model's
expressions instead (so that e.g. sin(atan2(a, b)) becomes a / sqrt(a^2 + b^2)) saves the trigonometric calls but
makes a kernel several times larger to generate and to compile. The inverse dynamics (from the symbolic system of
:mod:`pmdyn.symbolic.inverse`) is a library of its own, generated when it is first used: a simulation does not
need it.

The model expressions come only from generated kernels; what this module writes itself is generic dense linear
algebra with the kernels' sparsity patterns as index tables. Failures return a code that the Python side turns into the error of the
numpy path (:class:`ReducedKernel` documents them). The numpy path stays the reference the tests
compare with.
"""

from __future__ import annotations

import ctypes
import os
import time
from pathlib import Path

import numpy as np
from ..lazy import sympy as sp

from . import cache, keys
from ..errors import CompilerError
from .kernel import CFLAGS, LOWERING, Kernel, compile_c, compiler, compiler_failed, lower
from .progress import stage

# the driver's loops have compile-time bounds (the sizes are #defines): unrolled they run ~1.3x faster (measured)
DRIVER_FLAGS = ("-funroll-loops",)

# return codes of the generated functions
OK, GUARD, BLOCK_SINGULAR, NOT_SPD, FORCE_MAP_SINGULAR = 0, 1, 2, 3, 4


def _ints(name, values):
    values = [int(v) for v in np.ravel(values)]
    return f"static const int {name}[{max(len(values), 1)}] = {{{', '.join(map(str, values)) or '0'}}};"


_LINALG = r"""
#include <math.h>
#include <string.h>

/* inverse of the s x s matrix A (row-major) by Gauss-Jordan with partial pivoting; returns det (0 if singular) */
static double inv_small(int s, const double *A, double *Ainv)
{
    double W[2 * MAXS * MAXS];
    double det = 1.0;
    for (int i = 0; i < s; i++)
        for (int j = 0; j < s; j++) {
            W[i * 2 * s + j] = A[i * s + j];
            W[i * 2 * s + s + j] = (i == j) ? 1.0 : 0.0;
        }
    for (int k = 0; k < s; k++) {
        int piv = k;
        for (int i = k + 1; i < s; i++)
            if (fabs(W[i * 2 * s + k]) > fabs(W[piv * 2 * s + k])) piv = i;
        if (W[piv * 2 * s + k] == 0.0) return 0.0;
        if (piv != k) {
            det = -det;
            for (int j = 0; j < 2 * s; j++) {
                double t = W[k * 2 * s + j]; W[k * 2 * s + j] = W[piv * 2 * s + j]; W[piv * 2 * s + j] = t;
            }
        }
        double d = W[k * 2 * s + k];
        det *= d;
        for (int j = 0; j < 2 * s; j++) W[k * 2 * s + j] /= d;
        for (int i = 0; i < s; i++) {
            if (i == k) continue;
            double f = W[i * 2 * s + k];
            if (f != 0.0)
                for (int j = 0; j < 2 * s; j++) W[i * 2 * s + j] -= f * W[k * 2 * s + j];
        }
    }
    for (int i = 0; i < s; i++)
        for (int j = 0; j < s; j++) Ainv[i * s + j] = W[i * 2 * s + s + j];
    return det;
}

/* the 3 x 3 case (one block per leg of a 6-UPS platform) by the adjugate: 6x cheaper than Gauss-Jordan */
static double inv3(const double *A, double *Ai)
{
    double c00 = A[4] * A[8] - A[5] * A[7], c01 = A[5] * A[6] - A[3] * A[8], c02 = A[3] * A[7] - A[4] * A[6];
    double det = A[0] * c00 + A[1] * c01 + A[2] * c02;
    if (det == 0.0) return 0.0;
    double r = 1.0 / det;
    Ai[0] = c00 * r; Ai[1] = (A[2] * A[7] - A[1] * A[8]) * r; Ai[2] = (A[1] * A[5] - A[2] * A[4]) * r;
    Ai[3] = c01 * r; Ai[4] = (A[0] * A[8] - A[2] * A[6]) * r; Ai[5] = (A[2] * A[3] - A[0] * A[5]) * r;
    Ai[6] = c02 * r; Ai[7] = (A[1] * A[6] - A[0] * A[7]) * r; Ai[8] = (A[0] * A[4] - A[1] * A[3]) * r;
    return det;
}

static double norm_inf(int s, const double *A)
{
    double m = 0.0;
    for (int i = 0; i < s; i++) {
        double r = 0.0;
        for (int j = 0; j < s; j++) r += fabs(A[i * s + j]);
        if (r > m) m = r;
    }
    return m;
}

"""

_DRIVER = r"""
/* --- generic reduction to independent coordinates (pmdyn.codegen.reduced) --- */

void @MAP@(const double *restrict x, const double *restrict p, const double *restrict lim, double *restrict out);

/* the model's own compiled kernels (pmdyn.codegen.model), bound once per process by @NAME@_bind: the dynamics
   (q, qd, u, p) -> M, h, G, Q, gamma and the constraints (q, p) -> eta, J */
typedef void (*dynamics_fn)(const double *, const double *, const double *, const double *, double *);
typedef void (*constraints_fn)(const double *, const double *, double *);
static dynamics_fn dynamics_kernel;
static constraints_fn constraints_kernel;

void @NAME@_bind(void *dynamics, void *constraints)
{
    dynamics_kernel = (dynamics_fn)dynamics;
    constraints_kernel = (constraints_fn)constraints;
}

@LINALG@/* state shared by the right-hand side and the inverse dynamics */
typedef struct {
    double qd[N], S[N * NX], c[N], Mv[NM], h[N], G[N], Q[N];   /* M kept sparse: its NM stored entries */
} reduced_t;

/* v += M w for the sparse symmetric M (upper entries m_rows <= m_cols) */
static void m_times_add(const reduced_t *r, const double *w, double *v)
{
    for (int k = 0; k < NM; k++) {
        int i = m_rows[k], j = m_cols[k];
        v[i] += r->Mv[k] * w[j];
        if (i != j) v[j] += r->Mv[k] * w[i];
    }
}

/* steps 1-4 up to the bias c; returns a code, fills info on failure */
static int prepare(const double *y, const double *u, const double *p, const double *lim, reduced_t *r,
                   double *info)
{
    double mo[NMAP_OUT], co[NCON_OUT], dy[NDYN_OUT], q[N];
    double J[K * N];
    double Binv[NB][BS * BS];
    @MAP@(y, p, lim, mo);
    for (int g = 0; g < NGUARD; g++)
        if (!(mo[guard_off + g] > 0.0)) { info[0] = g; return GUARD_CODE; }

    /* q = (x, y(x)) numerically, then J_eta at q from the model's constraint kernel */
    memset(q, 0, sizeof q);
    for (int i = 0; i < NX; i++) q[indep[i]] = y[i];
    for (int k = 0; k < NDEP; k++) q[dep_rows[k]] = mo[dep_off + k];
    constraints_kernel(q, p, co);
    memset(J, 0, sizeof J);
    for (int k = 0; k < NJ; k++) J[jc_rows[k] * N + jc_cols[k]] = co[jc_off + k];

    /* per-block inverses of J_y with their condition numbers */
    double worst = 0.0; int worst_b = -1;
    for (int b = 0; b < NB; b++) {
        double B[BS * BS];
        for (int i = 0; i < BS; i++)
            for (int j = 0; j < BS; j++) B[i * BS + j] = J[blk_rows[b * BS + i] * N + blk_cols[b * BS + j]];
#if BS == 3
        double det = inv3(B, Binv[b]);
#else
        double det = inv_small(BS, B, Binv[b]);
#endif
        double cond = (det == 0.0) ? INFINITY : norm_inf(BS, B) * norm_inf(BS, Binv[b]);
        if (!(cond <= worst) ) { worst = cond; worst_b = b; }
        if (!(cond <= COND_LIMIT)) { info[0] = b; info[1] = cond; info[2] = det; return BLOCK_CODE; }
    }
    info[1] = worst; info[0] = worst_b;

    /* S = [I; -J_y^-1 J_x] and qd = S xd */
    memset(r->S, 0, sizeof r->S);
    for (int i = 0; i < NX; i++) r->S[indep[i] * NX + i] = 1.0;
    for (int b = 0; b < NB; b++)
        for (int i = 0; i < BS; i++) {
            int qi = blk_cols[b * BS + i];
            for (int j = 0; j < NX; j++) {
                double s = 0.0;
                for (int k = 0; k < BS; k++) s += Binv[b][i * BS + k] * J[blk_rows[b * BS + k] * N + indep[j]];
                r->S[qi * NX + j] = -s;
            }
        }
    for (int i = 0; i < N; i++) {
        double s = 0.0;
        for (int j = 0; j < NX; j++) s += r->S[i * NX + j] * y[NX + j];
        r->qd[i] = s;
    }

    dynamics_kernel(q, r->qd, u, p, dy);
    for (int k = 0; k < NM; k++) r->Mv[k] = dy[m_off + k];
    double gam[K];
    memset(r->h, 0, sizeof r->h); memset(r->G, 0, sizeof r->G); memset(r->Q, 0, sizeof r->Q);
    memset(gam, 0, sizeof gam);
    for (int k = 0; k < NH; k++) r->h[h_rows[k]] = dy[h_off + k];
    for (int k = 0; k < NG; k++) r->G[g_rows[k]] = dy[g_off + k];
    for (int k = 0; k < NQ; k++) r->Q[q_rows[k]] = dy[q_off + k];
    for (int k = 0; k < NGAM; k++) gam[gam_rows[k]] = dy[gam_off + k];

    /* c = [0; -J_y^-1 gamma] */
    memset(r->c, 0, sizeof r->c);
    for (int b = 0; b < NB; b++)
        for (int i = 0; i < BS; i++) {
            double s = 0.0;
            for (int k = 0; k < BS; k++) s += Binv[b][i * BS + k] * gam[blk_rows[b * BS + k]];
            r->c[blk_cols[b * BS + i]] = -s;
        }
    return 0;
}

/* w = S^T v */
static void st_times(const reduced_t *r, const double *v, double *w)
{
    for (int j = 0; j < NX; j++) {
        double s = 0.0;
        for (int i = 0; i < N; i++) s += r->S[i * NX + j] * v[i];
        w[j] = s;
    }
}

/* dy = (xd, xdd) at y = (x, xd) under inputs u; qdd (N, if not NULL): every coordinate's acceleration
   S xdd + c */
static int rhs_qdd(const double *restrict y, const double *restrict u, const double *restrict p,
                   const double *restrict lim, double *restrict out, double *restrict info, double *restrict qdd)
{
    reduced_t r;
    int code = prepare(y, u, p, lim, &r, info);
    if (code) return code;
    /* f = Q - h - G - M c;  MS = M S */
    double f[N], Mc[N], MS[N * NX];
    memset(Mc, 0, sizeof Mc);
    memset(MS, 0, sizeof MS);
    m_times_add(&r, r.c, Mc);
    for (int i = 0; i < N; i++) f[i] = r.Q[i] - r.h[i] - r.G[i] - Mc[i];
    for (int k = 0; k < NM; k++) {
        int i = m_rows[k], j = m_cols[k];
        double v = r.Mv[k];
        for (int a = 0; a < NX; a++) MS[i * NX + a] += v * r.S[j * NX + a];
        if (i != j)
            for (int a = 0; a < NX; a++) MS[j * NX + a] += v * r.S[i * NX + a];
    }
    double A[NX * NX], bx[NX];
    for (int a = 0; a < NX; a++) {
        for (int b = a; b < NX; b++) {
            double s = 0.0;
            for (int i = 0; i < N; i++) s += r.S[i * NX + a] * MS[i * NX + b];
            A[a * NX + b] = s; A[b * NX + a] = s;
        }
    }
    st_times(&r, f, bx);
    /* Cholesky A = L L^T in place (lower triangle) */
    for (int j = 0; j < NX; j++) {
        double d = A[j * NX + j];
        for (int k = 0; k < j; k++) d -= A[j * NX + k] * A[j * NX + k];
        if (!(d > 0.0)) { info[0] = j; info[1] = d; return NOT_SPD_CODE; }
        d = sqrt(d);
        A[j * NX + j] = d;
        for (int i = j + 1; i < NX; i++) {
            double s = A[i * NX + j];
            for (int k = 0; k < j; k++) s -= A[i * NX + k] * A[j * NX + k];
            A[i * NX + j] = s / d;
        }
    }
    double z[NX];
    for (int i = 0; i < NX; i++) {
        double s = bx[i];
        for (int k = 0; k < i; k++) s -= A[i * NX + k] * z[k];
        z[i] = s / A[i * NX + i];
    }
    for (int i = NX - 1; i >= 0; i--) {
        double s = z[i];
        for (int k = i + 1; k < NX; k++) s -= A[k * NX + i] * out[NX + k];
        out[NX + i] = s / A[i * NX + i];
    }
    for (int i = 0; i < NX; i++) out[i] = y[NX + i];
    if (qdd != NULL)
        for (int i = 0; i < N; i++) {
            double s = r.c[i];
            for (int a = 0; a < NX; a++) s += r.S[i * NX + a] * out[NX + a];
            qdd[i] = s;
        }
    return 0;
}

int @NAME@_rhs(const double *restrict y, const double *restrict u, const double *restrict p,
               const double *restrict lim, double *restrict out, double *restrict info)
{
    return rhs_qdd(y, u, p, lim, out, info, NULL);
}

/* the same functions with one context block per caller: p (NP), lim (NLIM), u (NUB), info (4); three or four
   pointer arguments keep the foreign call cheap */
int @NAME@_rhs_ctx(const double *restrict y, double *restrict out, double *restrict ctx)
{
    return @NAME@_rhs(y, ctx + NP + NLIM, ctx, ctx + NP, out, ctx + NP + NLIM + NUB);
}

/* the right-hand side and every coordinate's acceleration qdd (N), e.g. the actuated ones of the ECS mapped to
   actuator space (pmdyn.codegen.driver.Actuated) */
int @NAME@_rhs_qdd_ctx(const double *restrict y, double *restrict out, double *restrict ctx, double *restrict qdd)
{
    return rhs_qdd(y, ctx + NP + NLIM, ctx, ctx + NP, out, ctx + NP + NLIM + NUB, qdd);
}

"""

_INVERSE_DRIVER = r"""
/* --- the inverse dynamics of a reduced model (pmdyn.codegen.reduced) --- */
@LINALG@/* inverse dynamics from the generated system H u = r (pmdyn.symbolic.inverse): out = (Q_x, u), Q_x = -r the
   task-space generalised force S^T (M qdd + h + G), u the inputs (e.g. actuator forces) */
void @ID@(const double *restrict x, const double *restrict xd, const double *restrict xdd, const double *restrict p,
          const double *restrict lim, double *restrict out);

int @NAME@_inverse(const double *restrict y, const double *restrict xdd, const double *restrict p,
                   const double *restrict lim, double *restrict out, double *restrict info)
{
    double o[NID_OUT], H[NX * NX], Hinv[NX * NX];
    @ID@(y, y + NX, xdd, p, lim, o);
    for (int g = 0; g < NGUARD; g++)
        if (!(o[id_guard_off + g] > 0.0)) { info[0] = g; return GUARD_CODE; }
    for (int b = 0; b < NB; b++) {
        double det = o[id_det_off + b];
        if (!(fabs(det) > 0.0) || !isfinite(det)) { info[0] = b; info[1] = INFINITY; info[2] = det; return BLOCK_CODE; }
    }
    memset(H, 0, sizeof H);
    for (int k = 0; k < NID_H; k++) H[id_h_rows[k] * NX + id_h_cols[k]] = o[id_h_off + k];
    double det = inv_small(NX, H, Hinv);
    double cond = (det == 0.0) ? INFINITY : norm_inf(NX, H) * norm_inf(NX, Hinv);
    if (!(cond <= COND_LIMIT)) { info[0] = -1; info[1] = cond; info[2] = det; return FORCE_CODE; }
    double r[NX];
    memset(r, 0, sizeof r);
    for (int k = 0; k < NID_R; k++) r[id_r_rows[k]] = o[id_r_off + k];
    for (int a = 0; a < NX; a++) {
        double s = 0.0;
        for (int b = 0; b < NX; b++) s += Hinv[a * NX + b] * r[b];
        out[a] = -r[a];
        out[NX + a] = s;
    }
    info[1] = cond; info[2] = det;
    return 0;
}

int @NAME@_inverse_ctx(const double *restrict y, const double *restrict xdd, double *restrict out,
                       double *restrict ctx)
{
    return @NAME@_inverse(y, xdd, ctx, ctx + NP, out, ctx + NP + NLIM + NUB);
}
"""


def ops_by_type(low):
    """Operation counts of a lowered kernel (after CSE) by kind: MUL, ADD, SUB, DIV, POW, NEG, functions."""
    counts = {}
    for e in [e for _, e in low["subexprs"]] + list(low.get("results", [])):
        v = sp.count_ops(e, visual=True)
        for term in sp.Add.make_args(v):
            c, sym = term.as_coeff_Mul()
            if sym.is_Symbol:
                counts[sym.name] = counts.get(sym.name, 0) + int(c)
    return counts


_ops_by_type = ops_by_type


def solve_flops(n):
    """Multiplications/divisions and additions of a dense n x n solve by Gaussian elimination (LU and two
    triangular solves): n^3/3 + n^2 - n/3 and n^3/3 + n^2/2 - 5n/6 (Golub & Van Loan)."""
    return dict(mul=round(n ** 3 / 3 + n ** 2 - n / 3), add=round(n ** 3 / 3 + n ** 2 / 2 - 5 * n / 6))


class ReducedKernel:
    """A loaded reduced right-hand side. ``rhs(y, u)`` returns (code, out, info) without raising, so the
    caller (which knows the time and the model) can word the error; see the module's return codes."""

    def __init__(self, entry: Path, meta: dict):
        self.entry, self.meta = Path(entry), meta
        self.nx, self.nu = meta["nx"], meta["nu"]
        self.guards = meta["guards"]
        lib = ctypes.CDLL(str(self.entry / "reduced.so"))
        self._lib = lib
        _bind(lib, self.entry, meta)
        self._rhs = getattr(lib, meta["func"] + "_rhs_ctx")
        #: the address of ``int rhs_qdd(y, out, ctx, qdd)``: the right-hand side and every coordinate's
        #: acceleration (N) into qdd
        self.rhs_qdd_address = ctypes.cast(getattr(lib, meta["func"] + "_rhs_qdd_ctx"), ctypes.c_void_p).value
        self._rhs.restype, self._rhs.argtypes = ctypes.c_int, [ctypes.c_void_p] * 3
        self._inv = None              # the inverse dynamics' library is loaded (or generated) on first use
        self.y = np.zeros(2 * self.nx)
        self.xdd = np.zeros(self.nx)
        self.out = np.zeros(2 * self.nx)
        n_p, n_lim, n_u = meta["np"], meta["nlim"], max(self.nu, 1)
        self.ctx = np.zeros(n_p + n_lim + n_u + 4)       # views below: parameters, limits, inputs, info
        self.p = self.ctx[:n_p]
        self.lim = self.ctx[n_p:n_p + n_lim]
        self.u = self.ctx[n_p + n_lim:n_p + n_lim + n_u]
        self.info = self.ctx[n_p + n_lim + n_u:]
        self._a_rhs = [b.ctypes.data for b in (self.y, self.out, self.ctx)]
        self._a_inv = [b.ctypes.data for b in (self.y, self.xdd, self.out, self.ctx)]
        self._call_rhs = self._rhs
        #: the foreign right-hand side and its argument addresses (y, out, ctx): ``call_rhs(*rhs_arguments)``
        #: is :meth:`rhs` without the copies, for an integrator's inner loop
        self.call_rhs, self.rhs_arguments = self._rhs, self._a_rhs

    def set_parameters(self, p, lim):
        self.p[:] = p
        self.lim[:] = lim

    def rhs(self, y, u=None):
        self.y[:] = y
        if u is not None:
            self.u[:len(u)] = u
        code = self._call_rhs(*self._a_rhs)
        return code, self.out.copy()

    @property
    def has_inverse(self) -> bool:
        """Whether the compiled inverse dynamics is available: generated (or loaded) on the first question; False
        where it was not asked for or its compilation failed (the numpy path runs, as without a compiler)."""
        if self._inv is not None:
            return True
        if not self.meta["has_inverse"]:
            return False
        try:
            self._inv = _inverse(self.meta).function
        except CompilerError as exc:
            cc = compiler()
            if cc is not None:
                compiler_failed(cc, exc, "the numpy path for the inverse dynamics (several times slower)")
            self.meta = dict(self.meta, has_inverse=False)
            return False
        return True

    @property
    def inverse_library(self) -> Path:
        """The path of the inverse dynamics' shared library (``<func>_inverse``, ``<func>_inverse_ctx``), generated
        on first use: a simulation does not need it, so a cold start does not wait for it."""
        return _inverse(self.meta).entry / "inverse.so"

    @property
    def inverse_meta(self) -> dict:
        """The record of the generated inverse dynamics (operation counts, seconds), generated on first use."""
        return _inverse(self.meta).meta

    def inverse(self, y, xdd):
        if self._inv is None:
            self._inv = _inverse(self.meta).function
        self.y[:] = y
        self.xdd[:] = xdd
        code = self._inv(*self._a_inv)
        return code, self.out.copy()


class _InverseLibrary:
    """A loaded inverse-dynamics library of a reduced model."""

    def __init__(self, entry: Path, meta: dict):
        self.entry, self.meta = Path(entry), meta
        self._lib = ctypes.CDLL(str(self.entry / "inverse.so"))
        self.function = getattr(self._lib, meta["func"] + "_inverse_ctx")
        self.function.restype, self.function.argtypes = ctypes.c_int, [ctypes.c_void_p] * 4


#: how to generate an inverse-dynamics library, by its on-disk key: registered by :func:`generate_reduced` (the
#: symbolic system is derived only when the library is built) or by :func:`provide_inverse` (a caller that
#: loaded the right-hand side from the cache and can take the full path); and the loaded ones
_INVERSE_BUILDS: dict = {}
_INVERSE_PROVIDERS: dict = {}
_INVERSES: dict = {}


def provide_inverse(kern: "ReducedKernel", full_path):
    """Say how to get the generator of ``kern``'s inverse dynamics if it is not in the cache: ``full_path()``
    generates the right-hand side again (e.g. :func:`pmdyn.formulations.kernels.task_kernel`), which registers it."""
    key = kern.meta.get("inverse_entry")
    if key is not None:
        _INVERSE_PROVIDERS.setdefault(key, full_path)


def _inverse(meta) -> _InverseLibrary:
    key = meta.get("inverse_entry")
    if key is None:
        raise LookupError(f"the reduced right-hand side {meta['name']!r} has no inverse dynamics")
    lib = _INVERSES.get(key)
    if lib is None:
        lib = cache.load_cached(key, _InverseLibrary)
        if lib is None:
            if key not in _INVERSE_BUILDS and key in _INVERSE_PROVIDERS:
                _INVERSE_PROVIDERS[key]()
            build = _INVERSE_BUILDS.get(key)
            if build is None:
                raise LookupError(f"the inverse dynamics of {meta['name']!r} is not in the cache and this process "
                                  "cannot generate it")
            lib = cache.load(key, build, _InverseLibrary, f"inverse dynamics of {meta['name']!r}")
        _INVERSES[key] = lib
    return lib


#: the loaded libraries of this process by their content key (the on-disk key)
_LOADED: dict = {}
#: the model kernels a reduced library calls, by their on-disk key (registered by :func:`generate_reduced`; others
#: are loaded from the cache), and the libraries of this process already bound to them (path -> those kernels)
_KERNELS: dict = {}
_BOUND: dict = {}


def _model_kernel(key):
    kern = _KERNELS.get(key)
    if kern is None:
        kern = cache.load_cached(key, Kernel)
        if kern is None or kern.address is None:
            raise LookupError(f"the model kernel {key} that this library calls is not in the cache")
        _KERNELS[key] = kern
    return kern


def _bind(lib, entry, meta):
    """Point the library at the model's compiled dynamics and constraint kernels (once per process)."""
    path = str(entry)
    if path in _BOUND:
        return
    dyn, con = _model_kernel(meta["dynamics_kernel"]), _model_kernel(meta["constraints_kernel"])
    fn = getattr(lib, meta["func"] + "_bind")
    fn.restype, fn.argtypes = None, [ctypes.c_void_p, ctypes.c_void_p]
    fn(dyn.address, con.address)
    _BOUND[path] = (dyn, con)            # kept loaded while the library may call them


def generate_reduced(name, key, mapping, guards, x_symbols, p_symbols, lim_symbols, *, q_symbols, u_symbols,
                     dynamics_kernel, constraints_kernel, n, indep, block_rows, block_cols, inverse=None,
                     inverse_key="", cond_limit=1e12, backend=None):
    """Generate (or fetch from the cache) the reduced right-hand side of a model.

    Parameters
    ----------
    mapping : list of (coordinate index in q, sympy expression in x_symbols and p_symbols): the closed-form
        dependent coordinates
    guards : list of (label, expression) that must be positive where the mapping is valid
    q_symbols, u_symbols : the coordinates and the inputs of the model
    dynamics_kernel, constraints_kernel : the model's compiled kernels (:class:`~pmdyn.codegen.kernel.Kernel` of
        :class:`~pmdyn.codegen.model.Model`): the dynamics (q, qd, u, p) -> M, h, G, Q, gamma and the
        constraints (q, p) -> eta, J. The library calls them at the numeric q = (x, y(x)); only the map is
        generated here.
    n : number of coordinates; indep : indices of the independent coordinates (x) in q
    block_rows, block_cols : (nb, s) constraint rows and q indices of the blocks of J_y
    inverse : None or a callable returning (prologue, H, r, dets, xd_symbols, xdd_symbols): the symbolic
        inverse-dynamics system H u = r of :func:`pmdyn.symbolic.inverse.inverse_dynamics_system` (called only
        when the library is generated); the guards are evaluated with it. ``inverse_key`` (part of the cache
        key) is the content key of the derivation that produces it (:mod:`pmdyn.codegen.keys`)
    key : the content key of the model whose kernels these are (its ``Model.key``)

    The library's key (:func:`pmdyn.codegen.keys.key`) is made of all of these: the model's key and its
    kernels' on-disk keys, every value and guard expression, the symbols, the index tables, the condition
    limit, the inverse dynamics' key, this module's and the lowering's source, the compiler and its flags. The
    loaded library is kept per process under the same key; each call returns its own :class:`ReducedKernel`
    (buffers) on it.
    """
    cc = compiler()
    if cc is None or (backend or os.environ.get("PMDYN_BACKEND") or "auto") == "python":
        return None
    if dynamics_kernel.address is None or constraints_kernel.address is None:
        return None                     # the model's kernels are Python: the numpy path runs
    block_rows, block_cols = np.asarray(block_rows), np.asarray(block_cols)
    nb, bs = block_rows.shape
    nx = len(indep)
    nu = len(u_symbols)
    dyn_key, con_key = dynamics_kernel.entry.name, constraints_kernel.entry.name
    full_key = keys.key("reduced", [
        key, name, [[int(i), e] for i, e in mapping], [[g, e] for g, e in guards], list(x_symbols),
        list(p_symbols), list(lim_symbols), list(q_symbols), list(u_symbols), int(n),
        list(map(int, indep)), block_rows.tolist(), block_cols.tolist(), float(cond_limit),
        inverse_key if inverse is not None else None, dyn_key, con_key],
        generators=(__name__, *LOWERING), cc=cc, flags=CFLAGS + DRIVER_FLAGS)
    # the inverse dynamics is its own library, generated on first use (a simulation does not need it)
    inverse_entry = None if inverse is None else keys.key(
        "reduced-inverse", [full_key, inverse_key], generators=(__name__, *LOWERING), cc=cc,
        flags=CFLAGS)
    _KERNELS.setdefault(dyn_key, dynamics_kernel)
    _KERNELS.setdefault(con_key, constraints_kernel)
    func = "pmdyn_" + "".join(ch if ch.isalnum() else "_" for ch in name)
    covered = sorted([int(i) for i, _ in mapping] + list(map(int, indep)))
    if covered != list(range(n)):
        raise ValueError(f"{name}: the closed form and the independent coordinates must give every coordinate "
                         "exactly once")

    def build(tmp: Path):
        t0 = time.perf_counter()
        # the map: the dependent coordinates and the guards, one joint CSE
        outs = [("y", sp.Matrix([e for _, e in mapping]), False),
                ("guard", sp.Matrix([e for _, e in guards]), False)]
        low = lower(f"{name}-map", [("x", x_symbols), ("p", p_symbols), ("lim", lim_symbols)], outs,
                    func + "_map")
        mb = {b.name: b for b in low["blocks"]}
        # every guard must be stored (an identically zero one would be dropped by the sparse layout)
        if mb["guard"].size != len(guards):
            raise ValueError(f"{name}: a guard is identically zero")
        by = mb["y"]
        dep_rows = [int(mapping[int(r)][0]) for r in by.rows]     # q index of each stored value
        bd, bc = dynamics_kernel.blocks, constraints_kernel.blocks
        bM, bh, bG, bQ, bg = (bd[k] for k in ("M", "h", "G", "Q", "gamma"))
        Jc = bc["J"]
        defs = [f"#define N {n}", f"#define K {len(block_rows.ravel())}", f"#define NX {nx}", f"#define NB {nb}",
                f"#define BS {bs}", f"#define MAXS {max(bs, nx)}", f"#define NU {nu}",
                f"#define NMAP_OUT {max(sum(b.size for b in low['blocks']), 1)}",
                f"#define NP {len(p_symbols)}", f"#define NLIM {len(lim_symbols)}", f"#define NUB {max(nu, 1)}",
                f"#define NGUARD {len(guards)}", f"#define NDEP {by.size}",
                f"#define NDYN_OUT {max(dynamics_kernel.n_out, 1)}",
                f"#define NCON_OUT {max(constraints_kernel.n_out, 1)}", f"#define NJ {Jc.size}",
                f"#define NM {bM.size}", f"#define NH {bh.size}",
                f"#define NG {bG.size}", f"#define NQ {bQ.size}", f"#define NGAM {bg.size}",
                f"#define COND_LIMIT {cond_limit!r}",
                f"#define GUARD_CODE {GUARD}", f"#define BLOCK_CODE {BLOCK_SINGULAR}",
                f"#define NOT_SPD_CODE {NOT_SPD}", f"#define FORCE_CODE {FORCE_MAP_SINGULAR}",
                _ints("indep", indep),
                _ints("dep_rows", dep_rows), f"static const int dep_off = {by.offset};",
                _ints("jc_rows", Jc.rows), _ints("jc_cols", Jc.cols), f"static const int jc_off = {Jc.offset};",
                f"static const int guard_off = {mb['guard'].offset};",
                _ints("blk_rows", block_rows), _ints("blk_cols", block_cols),
                _ints("m_rows", bM.rows), _ints("m_cols", bM.cols), f"static const int m_off = {bM.offset};",
                _ints("h_rows", bh.rows), f"static const int h_off = {bh.offset};",
                _ints("g_rows", bG.rows), f"static const int g_off = {bG.offset};",
                _ints("q_rows", bQ.rows), f"static const int q_off = {bQ.offset};",
                _ints("gam_rows", bg.rows), f"static const int gam_off = {bg.offset};"]
        driver = ("/* made by pmdyn.codegen.reduced; do not edit */\n" + "\n".join(defs) + "\n"
                  + _DRIVER.replace("@LINALG@", _LINALG).replace("@MAP@", func + "_map").replace("@NAME@", func))
        (tmp / "map.c").write_text(low["c_src"])
        (tmp / "driver.c").write_text(driver)
        t_gen = time.perf_counter() - t0
        t1 = time.perf_counter()
        sources = [tmp / "driver.c", tmp / "map.c"]
        with stage(f"compiling the reduced right-hand side {name!r}"):
            compile_c([cc, *CFLAGS, *DRIVER_FLAGS, "-o", str(tmp / "reduced.so"), *map(str, sources), "-lm"],
                      f"the reduced right-hand side {name!r}")
        return dict(generator=__name__, name=name, func=func, nx=nx, nu=nu, np=len(p_symbols),
                    nlim=len(lim_symbols), guards=[g for g, _ in guards], has_inverse=inverse is not None,
                    inverse_entry=inverse_entry, dynamics_kernel=dyn_key, constraints_kernel=con_key,
                    map_raw_ops=low["raw_ops"], map_cse_ops=low["cse_ops"],
                    dynamics_cse_ops=dynamics_kernel.meta.get("cse_ops"),
                    constraints_cse_ops=constraints_kernel.meta.get("cse_ops"),
                    map_ops_by_type=ops_by_type(low), c_bytes=len(driver.encode()) + low["c_bytes"],
                    seconds=dict(generate=t_gen, compile=time.perf_counter() - t1))

    def build_inverse(tmp: Path):
        t0 = time.perf_counter()
        prologue, H, r, dets, xd_syms, xdd_syms = inverse()
        if H.shape != (nx, nx):
            raise ValueError(f"{name}: the inverse dynamics needs as many inputs as independent coordinates")
        id_low = lower(f"{name}-inverse", [("x", x_symbols), ("xd", xd_syms), ("xdd", xdd_syms),
                                           ("p", p_symbols), ("lim", lim_symbols)],
                       [("H", H, False), ("r", r, False), ("det", dets, False),
                        ("guard", sp.Matrix([e for _, e in guards]), False)], func + "_id", prologue=prologue)
        ib = {b.name: b for b in id_low["blocks"]}
        if ib["det"].size != nb or ib["guard"].size != len(guards):
            raise ValueError(f"{name}: a block determinant or guard of the inverse dynamics is identically zero")
        defs = [f"#define NX {nx}", f"#define NB {nb}", f"#define MAXS {max(bs, nx)}",
                f"#define NP {len(p_symbols)}", f"#define NLIM {len(lim_symbols)}", f"#define NUB {max(nu, 1)}",
                f"#define NGUARD {len(guards)}", f"#define COND_LIMIT {cond_limit!r}",
                f"#define GUARD_CODE {GUARD}", f"#define BLOCK_CODE {BLOCK_SINGULAR}",
                f"#define FORCE_CODE {FORCE_MAP_SINGULAR}",
                f"#define NID_OUT {sum(b.size for b in id_low['blocks'])}", f"#define NID_H {ib['H'].size}",
                f"#define NID_R {ib['r'].size}",
                _ints("id_h_rows", ib["H"].rows), _ints("id_h_cols", ib["H"].cols),
                f"static const int id_h_off = {ib['H'].offset};",
                _ints("id_r_rows", ib["r"].rows), f"static const int id_r_off = {ib['r'].offset};",
                f"static const int id_det_off = {ib['det'].offset};",
                f"static const int id_guard_off = {ib['guard'].offset};"]
        driver = ("/* made by pmdyn.codegen.reduced; do not edit */\n" + "\n".join(defs) + "\n"
                  + _INVERSE_DRIVER.replace("@LINALG@", _LINALG).replace("@NAME@", func).replace("@ID@", func + "_id"))
        (tmp / "driver.c").write_text(driver)
        (tmp / "inverse.c").write_text(id_low["c_src"])
        t_gen = time.perf_counter() - t0
        t1 = time.perf_counter()
        with stage(f"compiling the inverse dynamics {name!r}"):
            compile_c([cc, *CFLAGS, "-o", str(tmp / "inverse.so"), str(tmp / "driver.c"), str(tmp / "inverse.c"),
                       "-lm"], f"the inverse dynamics {name!r}")
        return dict(generator=__name__, name=name, func=func, inverse_raw_ops=id_low["raw_ops"],
                    inverse_cse_ops=id_low["cse_ops"], inverse_ops_by_type=ops_by_type(id_low),
                    c_bytes=len(driver.encode()) + id_low["c_bytes"],
                    seconds=dict(generate=t_gen, compile=time.perf_counter() - t1))

    if inverse_entry is not None:
        _INVERSE_BUILDS.setdefault(inverse_entry, build_inverse)
    if full_key in _LOADED:          # loaded already (e.g. from the manifest): its inverse can now be generated
        kern = _LOADED[full_key]
        return ReducedKernel(kern.entry, kern.meta)

    try:
        kern = _LOADED[full_key] = cache.load(full_key, build, ReducedKernel, f"reduced right-hand side {name!r}")
        return ReducedKernel(kern.entry, kern.meta)
    except CompilerError as exc:       # the numpy path (same kernels through numpy) runs instead
        compiler_failed(cc, exc, "the numpy path for the reduced right-hand side (several times slower)")
        return None


def load_reduced(key: str):
    """The reduced right-hand side cached under its on-disk ``key`` (a :class:`ReducedKernel` of its own
    buffers), or None if it is not in the cache: the warm path, nothing generated."""
    kern = _LOADED.get(key)
    if kern is None:
        kern = cache.load_cached(key, ReducedKernel)
        if kern is None:
            return None
        _LOADED[key] = kern
    return ReducedKernel(kern.entry, kern.meta)


__all__ = ["generate_reduced", "load_reduced", "ReducedKernel", "OK", "GUARD", "BLOCK_SINGULAR", "NOT_SPD", "FORCE_MAP_SINGULAR",
           "Kernel"]
