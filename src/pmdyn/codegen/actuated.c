/* The ECS mapped to actuator space in C by the per-leg block structure (pmdyn.codegen.driver: Actuated): the
 * state is (theta, thetad), the actuated coordinates and their rates.
 *
 *   x      the pose, by Newton on the 6 (n) task coordinates, residual a(x) - theta and Jacobian J = da/dx from the
 *          generated actuator-kinematics kernel, warm-started from the previous call's pose (in the context);
 *   xd     = J^-1 thetad;
 *   xdd    the compiled ECS -> task right-hand side at (x, xd) with the same inputs (its context);
 *   thetadd = J xdd + Jdot xd, the kinematics kernel's add at (x, xd, xdd).
 *
 * Every model expression comes from the two generated kernels, reached through their addresses; the numpy path
 * (pmdyn.formulations.extended.ActuatorSpace, Newton over the 18 dependent coordinates) is the reference.
 */
#include "kinematics.h"

typedef int (*pmdyn_rhs_fn)(const double *y, double *dydt, double *ctx);
typedef void (*pmdyn_coords_fn)(const double *x, const double *xd, const double *p, const double *lim, double *out);

/* failure codes (info[0..3] give the context) */
#define AC_DIVERGED 1          /* the residual is not finite */
#define AC_SINGULAR 2          /* J = da/dx singular (1-norm condition number > limit) */
#define AC_NOT_CONVERGED 3
#define AC_GUARD 5             /* a guard of the closed-form IK fails during Newton */
#define AC_TASK 10             /* + the ECS -> task right-hand side's own code */

typedef struct {
    int n, na;                          /* task coordinates, actuated coordinates (n == na) */
    pmdyn_kin_fn kin; const double *kp, *klim; const int *kidx; int nk, ng;
    double *kflat, *kdense;             /* the kinematics kernel's flat outputs and their dense buffer */
    pmdyn_rhs_fn task; double *task_ctx;/* the compiled ECS -> task right-hand side and its context */
    pmdyn_coords_fn coords; const double *cp, *clim; int n_coords;   /* the task samples' coordinates kernel */
    double *guess;                      /* n: the pose of the last successful call */
    double tol, cond_limit; int max_iter;
    double *info;                       /* 4 */
} pmdyn_actuated;

/* the pose x at theta by Newton from the guess; leaves J^-1 at x in Ji; returns 0 or a code */
static int ac_pose(pmdyn_actuated *m, const double *theta, double *x, double *Ji)
{
    int n = m->n, na = m->na;
    const double *a = m->kdense, *J = m->kdense + 3 * na;
    double zero[n], r[na], dx[n];
    memset(zero, 0, sizeof zero);
    memcpy(x, m->guess, (size_t)n * sizeof(double));
    int converged = 0, fresh = 1;
    for (int it = 0; it <= m->max_iter; it++) {
        int g = pmdyn_kin_dense(m->kin, m->kp, m->klim, m->kidx, m->nk, n, na, m->ng, x, zero, zero, m->kflat,
                                m->kdense, m->info + 1);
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
        double smax = 0.0, xmax = 1.0;
        for (int i = 0; i < n; i++) {
            double s = 0.0;
            for (int j = 0; j < na; j++) s += Ji[i * na + j] * r[j];
            dx[i] = s;
        }
        for (int i = 0; i < n; i++) {
            x[i] -= dx[i];
            smax = fmax(smax, fabs(dx[i]));
            xmax = fmax(xmax, fabs(x[i]));
        }
        if (smax <= 1e-15 * xmax) { converged = 1; fresh = 0; break; }
    }
    if (!converged) { m->info[0] = m->max_iter; return AC_NOT_CONVERGED; }
    if (!fresh) {                       /* J at the last update */
        int g = pmdyn_kin_dense(m->kin, m->kp, m->klim, m->kidx, m->nk, n, na, m->ng, x, zero, zero, m->kflat,
                                m->kdense, m->info + 1);
        if (g) { m->info[0] = -1; return AC_GUARD; }
        double cond = pmdyn_invert(na, J, Ji);
        if (!(cond <= m->cond_limit)) { m->info[0] = -1; m->info[1] = cond; return AC_SINGULAR; }
    }
    memcpy(m->guess, x, (size_t)n * sizeof(double));
    return 0;
}

/* dy = (thetad, thetadd) at y = (theta, thetad) */
int pmdyn_actuated_rhs(const double *y, double *dy, double *ctx)
{
    pmdyn_actuated *m = (pmdyn_actuated *)ctx;
    int n = m->n, na = m->na;
    double Ji[n * na], xy[2 * n], xyd[2 * n];
    int code = ac_pose(m, y, xy, Ji);
    if (code) return code;
    for (int i = 0; i < n; i++) {       /* xd = J^-1 thetad */
        double s = 0.0;
        for (int j = 0; j < na; j++) s += Ji[i * na + j] * y[na + j];
        xy[n + i] = s;
    }
    code = m->task(xy, xyd, m->task_ctx);
    if (code) { m->info[0] = code; return AC_TASK + code; }
    int g = pmdyn_kin_dense(m->kin, m->kp, m->klim, m->kidx, m->nk, n, na, m->ng, xy, xy + n, xyd + n, m->kflat,
                            m->kdense, m->info + 1);
    if (g) { m->info[0] = -2; return AC_GUARD; }
    for (int i = 0; i < na; i++) { dy[i] = y[na + i]; dy[na + i] = m->kdense[2 * na + i]; }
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
