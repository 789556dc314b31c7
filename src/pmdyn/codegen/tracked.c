/* A right-hand side with Newton-Raphson root tracking of the dependent coordinates, around a model's generated
 * constraint and dynamics kernels (pmdyn.codegen.driver): the ECS mapped to actuator space in C.
 *
 * Generic numerics only (Newton, dense Gauss-Jordan inverses, the projection onto the independent coordinates,
 * a Cholesky solve); every model expression comes from the kernels, reached through their addresses, with their
 * sparse layouts as index tables. The numpy path (pmdyn.formulations.extended.ActuatorSpace) is the reference.
 */
#include <math.h>
#include <string.h>
#include "kinematics.h"

typedef void (*pmdyn_k2)(const double *a, const double *b, double *out);
typedef void (*pmdyn_k4)(const double *a, const double *b, const double *c, const double *d, double *out);

/* failure codes (info[0..3] give the context) */
#define TR_DIVERGED 1      /* Newton's residual is not finite */
#define TR_NEWTON_SINGULAR 2   /* J_eta,y singular during Newton (condition number > limit) */
#define TR_NOT_CONVERGED 3
#define TR_NOT_SPD 4

typedef struct {
    int n, k, na;                       /* coordinates, constraints, independent coordinates (n = k + na) */
    const int *indep, *dep;
    pmdyn_k2 cons;                      /* (q, p) -> eta, J */
    int n_eta; const int *eta_rows; int eta_off;
    int n_J; const int *J_rows, *J_cols; int J_off;
    pmdyn_k4 dyn;                       /* (q, qd, u, p) -> M (upper), h, G, Q, gamma */
    int n_M; const int *M_rows, *M_cols; int M_off;
    int n_h; const int *h_rows; int h_off;
    int n_G; const int *G_rows; int G_off;
    int n_Q; const int *Q_rows; int Q_off;
    int n_g; const int *g_rows; int g_off;
    const double *p, *u;
    double *guess;                      /* k: the tracker's warm start, updated by every successful call */
    double tol, cond_limit; int max_iter;
    double *cflat, *dflat;              /* the kernels' flat outputs */
    double *info;                       /* 4 */
} pmdyn_tracked;

/* inverse of the s x s matrix A by Gauss-Jordan with partial pivoting, eliminating the sparsest columns first (a
   constraint Jacobian's per-leg columns touch a few rows each, so little fills in before the dense ones); returns
   det (0 if singular) */
static double tr_inv(int s, const double *A, double *Ainv)
{
    double W[s * 2 * s];
    int order[s], nnz[s], row_of[s], used[s];
    double det = 1.0;
    for (int i = 0; i < s; i++) {
        used[i] = 0;
        for (int j = 0; j < s; j++) {
            W[i * 2 * s + j] = A[i * s + j];
            W[i * 2 * s + s + j] = (i == j) ? 1.0 : 0.0;
        }
    }
    for (int j = 0; j < s; j++) {       /* columns by ascending number of nonzeros (stable) */
        int c = 0;
        for (int i = 0; i < s; i++) c += A[i * s + j] != 0.0;
        nnz[j] = c;
        int t = j;
        while (t > 0 && nnz[order[t - 1]] > c) { order[t] = order[t - 1]; t--; }
        order[t] = j;
    }
    for (int t = 0; t < s; t++) {
        int c = order[t], piv = -1;
        for (int i = 0; i < s; i++)
            if (!used[i] && (piv < 0 || fabs(W[i * 2 * s + c]) > fabs(W[piv * 2 * s + c]))) piv = i;
        if (piv < 0 || W[piv * 2 * s + c] == 0.0) return 0.0;
        used[piv] = 1;
        row_of[c] = piv;
        double d = W[piv * 2 * s + c];
        det *= d;
        double *rp = W + piv * 2 * s;
        for (int j = 0; j < 2 * s; j++) rp[j] /= d;
        for (int i = 0; i < s; i++) {
            if (i == piv) continue;
            double f = W[i * 2 * s + c];
            if (f != 0.0) {
                double *ri = W + i * 2 * s;
                for (int j = 0; j < 2 * s; j++) ri[j] -= f * rp[j];
            }
        }
    }
    /* the sign of the permutation column -> pivot row */
    int seen[s];
    for (int i = 0; i < s; i++) seen[i] = 0;
    for (int i = 0; i < s; i++) {
        if (seen[i]) continue;
        int len = 0;
        for (int j = i; !seen[j]; j = row_of[j]) { seen[j] = 1; len++; }
        if (len % 2 == 0) det = -det;
    }
    for (int c = 0; c < s; c++)
        for (int j = 0; j < s; j++) Ainv[c * s + j] = W[row_of[c] * 2 * s + s + j];
    return det;
}

