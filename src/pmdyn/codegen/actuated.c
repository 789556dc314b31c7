/* The ECS mapped to actuator space in C by the per-leg block structure (pmdyn.codegen.driver: Actuated): the
 * state is (theta, thetad), the actuated coordinates and their rates.
 *
 *   x      the pose, by Newton on the 6 (n) task coordinates, residual a(x) - theta and Jacobian J = da/dx from the
 *          generated actuator-kinematics kernel, warm-started from the previous call's pose (in the context) moved
 *          by the chord step J^-1 (theta - theta_last) with that call's J (no kernel call: it saves one Newton
 *          iteration of the integrator's stages);
 *   xd     = J^-1 thetad;
 *   xdd    the compiled ECS -> task right-hand side at (x, xd) with the same inputs (its context), which also
 *          gives every coordinate's acceleration qdd = S xdd + c (pmdyn.codegen.reduced: _rhs_qdd_ctx);
 *   thetadd = J xdd + Jdot xd, the actuated coordinates' entries of qdd (S's actuated rows are J = da/dx on the
 *          constraint manifold, c's are Jdot xd: no second kernel call).
 * Newton's kernel is the part (a, J, guards) of the generated actuator kinematics
 * (pmdyn.formulations.extended.ActuatorKinematics.part): the second-order jets it does not need are dropped.
 *
 * Every model expression comes from the two generated kernels, reached through their addresses; the numpy path
 * (pmdyn.formulations.extended.ActuatorSpace, Newton over the 18 dependent coordinates) is the reference.
 */
#include "kinematics.h"

typedef int (*pmdyn_rhs_qdd_fn)(const double *y, double *dydt, double *ctx, double *qdd);
typedef void (*pmdyn_coords_fn)(const double *x, const double *xd, const double *p, const double *lim, double *out);

/* failure codes (info[0..3] give the context) */
#define AC_DIVERGED 1          /* the residual is not finite */
#define AC_SINGULAR 2          /* J = da/dx singular (1-norm condition number > limit) */
#define AC_NOT_CONVERGED 3
#define AC_GUARD 5             /* a guard of the closed-form IK fails during Newton */
#define AC_TASK 10             /* + the ECS -> task right-hand side's own code */

typedef struct {
    int n, na;                          /* task coordinates, actuated coordinates (n == na) */
    const double *kp, *klim;            /* the kinematics kernels' parameters and limits */
    pmdyn_kin_fn kin; const int *kidx; int nk, ng; double *kflat;   /* a, J, guards (Newton on the pose) */
    double *kdense;                     /* its dense buffer: a, ad, add, J, guards */
    pmdyn_rhs_qdd_fn task; double *task_ctx;   /* the compiled ECS -> task right-hand side and its context */
    int nq; const int *act;             /* its coordinates' number and the actuated ones among them (na) */
    pmdyn_coords_fn coords; const double *cp, *clim; int n_coords;   /* the task samples' coordinates kernel */
    double *guess;                      /* n: the pose of the last successful call */
    double *last;                       /* na + n na: its theta and J^-1 (the predictor of the next start) */
    int primed;                         /* whether last belongs to guess (0 after the guess is set from outside) */
    double tol, cond_limit; int max_iter;
    double *info;                       /* 4 */
    long evaluations;                   /* calls of Newton's kernel so far (a statistic) */
} pmdyn_actuated;

/* the pose x at theta by Newton from the guess; leaves J^-1 at x in Ji; returns 0 or a code */
/* a and J at x (Newton's kernel) */
static int ac_kin(pmdyn_actuated *m, const double *x, const double *zero)
{
    m->evaluations++;
    return pmdyn_kin_dense(m->kin, m->kp, m->klim, m->kidx, m->nk, m->n, m->na, m->ng, x, zero, zero, m->kflat,
                           m->kdense, m->info + 1);
}

