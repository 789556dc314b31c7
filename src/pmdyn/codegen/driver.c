/* GSL's rkf45 driver around a compiled right-hand side (pmdyn.codegen.driver).
 *
 * gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rkf45, h0, epsabs, epsrel) and one
 * gsl_odeiv2_driver_apply per output time, as the thesis's C++ programs integrate; the right-hand side and the
 * per-output samples (pose, actuated coordinates, energy) are generated functions reached through pointers.
 * Generic numerics only: nothing here is derived from a model.
 */
#include <math.h>
#include <string.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>

/* a right-hand side: dydt at y; returns 0 or a failure code of its own (> 0) */
typedef int (*pmdyn_rhs)(const double *y, double *dydt, double *ctx);
/* generated kernels of four and three inputs (e.g. x, xd, p, lim; q, qd, p) and a flat output */
typedef void (*pmdyn_kernel4)(const double *a, const double *b, const double *c, const double *d, double *out);
typedef void (*pmdyn_kernel3)(const double *a, const double *b, const double *c, double *out);

/* the outputs of one row: coordinates (x, xd) -> flat -> (q, qd) (dense, n each; negative dst: a guard, which must
   be positive), then energy (q, qd, p) -> T + V; the row is q[pose], q[legs], T + V */
typedef struct {
    pmdyn_kernel4 coords; const double *coords_p; /* its third input: p, or another context */
    int nx; const double *p; const double *lim; int n_flat; const int *dst; double *flat;
    int n; double *qq;
    pmdyn_kernel3 energy; int n_energy; const int *energy_sum; double *energy_flat;
    int n_pose; const int *pose; int n_legs; const int *legs;
} pmdyn_sampler;

/* codes of pmdyn_rkf45's stats[5] besides the right-hand side's own (> 0) */
#define PMDYN_NONFINITE (-1)
#define PMDYN_SAMPLE_GUARD (-2)

typedef struct {
    pmdyn_rhs f;
    double *ctx;
    size_t n;
    long nfev;
    int code;          /* the right-hand side's failure code, PMDYN_NONFINITE, or 0 */
    double t_fail;
    double *y_fail;    /* the state it failed at */
    long bad_index;
    double bad_value;
} pmdyn_user;

static int pmdyn_func(double t, const double y[], double dydt[], void *params)
{
    pmdyn_user *u = (pmdyn_user *)params;
    u->nfev++;
    int code = u->f(y, dydt, u->ctx);
    if (code) {
        u->code = code; u->t_fail = t;
        memcpy(u->y_fail, y, u->n * sizeof(double));
        return GSL_EBADFUNC;
    }
    for (size_t i = 0; i < u->n; i++)
        if (!isfinite(dydt[i])) {
            u->code = PMDYN_NONFINITE; u->t_fail = t; u->bad_index = (long)i; u->bad_value = dydt[i];
            memcpy(u->y_fail, y, u->n * sizeof(double));
            return GSL_EBADFUNC;
        }
    return GSL_SUCCESS;
}

/* the samples of one output row into out (n_pose + n_legs + 1); returns -1, or the index of a failed guard */
static int pmdyn_sample(const pmdyn_sampler *s, const double *y, double *out)
{
    s->coords(y, y + s->nx, s->coords_p ? s->coords_p : s->p, s->lim, s->flat);
    for (int i = 0; i < 2 * s->n; i++) s->qq[i] = 0.0;
    for (int j = 0; j < s->n_flat; j++) {
        if (s->dst[j] >= 0) s->qq[s->dst[j]] = s->flat[j];
        else if (!(s->flat[j] > 0.0)) return -1 - s->dst[j];
    }
    s->energy(s->qq, s->qq + s->n, s->p, s->energy_flat);
    double e = 0.0;
    for (int j = 0; j < s->n_energy; j++) e += s->energy_flat[s->energy_sum[j]];
    for (int i = 0; i < s->n_pose; i++) out[i] = s->qq[s->pose[i]];
    for (int i = 0; i < s->n_legs; i++) out[s->n_pose + i] = s->qq[s->legs[i]];
    out[s->n_pose + s->n_legs] = e;
    return -1;
}

/* the watch of pmdyn.ode (its WATCH_EVERY, COLLAPSE, COLLAPSE_STEPS and BUDGETS) */
#define PMDYN_WATCH_EVERY 1000
#define PMDYN_COLLAPSE 1e-12
#define PMDYN_COLLAPSE_STEPS 50000
#define PMDYN_NO_PROGRESS_COLLAPSE (-3)
#define PMDYN_NO_PROGRESS_BUDGET (-4)

static int t1_ahead(double t, double t1) { return t1 - t > 0.0; }

static int pmdyn_watch(double t, double h, long nsteps, double ta, double tb, long n_interval, double span, long nmax,
                       long *collapsed_at)
{
    if (fabs(h) >= PMDYN_COLLAPSE * span) *collapsed_at = -1;
    else if (*collapsed_at < 0) *collapsed_at = nsteps;
    else if (nsteps - *collapsed_at >= PMDYN_COLLAPSE_STEPS) return PMDYN_NO_PROGRESS_COLLAPSE;
    double factor = n_interval >= 100000 ? 10.0 : n_interval >= 10000 ? 100.0 : 0.0;
    if (nmax > 0 && factor > 0.0) {
        double done = fabs(t - ta) / fabs(tb - ta);
        if (done * factor * (double)nmax < (double)n_interval) return PMDYN_NO_PROGRESS_BUDGET;
    }
    return 0;
}