/* the 1-norm (largest column sum), as pmdyn.numerics.condition_number uses */
static double tr_norm1(int s, const double *A)
{
    double m = 0.0;
    for (int j = 0; j < s; j++) {
        double c = 0.0;
        for (int i = 0; i < s; i++) c += fabs(A[i * s + j]);
        if (c > m) m = c;
    }
    return m;
}

/* eta (k) and J (k x n, dense) at q */
static void tr_constraints(const pmdyn_tracked *m, const double *q, double *eta, double *J)
{
    m->cons(q, m->p, m->cflat);
    memset(eta, 0, (size_t)m->k * sizeof(double));
    for (int j = 0; j < m->n_eta; j++) eta[m->eta_rows[j]] = m->cflat[m->eta_off + j];
    if (J != NULL) {
        memset(J, 0, (size_t)m->k * m->n * sizeof(double));
        for (int j = 0; j < m->n_J; j++) J[m->J_rows[j] * m->n + m->J_cols[j]] = m->cflat[m->J_off + j];
    }
}

/* J_eta,y of J and its inverse; returns the condition number (inf if singular), det in *det */
static double tr_dep_inverse(const pmdyn_tracked *m, const double *J, double *Jy, double *Jyinv, double *det)
{
    int k = m->k;
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++) Jy[i * k + j] = J[i * m->n + m->dep[j]];
    *det = tr_inv(k, Jy, Jyinv);
    return (*det == 0.0) ? INFINITY : tr_norm1(k, Jy) * tr_norm1(k, Jyinv);
}

/* q at the independent coordinates x by Newton from the guess (pmdyn.kinematics.tracking.newton); leaves J at
   q and the inverse of its dependent block in J, Jyinv; returns 0 or a code */
static int tr_configuration(pmdyn_tracked *m, const double *x, double *q, double *J, double *Jy, double *Jyinv)
{
    int n = m->n, k = m->k;
    double eta[k], step[k], det;
    for (int i = 0; i < m->na; i++) q[m->indep[i]] = x[i];
    for (int i = 0; i < k; i++) q[m->dep[i]] = m->guess[i];
    int converged = 0, fresh = 1;
    for (int it = 0; it <= m->max_iter; it++) {
        tr_constraints(m, q, eta, J);
        double err = 0.0;
        for (int i = 0; i < k; i++) err = fmax(err, fabs(eta[i]));
        for (int i = 0; i < k; i++)
            if (!isfinite(eta[i])) { m->info[0] = it; m->info[1] = eta[i]; return TR_DIVERGED; }
        double cond = tr_dep_inverse(m, J, Jy, Jyinv, &det);
        if (!(cond <= m->cond_limit)) { m->info[0] = it; m->info[1] = cond; m->info[2] = det; return TR_NEWTON_SINGULAR; }
        if (err <= m->tol) { converged = 1; break; }
        if (pmdyn_newton_update(k, k, Jyinv, eta, q, m->dep, step)) { converged = 1; fresh = 0; break; }
    }
    if (!converged) { m->info[0] = m->max_iter; return TR_NOT_CONVERGED; }
    if (!fresh) {                       /* J at the last update (the numpy path evaluates it there too) */
        tr_constraints(m, q, eta, J);
        double cond = tr_dep_inverse(m, J, Jy, Jyinv, &det);
        if (!(cond <= m->cond_limit)) { m->info[0] = -1; m->info[1] = cond; m->info[2] = det; return TR_NEWTON_SINGULAR; }
    }
    for (int i = 0; i < k; i++) m->guess[i] = q[m->dep[i]];
    return 0;
}

/* qd = S xd, S = [I; -J_y^-1 J_x] (n x na) */
static void tr_basis(const pmdyn_tracked *m, const double *J, const double *Jyinv, double *S)
{
    int n = m->n, k = m->k, na = m->na;
    memset(S, 0, (size_t)n * na * sizeof(double));
    for (int a = 0; a < na; a++) S[m->indep[a] * na + a] = 1.0;
    for (int i = 0; i < k; i++)
        for (int a = 0; a < na; a++) {
            double s = 0.0;
            for (int j = 0; j < k; j++) s += Jyinv[i * k + j] * J[j * n + m->indep[a]];
            S[m->dep[i] * na + a] = -s;
        }
}