static int ac_pose(pmdyn_actuated *m, const double *theta, double *x, double *Ji)
{
    int n = m->n, na = m->na;
    const double *a = m->kdense, *J = m->kdense + 3 * na;
    double zero[n], r[na], dx[n];
    memset(zero, 0, sizeof zero);
    memcpy(x, m->guess, (size_t)n * sizeof(double));
    if (m->primed) {                    /* start from the chord step x + J^-1 (theta - theta_last) of the last call */
        const double *tl = m->last, *Jl = m->last + na;
        for (int i = 0; i < n; i++) {
            double s = 0.0;
            for (int j = 0; j < na; j++) s += Jl[i * na + j] * (theta[j] - tl[j]);
            x[i] += s;
        }
    }
    int converged = 0, fresh = 1;
    for (int it = 0; it <= m->max_iter; it++) {
        int g = ac_kin(m, x, zero);
        if (g) { m->info[0] = it; return AC_GUARD; }
        double err = 0.0;
        for (int i = 0; i < na; i++) {
            r[i] = a[i] - theta[i];
            if (!isfinite(r[i])) { m->info[0] = it; m->info[1] = r[i]; return AC_DIVERGED; }
            err = fmax(err, fabs(r[i]));
        }
        double cond = pmdyn_invert(na, J, Ji);
        if (!(cond <= m->cond_limit)) { m->info[0] = it; m->info[1] = cond; return AC_SINGULAR; }
        if (err <= m->tol) { converged = 1; break; }
        if (pmdyn_newton_update(n, na, Ji, r, x, NULL, dx)) { converged = 1; fresh = 0; break; }
    }
    if (!converged) { m->info[0] = m->max_iter; return AC_NOT_CONVERGED; }
    if (!fresh) {                       /* J at the last update */
        int g = ac_kin(m, x, zero);
        if (g) { m->info[0] = -1; return AC_GUARD; }
        double cond = pmdyn_invert(na, J, Ji);
        if (!(cond <= m->cond_limit)) { m->info[0] = -1; m->info[1] = cond; return AC_SINGULAR; }
    }
    memcpy(m->guess, x, (size_t)n * sizeof(double));
    memcpy(m->last, theta, (size_t)na * sizeof(double));
    memcpy(m->last + na, Ji, (size_t)n * na * sizeof(double));
    m->primed = 1;
    return 0;
}

/* dy = (thetad, thetadd) at y = (theta, thetad) */
int pmdyn_actuated_rhs(const double *y, double *dy, double *ctx)
{
    pmdyn_actuated *m = (pmdyn_actuated *)ctx;
    int n = m->n, na = m->na;
    double Ji[n * na], xy[2 * n], xyd[2 * n], qdd[m->nq];
    int code = ac_pose(m, y, xy, Ji);
    if (code) return code;
    for (int i = 0; i < n; i++) {       /* xd = J^-1 thetad */
        double s = 0.0;
        for (int j = 0; j < na; j++) s += Ji[i * na + j] * y[na + j];
        xy[n + i] = s;
    }
    code = m->task(xy, xyd, m->task_ctx, qdd);
    if (code) { m->info[0] = code; return AC_TASK + code; }
    for (int i = 0; i < na; i++) { dy[i] = y[na + i]; dy[na + i] = qdd[m->act[i]]; }
    return 0;
}

/* the task samples' coordinates at (theta, thetad) for the driver's samples (a four-input kernel's signature,
   the context in place of the parameters): the pose by the same Newton, xd = J^-1 thetad, then the task
   coordinates kernel; a failure leaves NaN, which fails the sample's guard */
void pmdyn_actuated_coordinates(const double *theta, const double *thetad, const double *ctx, const double *unused,
                                double *out)
{
    pmdyn_actuated *m = (pmdyn_actuated *)ctx;
    int n = m->n, na = m->na;
    double Ji[n * na], x[n], xd[n];
    (void)unused;
    if (ac_pose(m, theta, x, Ji)) {
        for (int i = 0; i < m->n_coords; i++) out[i] = NAN;
        return;
    }
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int j = 0; j < na; j++) s += Ji[i * na + j] * thetad[j];
        xd[i] = s;
    }
    m->coords(x, xd, m->cp, m->clim, out);
}