/* Integrate from y0 at T[0] through the K output times T; Y (K x n) gets the states, OUT the samples (if sample
   is not NULL; n_pose + n_legs + 1 columns). stats: rows done, nfev, accepted steps, rejected steps, GSL status,
   failure code, index of a non-finite component or failed guard (or the interval's steps), steps collapsed;
   fail: time of the failed call (or the interval's start), last accepted time, the non-finite value (or h), then
   the state of the failed call (n). Returns the GSL status. */
int pmdyn_rkf45(pmdyn_rhs f, double *ctx, int n, const double *y0, int K, const double *T, double h0, double epsabs,
                double epsrel, long nmax, const pmdyn_sampler *sample, double *Y, double *OUT, long *stats,
                double *fail)
{
    gsl_error_handler_t *old = gsl_set_error_handler_off();
    pmdyn_user u = {f, ctx, (size_t)n, 0, 0, 0.0, fail + 3, -1, 0.0};
    gsl_odeiv2_system sys = {pmdyn_func, NULL, (size_t)n, &u};
    gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rkf45, h0, epsabs, epsrel);
    int status = GSL_SUCCESS, rows = 0;
    double t = T[0];
    double y[n];
    memcpy(y, y0, (size_t)n * sizeof(double));
    memcpy(Y, y0, (size_t)n * sizeof(double));
    stats[6] = -1;
    if (d == NULL) { status = GSL_ENOMEM; goto done; }
    if (nmax > 0) gsl_odeiv2_driver_set_nmax(d, (unsigned long)nmax);
    long nsteps = 0, collapsed_at = -1, watch_next = PMDYN_WATCH_EVERY;
    double span = fabs(T[K - 1] - T[0]);
    for (int k = 0; k < K; k++) {
        if (k > 0) {
            /* gsl_odeiv2_driver_apply(d, &t, T[k], y), written out to look at the run every WATCH_EVERY
               accepted steps as pmdyn.ode's watch does (a collapsed step size, a hopeless step budget) */
            unsigned long nint = 0;
            double ta = t;
            while (t1_ahead(t, T[k])) {
                status = gsl_odeiv2_evolve_apply(d->e, d->c, d->s, d->sys, &t, T[k], &d->h, y);
                if (status != GSL_SUCCESS) break;
                if (d->nmax > 0 && nint > d->nmax) { status = GSL_EMAXITER; break; }
                nsteps++;
                if (nsteps >= watch_next) {
                    watch_next = nsteps + PMDYN_WATCH_EVERY;
                    int why = pmdyn_watch(t, d->h, nsteps, ta, T[k], (long)nint, span, (long)d->nmax, &collapsed_at);
                    if (why) { u.code = why; fail[2] = d->h; stats[6] = (long)nint; stats[7] = nsteps - collapsed_at;
                               fail[1] = ta; status = GSL_FAILURE; break; }
                }
                if (fabs(d->h) > d->hmax) d->h = d->hmax;
                if (fabs(d->h) < d->hmin) { status = GSL_ENOPROG; break; }
                nint++;
            }
            if (status != GSL_SUCCESS) break;
            memcpy(Y + (size_t)k * n, y, (size_t)n * sizeof(double));
        }
        if (sample != NULL) {
            int g = pmdyn_sample(sample, Y + (size_t)k * n, OUT + (size_t)k * (sample->n_pose + sample->n_legs + 1));
            if (g >= 0) { u.code = PMDYN_SAMPLE_GUARD; stats[6] = g; u.t_fail = T[k]; status = GSL_EDOM; break; }
        }
        rows = k + 1;
    }
done:
    stats[0] = rows;
    stats[1] = u.nfev;
    /* GSL's evolve counts every attempt in count and the rejected ones in failed_steps */
    stats[2] = d ? (long)(d->e->count - d->e->failed_steps) : 0;
    stats[3] = d ? (long)d->e->failed_steps : 0;
    stats[4] = status;
    stats[5] = u.code;
    if (u.code == PMDYN_NONFINITE) stats[6] = u.bad_index;
    fail[0] = u.t_fail;
    if (u.code == PMDYN_NO_PROGRESS_COLLAPSE || u.code == PMDYN_NO_PROGRESS_BUDGET) {
        fail[0] = fail[1];            /* the interval's start; fail[2] holds h */
        fail[1] = t;
    } else {
        fail[1] = t;
        fail[2] = u.bad_value;
    }
    if (d) gsl_odeiv2_driver_free(d);
    gsl_set_error_handler(old);
    return status;
}

/* the time of `reps` calls of a right-hand side at one state, in seconds (the limit a run's evaluations set) */
#include <time.h>
double pmdyn_rhs_loop(pmdyn_rhs f, double *ctx, const double *y, double *dydt, long reps)
{
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long i = 0; i < reps; i++) f(y, dydt, ctx);
    clock_gettime(CLOCK_MONOTONIC, &b);
    return (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
}