/* Cholesky L L^T of the s x s matrix A in place (lower); returns -1 or the failing column */
static int tr_cholesky(int s, double *A)
{
    for (int j = 0; j < s; j++) {
        double d = A[j * s + j];
        for (int l = 0; l < j; l++) d -= A[j * s + l] * A[j * s + l];
        if (!(d > 0.0)) { A[j * s + j] = d; return j; }   /* the failing pivot, for the caller's info */
        d = sqrt(d);
        A[j * s + j] = d;
        for (int i = j + 1; i < s; i++) {
            double v = A[i * s + j];
            for (int l = 0; l < j; l++) v -= A[i * s + l] * A[j * s + l];
            A[i * s + j] = v / d;
        }
    }
    return -1;
}

/* x = (L L^T)^-1 b in place */
static void tr_chol_solve(int s, const double *L, double *x)
{
    for (int i = 0; i < s; i++) {
        double v = x[i];
        for (int l = 0; l < i; l++) v -= L[i * s + l] * x[l];
        x[i] = v / L[i * s + i];
    }
    for (int i = s - 1; i >= 0; i--) {
        double v = x[i];
        for (int l = i + 1; l < s; l++) v -= L[l * s + i] * x[l];
        x[i] = v / L[i * s + i];
    }
}

/* the dense M (both triangles) and f = Q - h - G from the dynamics kernel's stored nonzeros */
static void tr_assemble(const pmdyn_tracked *m, double *M, double *f)
{
    int n = m->n;
    memset(M, 0, (size_t)n * n * sizeof(double));
    memset(f, 0, (size_t)n * sizeof(double));
    for (int j = 0; j < m->n_M; j++) {
        double v = m->dflat[m->M_off + j];
        M[m->M_rows[j] * n + m->M_cols[j]] = v;
        M[m->M_cols[j] * n + m->M_rows[j]] = v;
    }
    for (int j = 0; j < m->n_Q; j++) f[m->Q_rows[j]] += m->dflat[m->Q_off + j];
    for (int j = 0; j < m->n_h; j++) f[m->h_rows[j]] -= m->dflat[m->h_off + j];
    for (int j = 0; j < m->n_G; j++) f[m->G_rows[j]] -= m->dflat[m->G_off + j];
}

/* with qdd = S a + c: f -= M c, then the reduced system A a = b with A = S^T M S, b = S^T f */
static void tr_project(int n, int na, const double *M, const double *S, const double *c, double *f, double *A,
                       double *b)
{
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int j = 0; j < n; j++) s += M[i * n + j] * c[j];
        f[i] -= s;
    }
    double MS[n * na];
    for (int i = 0; i < n; i++)
        for (int a = 0; a < na; a++) {
            double s = 0.0;
            for (int j = 0; j < n; j++) s += M[i * n + j] * S[j * na + a];
            MS[i * na + a] = s;
        }
    for (int a = 0; a < na; a++) {
        for (int bb = a; bb < na; bb++) {
            double s = 0.0;
            for (int i = 0; i < n; i++) s += S[i * na + a] * MS[i * na + bb];
            A[a * na + bb] = s; A[bb * na + a] = s;
        }
        double s = 0.0;
        for (int i = 0; i < n; i++) s += S[i * na + a] * f[i];
        b[a] = s;
    }
}

