/* Generic numerics on a generated actuator-kinematics kernel, shared by the control library
 * (pmdyn.codegen.control) and the GSL driver's ECS -> actuator right-hand side (actuated.c): the kernel's flat
 * outputs scattered into a dense buffer, a Gauss-Jordan inverse with its 1-norm condition number, a linear solve,
 * and the Newton update that the driver's two root trackers share (actuated.c, tracked.c).
 * Nothing here is derived from a model: the kernel (x, xd, xdd, lim, p) -> a, ad, add, J = da/dx, guards is
 * reached through its address.
 */
#ifndef PMDYN_KINEMATICS_H
#define PMDYN_KINEMATICS_H
#include <math.h>
#include <string.h>

typedef void (*pmdyn_kin_fn)(const double *x, const double *xd, const double *xdd, const double *lim,
                             const double *p, double *out);

/* the kernel at (x, xd, xdd) into the dense buffer D: a, ad, add (na each), J (na x n, row-major), guards (ng);
   kidx maps flat output k to its slot; returns 0 or the failing guard + 1 (info[0], info[1]: its index, value) */
static int pmdyn_kin_dense(pmdyn_kin_fn kin, const double *p, const double *lim, const int *kidx, int nk, int n,
                           int na, int ng, const double *x, const double *xd, const double *xdd, double *flat,
                           double *D, double *info)
{
    kin(x, xd, xdd, lim, p, flat);
    int size = 3 * na + na * n + ng;
    memset(D, 0, (size_t)size * sizeof(double));
    for (int k = 0; k < nk; k++) D[kidx[k]] = flat[k];
    const double *g = D + 3 * na + na * n;
    for (int i = 0; i < ng; i++)
        if (!(g[i] > 0.0)) { info[0] = i; info[1] = g[i]; return i + 1; }
    return 0;
}

/* inverse of the s x s matrix A by Gauss-Jordan with partial pivoting; returns the 1-norm condition number
   (INFINITY if singular), as pmdyn.numerics.condition_number */
static double pmdyn_invert(int s, const double *A, double *Ai)
{
    int w = 2 * s;
    double W[s * w];
    for (int i = 0; i < s; i++)
        for (int j = 0; j < s; j++) { W[i * w + j] = A[i * s + j]; W[i * w + s + j] = (i == j) ? 1.0 : 0.0; }
    for (int k = 0; k < s; k++) {
        int piv = k;
        for (int i = k + 1; i < s; i++)
            if (fabs(W[i * w + k]) > fabs(W[piv * w + k])) piv = i;
        if (W[piv * w + k] == 0.0 || !isfinite(W[piv * w + k])) return INFINITY;
        if (piv != k)
            for (int j = 0; j < w; j++) { double t = W[k * w + j]; W[k * w + j] = W[piv * w + j]; W[piv * w + j] = t; }
        double d = W[k * w + k];
        for (int j = 0; j < w; j++) W[k * w + j] /= d;
        for (int i = 0; i < s; i++) {
            if (i == k) continue;
            double f = W[i * w + k];
            if (f != 0.0)
                for (int j = 0; j < w; j++) W[i * w + j] -= f * W[k * w + j];
        }
    }
    double na = 0.0, ni = 0.0;
    for (int j = 0; j < s; j++) {
        double ca = 0.0, ci = 0.0;
        for (int i = 0; i < s; i++) { ca += fabs(A[i * s + j]); ci += fabs(W[i * w + s + j]); Ai[i * s + j] = W[i * w + s + j]; }
        if (ca > na) na = ca;
        if (ci > ni) ni = ci;
    }
    double c = na * ni;
    return isfinite(c) ? c : INFINITY;
}

/* one Newton update z -= A r, A (rows x cols, row-major), of the entries z[idx[i]] (idx NULL: z[i]), the step
   kept in step (rows); returns 1 when the step is below 1e-15 of the largest |z| (at least 1): converged */
static int pmdyn_newton_update(int rows, int cols, const double *A, const double *r, double *z, const int *idx,
                               double *step)
{
    double smax = 0.0, zmax = 1.0;
    for (int i = 0; i < rows; i++) {
        double s = 0.0;
        for (int j = 0; j < cols; j++) s += A[i * cols + j] * r[j];
        step[i] = s;
    }
    for (int i = 0; i < rows; i++) {
        double *zi = idx != NULL ? &z[idx[i]] : &z[i];
        *zi -= step[i];
        smax = fmax(smax, fabs(step[i]));
        zmax = fmax(zmax, fabs(*zi));
    }
    return smax <= 1e-15 * zmax;
}

/* z = A^-1 r by Gaussian elimination with partial pivoting; 0 if singular */
static int pmdyn_solve(int s, const double *A, const double *r, double *z)
{
    int w = s + 1;
    double W[s * w];
    for (int i = 0; i < s; i++) { for (int j = 0; j < s; j++) W[i * w + j] = A[i * s + j]; W[i * w + s] = r[i]; }
    for (int k = 0; k < s; k++) {
        int piv = k;
        for (int i = k + 1; i < s; i++)
            if (fabs(W[i * w + k]) > fabs(W[piv * w + k])) piv = i;
        if (W[piv * w + k] == 0.0 || !isfinite(W[piv * w + k])) return 0;
        if (piv != k)
            for (int j = k; j < w; j++) { double t = W[k * w + j]; W[k * w + j] = W[piv * w + j]; W[piv * w + j] = t; }
        for (int i = k + 1; i < s; i++) {
            double f = W[i * w + k] / W[k * w + k];
            if (f != 0.0)
                for (int j = k; j < w; j++) W[i * w + j] -= f * W[k * w + j];
        }
    }
    for (int i = s - 1; i >= 0; i--) {
        double t = W[i * w + s];
        for (int j = i + 1; j < s; j++) t -= W[i * w + j] * z[j];
        z[i] = t / W[i * w + i];
    }
    return 1;
}
#endif