/* dy = (xd, xdd) at y = (x, xd) */
int pmdyn_tracked_rhs(const double *y, double *dy, double *ctx)
{
    pmdyn_tracked *m = (pmdyn_tracked *)ctx;
    int n = m->n, k = m->k, na = m->na;
    double q[n], qd[n], J[k * n], Jy[k * k], Jyinv[k * k], S[n * na];
    int code = tr_configuration(m, y, q, J, Jy, Jyinv);
    if (code) return code;
    tr_basis(m, J, Jyinv, S);
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int a = 0; a < na; a++) s += S[i * na + a] * y[na + a];
        qd[i] = s;
    }
    m->dyn(q, qd, m->u, m->p, m->dflat);
    double M[n * n], f[n], gam[k], c[n];
    tr_assemble(m, M, f);
    memset(gam, 0, sizeof gam); memset(c, 0, sizeof c);
    for (int j = 0; j < m->n_g; j++) gam[m->g_rows[j]] = m->dflat[m->g_off + j];
    for (int i = 0; i < k; i++) {       /* c = [0; -J_y^-1 gamma] */
        double s = 0.0;
        for (int j = 0; j < k; j++) s += Jyinv[i * k + j] * gam[j];
        c[m->dep[i]] = -s;
    }
    double A[na * na], b[na];
    tr_project(n, na, M, S, c, f, A, b);
    int bad = tr_cholesky(na, A);
    if (bad >= 0) { m->info[0] = bad; m->info[1] = A[bad * na + bad]; return TR_NOT_SPD; }
    tr_chol_solve(na, A, b);
    for (int i = 0; i < na; i++) dy[na + i] = b[i];
    for (int i = 0; i < na; i++) dy[i] = y[na + i];
    return 0;
}

/* the coordinates and rates (q, qd: 2n) at x, xd for the driver's samples (a four-input kernel's signature, the
   context in place of the parameters); a failure leaves NaN, which fails the sample's guard */
void pmdyn_tracked_coordinates(const double *x, const double *xd, const double *ctx, const double *unused,
                               double *out)
{
    pmdyn_tracked *m = (pmdyn_tracked *)ctx;
    int n = m->n, k = m->k, na = m->na;
    double J[k * n], Jy[k * k], Jyinv[k * k], S[n * na];
    (void)unused;
    if (tr_configuration(m, x, out, J, Jy, Jyinv)) {
        for (int i = 0; i < 2 * n + 1; i++) out[i] = NAN;
        return;
    }
    tr_basis(m, J, Jyinv, S);
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int a = 0; a < na; a++) s += S[i * na + a] * xd[a];
        out[n + i] = s;
    }
    out[2 * n] = 1.0;                   /* the guard: positive when the tracking succeeded */
}

/* ---- the configuration space: state (q, qd), forward dynamics with Lagrange multipliers (no stabilisation) ----
   M qdd = f + J^T lambda, J qdd = -gamma: qdd = M^-1 f + M^-1 J^T lambda, lambda = -A^-1 (gamma + J M^-1 f) with
   A = J M^-1 J^T (pmdyn.formulations.constrained.multipliers); na = n in the context */
#define TR_M_NOT_SPD 5
#define TR_A_SINGULAR 6

int pmdyn_multipliers_rhs(const double *y, double *dy, double *ctx)
{
    pmdyn_tracked *m = (pmdyn_tracked *)ctx;
    int n = m->n, k = m->k;
    const double *q = y, *qd = y + n;
    double eta[k > 0 ? k : 1], J[k * n + 1];
    tr_constraints(m, q, eta, J);
    m->dyn(q, qd, m->u, m->p, m->dflat);
    double M[n * n], f[n], gam[k + 1];
    tr_assemble(m, M, f);
    memset(gam, 0, sizeof gam);
    for (int j = 0; j < m->n_g; j++) gam[m->g_rows[j]] = m->dflat[m->g_off + j];
    int bad = tr_cholesky(n, M);
    if (bad >= 0) { m->info[0] = bad; return TR_M_NOT_SPD; }
    double Mf[n], MJ[n * (k + 1)], col[n];
    memcpy(Mf, f, sizeof Mf);
    tr_chol_solve(n, M, Mf);
    for (int c = 0; c < k; c++) {       /* M^-1 J^T, column by column */
        for (int i = 0; i < n; i++) col[i] = J[c * n + i];
        tr_chol_solve(n, M, col);
        for (int i = 0; i < n; i++) MJ[i * k + c] = col[i];
    }
    double A[k * k + 1], Ai[k * k + 1], r[k + 1], lam[k + 1];
    for (int a = 0; a < k; a++)
        for (int b = 0; b < k; b++) {
            double s = 0.0;
            for (int i = 0; i < n; i++) s += J[a * n + i] * MJ[i * k + b];
            A[a * k + b] = s;
        }
    if (k > 0) {
        double det = tr_inv(k, A, Ai);
        double cond = (det == 0.0) ? INFINITY : tr_norm1(k, A) * tr_norm1(k, Ai);
        if (!(cond <= m->cond_limit)) { m->info[0] = -1; m->info[1] = cond; m->info[2] = det; return TR_A_SINGULAR; }
    }
    for (int a = 0; a < k; a++) {
        double s = gam[a];
        for (int i = 0; i < n; i++) s += J[a * n + i] * Mf[i];
        r[a] = s;
    }
    for (int a = 0; a < k; a++) {
        double s = 0.0;
        for (int b = 0; b < k; b++) s += Ai[a * k + b] * r[b];
        lam[a] = -s;
    }
    for (int i = 0; i < n; i++) {
        double s = Mf[i];
        for (int c = 0; c < k; c++) s += MJ[i * k + c] * lam[c];
        dy[n + i] = s;
        dy[i] = qd[i];
    }
    return 0;
}

/* (q, qd) = (x, xd) for the driver's samples of a state that is (q, qd) itself; the guard entry is 1 */
void pmdyn_identity_coordinates(const double *x, const double *xd, const double *ctx, const double *unused,
                                double *out)
{
    const pmdyn_tracked *m = (const pmdyn_tracked *)ctx;
    (void)unused;
    memcpy(out, x, (size_t)m->n * sizeof(double));
    memcpy(out + m->n, xd, (size_t)m->n * sizeof(double));
    out[2 * m->n] = 1.0;
}

/* ---- a closed-form map to the coordinates: state (x, xd); a generated map kernel (x, xd, p, lim) gives q, the
   Jacobian S = dq/dx (n x na) and the bias c = (dS/dt) xd (so qdd = S xdd + c) and the map's guards; then the
   dynamics kernel and M_x xdd = S^T (f - M c), M_x = S^T M S (the classical task space) ---- */
#define TR_GUARD 7

typedef struct {
    pmdyn_tracked base;                 /* n, na, the dynamics kernel and its layout, p, u, info, dflat */
    pmdyn_k4 map; const double *lim; int n_map; const int *map_dst; double *map_flat;
} pmdyn_mapped;

/* q (n), S (n x na), c (n) into qSc (zeroed first); returns -1 or the failed guard */
static int tr_map(const pmdyn_mapped *m, const double *x, const double *xd, double *qSc)
{
    int n = m->base.n, na = m->base.na;
    m->map(x, xd, m->base.p, m->lim, m->map_flat);
    memset(qSc, 0, (size_t)(n + n * na + n) * sizeof(double));
    for (int j = 0; j < m->n_map; j++) {
        int d = m->map_dst[j];
        if (d >= 0) qSc[d] = m->map_flat[j];
        else if (!(m->map_flat[j] > 0.0)) return -1 - d;
    }
    return -1;
}

int pmdyn_mapped_rhs(const double *y, double *dy, double *ctx)
{
    pmdyn_mapped *mm = (pmdyn_mapped *)ctx;
    pmdyn_tracked *m = &mm->base;
    int n = m->n, na = m->na;
    double qSc[n + n * na + n], qd[n];
    int g = tr_map(mm, y, y + na, qSc);
    if (g >= 0) { m->info[0] = g; return TR_GUARD; }
    const double *q = qSc, *S = qSc + n, *c = qSc + n + n * na;
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int a = 0; a < na; a++) s += S[i * na + a] * y[na + a];
        qd[i] = s;
    }
    m->dyn(q, qd, m->u, m->p, m->dflat);
    double M[n * n], f[n], A[na * na], b[na];
    tr_assemble(m, M, f);
    tr_project(n, na, M, S, c, f, A, b);
    int bad = tr_cholesky(na, A);
    if (bad >= 0) { m->info[0] = bad; return TR_NOT_SPD; }
    tr_chol_solve(na, A, b);
    for (int i = 0; i < na; i++) { dy[i] = y[na + i]; dy[na + i] = b[i]; }
    return 0;
}

/* (q, qd = S xd) at (x, xd) for the driver's samples; the guard entry is 1, or -1 where the map is not valid */
void pmdyn_mapped_coordinates(const double *x, const double *xd, const double *ctx, const double *unused,
                              double *out)
{
    const pmdyn_mapped *mm = (const pmdyn_mapped *)ctx;
    int n = mm->base.n, na = mm->base.na;
    double qSc[n + n * na + n];
    (void)unused;
    int g = tr_map(mm, x, xd, qSc);
    memcpy(out, qSc, (size_t)n * sizeof(double));
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int a = 0; a < na; a++) s += qSc[n + i * na + a] * xd[a];
        out[n + i] = s;
    }
    out[2 * n] = g >= 0 ? -1.0 : 1.0;
}
