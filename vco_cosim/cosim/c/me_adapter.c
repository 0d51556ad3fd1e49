/*
 * Compiled Model-Exchange integrator of vco-cosim: an FMI 2.0 or 3.0 ME FMU behind functions
 * with the FMI 2.0 Co-Simulation signatures of fastloop.c (get_real, set_real, set_der,
 * do_step), whose component is the adapter (me_adapter) itself. The cs3_* functions at the
 * end do the same for an FMI 3.0 Co-Simulation FMU (fmi3DoStep).
 *
 * do_step(t, h) integrates der(x) = f(t, x, u) over [t, t + h) with the Dormand-Prince 5(4)
 * pair (FSAL, Hairer's 4th-order dense output) and a PI step-size controller; the step size
 * proposal is kept across communication steps. Error norm: RMS of err_i / (atol_i + rtol
 * max(|x_i|, |x1_i|)) with atol_i = rtol * nominal_i. Inputs are held, or follow
 * u(t + s) = u(t) + du s after set_der (order 1); at the end of a step they are left at
 * their end value and the slope is reset (as a CS FMU with canInterpolateInputs).
 *
 * Events: state events by a sign change of an event indicator over an accepted step,
 * located on the dense output by bisection to 1e-12 of the step; time events at the
 * FMU's nextEventTime; step events from fmi2CompletedIntegratorStep. Each runs
 * fmi2EnterEventMode, the fmi2NewDiscreteStates iteration, fmi2EnterContinuousTimeMode and
 * re-reads the states. Failure (FMU status > warning, non-finite state, terminate, a step
 * size driven below 1e-6 h for many steps, or Hairer's stiffness test) returns fmi2Error;
 * me_error() then gives a code, the time and a message.
 */
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef int (*set_time_t)(void *, double);
typedef int (*set_vec_t)(void *, const double *, size_t);
typedef int (*get_vec_t)(void *, double *, size_t);
typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*completed_t)(void *, int, int *, int *);
typedef int (*mode_t_)(void *);

typedef struct {
    int newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} fmi2_event_info;
typedef int (*new_discrete_t)(void *, fmi2_event_info *);
/* FMI 3.0 signatures that differ (fmi3Boolean is C99 bool, value references uint32) */
typedef int (*get_f64_t)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*set_f64_t)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*completed3_t)(void *, bool, bool *, bool *);
typedef int (*update3_t)(void *, bool *, bool *, bool *, bool *, bool *, double *);
typedef int (*do_step3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* the FMU's functions, filled by the Python side (cosim/me_compiled.py, MEFunctions); with
 * fmi_version 3, get_real, set_real, completed_integrator_step and new_discrete_states hold
 * fmi3GetFloat64, fmi3SetFloat64, fmi3CompletedIntegratorStep, fmi3UpdateDiscreteStates */
typedef struct {
    void *component;
    set_time_t set_time;
    set_vec_t set_states;
    get_vec_t get_states;
    get_vec_t get_derivatives;
    get_vec_t get_event_indicators;
    get_vec_t get_nominals;
    void *get_real;
    void *set_real;
    void *completed_integrator_step; /* NULL: completedIntegratorStepNotNeeded */
    mode_t_ enter_event_mode;
    void *new_discrete_states;
    mode_t_ enter_continuous_time_mode;
    int fmi_version; /* 2 or 3 */
} me_fmi2;

enum { ME_OK = 0, ME_ERR_FMI = 1, ME_ERR_STIFF = 2, ME_ERR_DIVERGED = 3, ME_ERR_TERMINATED = 4,
       ME_ERR_STEPS = 5 };
enum { MAX_INPUTS = 32, MAX_STEPS_PER_CALL = 200000, SMALL_STEPS_LIMIT = 100,
       STIFF_LIMIT = 15 };
#define FMI_ERROR 3

typedef struct {
    me_fmi2 f;
    int nx, nz;
    double rtol, t, h_prop, err_old;
    double *x, *x1, *xs, *xm, *atol, *k[7], *z, *z1, *zm, *dense[5];
    int n_in, sloped;
    unsigned int in_vr[MAX_INPUTS];
    double in_val[MAX_INPUTS], in_slope[MAX_INPUTS], in_buf[MAX_INPUTS], t_in;
    int time_event_defined;
    double time_event;
    int small_steps, stiff_count, non_stiff;
    long n_rhs, n_steps, n_rejected, n_events;
    double last_event; /* time of the last event iteration */
    int error_code;
    double error_time;
    char message[256];
} me_adapter;

/* Dormand-Prince 5(4) */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double A71 = 35.0 / 384, A73 = 500.0 / 1113, A74 = 125.0 / 192,
                    A75 = -2187.0 / 6784, A76 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920,
                    E5 = -17253.0 / 339200, E6 = 22.0 / 525, E7 = -1.0 / 40;
static const double D1 = -12715105075.0 / 11282082432.0, D3 = 87487479700.0 / 32700410799.0,
                    D4 = -10690763975.0 / 1880347072.0, D5 = 701980252875.0 / 199316789632.0,
                    D6 = -1453857185.0 / 822651844.0, D7 = 69997945.0 / 29380423.0;

static int fail(me_adapter *me, int code, double t, const char *fmt, ...)
{
    va_list ap;
    me->error_code = code;
    me->error_time = t;
    va_start(ap, fmt);
    vsnprintf(me->message, sizeof me->message, fmt, ap);
    va_end(ap);
    return FMI_ERROR;
}

/* the FMI function's name in the FMU's version ("GetReal" -> fmi2GetReal / fmi3GetFloat64) */
static const char *fmi_name(const me_adapter *me, const char *name)
{
    static const char *renamed[][2] = {{"SetReal", "SetFloat64"}, {"GetReal", "GetFloat64"},
        {"GetDerivatives", "GetContinuousStateDerivatives"},
        {"NewDiscreteStates", "UpdateDiscreteStates"}};
    size_t i;
    if (me->f.fmi_version == 3)
        for (i = 0; i < sizeof renamed / sizeof renamed[0]; ++i)
            if (strcmp(name, renamed[i][0]) == 0) return renamed[i][1];
    return name;
}

#define CHECK(call, name, tt) do { int st_ = (call); if (st_ > 1) \
    return fail(me, ME_ERR_FMI, (tt), "fmi%d%s returned status %d at t=%.9g s", \
                me->f.fmi_version, fmi_name(me, name), st_, (tt)); } while (0)

static int fmu_get_real(me_adapter *me, const unsigned int *vr, size_t n, double *v)
{
    if (me->f.fmi_version == 3) return ((get_f64_t)me->f.get_real)(me->f.component, vr, n, v, n);
    return ((get_real_t)me->f.get_real)(me->f.component, vr, n, v);
}

static int fmu_set_real(me_adapter *me, const unsigned int *vr, size_t n, const double *v)
{
    if (me->f.fmi_version == 3) return ((set_f64_t)me->f.set_real)(me->f.component, vr, n, v, n);
    return ((set_real_t)me->f.set_real)(me->f.component, vr, n, v);
}

static int fmu_completed(me_adapter *me, int *enter, int *terminate)
{
    bool e = false, t = false;
    int st;
    if (me->f.fmi_version != 3)
        return ((completed_t)me->f.completed_integrator_step)(me->f.component, 1, enter,
                                                              terminate);
    st = ((completed3_t)me->f.completed_integrator_step)(me->f.component, true, &e, &t);
    *enter = e;
    *terminate = t;
    return st;
}

static int fmu_update(me_adapter *me, fmi2_event_info *info)
{
    bool need = false, term = false, nominals = false, values = false, defined = false;
    int st;
    if (me->f.fmi_version != 3)
        return ((new_discrete_t)me->f.new_discrete_states)(me->f.component, info);
    st = ((update3_t)me->f.new_discrete_states)(me->f.component, &need, &term, &nominals,
                                                 &values, &defined, &info->nextEventTime);
    info->newDiscreteStatesNeeded = need;
    info->terminateSimulation = term;
    info->nominalsOfContinuousStatesChanged = nominals;
    info->valuesOfContinuousStatesChanged = values;
    info->nextEventTimeDefined = defined;
    return st;
}

/* time, inputs (interpolated) and states of the FMU at (tau, x) */
static int set_point(me_adapter *me, double tau, const double *x)
{
    CHECK(me->f.set_time(me->f.component, tau), "SetTime", tau);
    if (me->sloped) {
        int i;
        for (i = 0; i < me->n_in; ++i)
            me->in_buf[i] = me->in_val[i] + me->in_slope[i] * (tau - me->t_in);
        CHECK(fmu_set_real(me, me->in_vr, (size_t)me->n_in, me->in_buf), "SetReal", tau);
    }
    if (me->nx > 0)
        CHECK(me->f.set_states(me->f.component, x, (size_t)me->nx), "SetContinuousStates",
              tau);
    return 0;
}

static int rhs(me_adapter *me, double tau, const double *x, double *dx)
{
    int st = set_point(me, tau, x);
    if (st) return st;
    me->n_rhs++;
    CHECK(me->f.get_derivatives(me->f.component, dx, (size_t)me->nx), "GetDerivatives", tau);
    return 0;
}

static int indicators(me_adapter *me, double tau, const double *x, double *z)
{
    int st = set_point(me, tau, x);
    if (st) return st;
    CHECK(me->f.get_event_indicators(me->f.component, z, (size_t)me->nz),
          "GetEventIndicators", tau);
    return 0;
}

static void free_arrays(me_adapter *me)
{
    int i;
    free(me->x); free(me->x1); free(me->xs); free(me->xm); free(me->atol);
    for (i = 0; i < 7; ++i) free(me->k[i]);
    for (i = 0; i < 5; ++i) free(me->dense[i]);
    free(me->z); free(me->z1); free(me->zm);
}

void me_free(me_adapter *me)
{
    if (!me) return;
    free_arrays(me);
    free(me);
}

static double *vec(int n) { return (double *)calloc((size_t)(n > 0 ? n : 1), sizeof(double)); }

/* A new adapter for an initialised FMU in continuous-time mode at t0; NULL if out of memory. */
me_adapter *me_new(const me_fmi2 *f, int nx, int nz, double rtol, double t0)
{
    int i, ok = 1;
    me_adapter *me = (me_adapter *)calloc(1, sizeof(me_adapter));
    if (!me) return NULL;
    me->f = *f;
    me->nx = nx; me->nz = nz; me->rtol = rtol; me->t = t0; me->t_in = t0;
    me->err_old = 1e-4;
    me->x = vec(nx); me->x1 = vec(nx); me->xs = vec(nx); me->xm = vec(nx); me->atol = vec(nx);
    for (i = 0; i < 7; ++i) ok = ok && (me->k[i] = vec(nx)) != NULL;
    for (i = 0; i < 5; ++i) ok = ok && (me->dense[i] = vec(nx)) != NULL;
    me->z = vec(nz); me->z1 = vec(nz); me->zm = vec(nz);
    if (!ok || !me->x || !me->x1 || !me->xs || !me->xm || !me->atol || !me->z || !me->z1
        || !me->zm) {
        me_free(me);
        return NULL;
    }
    return me;
}

/* The next time event (from the last event iteration): defined, time. */
void me_set_time_event(me_adapter *me, int defined, double t_event)
{
    me->time_event_defined = defined;
    me->time_event = t_event;
}

static int refresh(me_adapter *me, double tau)
{
    int i;
    if (me->nx > 0) {
        CHECK(me->f.get_states(me->f.component, me->x, (size_t)me->nx),
              "GetContinuousStates", tau);
        CHECK(me->f.get_nominals(me->f.component, me->atol, (size_t)me->nx),
              "GetNominalsOfContinuousStates", tau);
        for (i = 0; i < me->nx; ++i)
            me->atol[i] = me->rtol * (me->atol[i] > 0 ? fabs(me->atol[i]) : 1.0);
    }
    return 0;
}

/* Read states, nominals and event indicators at the current time (after initialisation
 * or an event); 0 or fmi2Error. */
int me_sync(me_adapter *me)
{
    int st = refresh(me, me->t);
    if (st) return st;
    if (me->nz > 0) return indicators(me, me->t, me->x, me->z);
    return 0;
}

static int event_iteration(me_adapter *me, double tau)
{
    fmi2_event_info info;
    int st;
    me->n_events++;
    me->last_event = tau;
    CHECK(me->f.enter_event_mode(me->f.component), "EnterEventMode", tau);
    do {
        memset(&info, 0, sizeof info);
        CHECK(fmu_update(me, &info), "NewDiscreteStates", tau);
        if (info.terminateSimulation)
            return fail(me, ME_ERR_TERMINATED, tau, "the FMU terminated the simulation at "
                        "t=%.9g s", tau);
    } while (info.newDiscreteStatesNeeded);
    CHECK(me->f.enter_continuous_time_mode(me->f.component), "EnterContinuousTimeMode",
          tau);
    me_set_time_event(me, info.nextEventTimeDefined, info.nextEventTime);
    st = me_sync(me);
    return st;
}

/* x(t0 + theta hs) on the dense output of the last step */
static void dense_at(me_adapter *me, double theta, double *out)
{
    int i;
    const double th1 = 1.0 - theta;
    for (i = 0; i < me->nx; ++i)
        out[i] = me->dense[0][i]
                 + theta * (me->dense[1][i]
                            + th1 * (me->dense[2][i]
                                     + theta * (me->dense[3][i] + th1 * me->dense[4][i])));
}

static void prepare_dense(me_adapter *me, double hs)
{
    int i;
    double **k = me->k;
    for (i = 0; i < me->nx; ++i) {
        const double dy = me->x1[i] - me->x[i], bspl = hs * k[0][i] - dy;
        me->dense[0][i] = me->x[i];
        me->dense[1][i] = dy;
        me->dense[2][i] = bspl;
        me->dense[3][i] = dy - hs * k[6][i] - bspl;
        me->dense[4][i] = hs * (D1 * k[0][i] + D3 * k[2][i] + D4 * k[3][i] + D5 * k[4][i]
                                + D6 * k[5][i] + D7 * k[6][i]);
    }
}

static int sign_changed(const double *za, const double *zb, int nz)
{
    int j;
    for (j = 0; j < nz; ++j)
        if ((za[j] > 0.0) != (zb[j] > 0.0)) return 1;
    return 0;
}

/* The first sign change of the indicators in (t0, t0 + hs]: its right end theta (z at the
 * left end in me->z); bisection on the dense output to 1e-12 of the step. */
static int locate(me_adapter *me, double t0, double hs, double *theta)
{
    double lo = 0.0, hi = 1.0;
    int st;
    while (hi - lo > 1e-12) {
        const double mid = 0.5 * (lo + hi);
        dense_at(me, mid, me->xm);
        st = indicators(me, t0 + mid * hs, me->xm, me->zm);
        if (st) return st;
        if (sign_changed(me->z, me->zm, me->nz)) {
            hi = mid;
        } else {
            lo = mid;
            memcpy(me->z, me->zm, sizeof(double) * (size_t)me->nz);
        }
    }
    *theta = hi;
    return 0;
}

/* the six new stages of one DOPRI5 step of size hs from (t, x) with k[0] = f(t, x); x1 and
 * the error norm */
static int dopri_stages(me_adapter *me, double t, double hs, double *err)
{
    double **k = me->k, *x = me->x, *xs = me->xs, *x1 = me->x1, sum = 0.0;
    int i, n = me->nx, st;
#define STAGE(c, expr, out) do { for (i = 0; i < n; ++i) xs[i] = x[i] + hs * (expr); \
    if ((st = rhs(me, t + (c) * hs, xs, (out)))) return st; } while (0)
    STAGE(C2, A21 * k[0][i], k[1]);
    STAGE(C3, A31 * k[0][i] + A32 * k[1][i], k[2]);
    STAGE(C4, A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i], k[3]);
    STAGE(C5, A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i], k[4]);
    STAGE(1.0, A61 * k[0][i] + A62 * k[1][i] + A63 * k[2][i] + A64 * k[3][i] + A65 * k[4][i],
          k[5]);
#undef STAGE
    for (i = 0; i < n; ++i)
        x1[i] = x[i] + hs * (A71 * k[0][i] + A73 * k[2][i] + A74 * k[3][i] + A75 * k[4][i]
                             + A76 * k[5][i]);
    if ((st = rhs(me, t + hs, x1, k[6]))) return st;
    for (i = 0; i < n; ++i) {
        const double e = hs * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i]
                               + E6 * k[5][i] + E7 * k[6][i]);
        const double sk = me->atol[i] + me->rtol * fmax(fabs(x[i]), fabs(x1[i]));
        sum += (e / sk) * (e / sk);
    }
    *err = n > 0 ? sqrt(sum / n) : 0.0;
    return 0;
}

/* Hairer's test: h |lambda| ~ h |k7 - k6| / |x1 - xs| near the stability boundary (3.25) */
static int stiff_now(me_adapter *me, double hs)
{
    double num = 0.0, den = 0.0;
    int i;
    for (i = 0; i < me->nx; ++i) {
        const double dk = me->k[6][i] - me->k[5][i], dy = me->x1[i] - me->xs[i];
        num += dk * dk;
        den += dy * dy;
    }
    return den > 0.0 && hs * sqrt(num / den) > 3.25;
}

/* PI step-size control (Hairer, beta = 0.04): the next step after an error ``err`` */
static double next_step(me_adapter *me, double hs, double err, int accepted)
{
    const double expo = 0.2 - 0.04 * 0.75;
    double fac = pow(fmax(err, 1e-300), expo);
    if (accepted) {
        fac /= pow(me->err_old, 0.04);
        fac = fmin(5.0, fmax(0.1, fac / 0.9)); /* shrink by <= 10x, grow by <= 5x */
        me->err_old = fmax(err, 1e-4);
        return hs / fac;
    }
    return hs / fmin(5.0, fac / 0.9);
}

static int check_finite(me_adapter *me, double tau)
{
    int i;
    for (i = 0; i < me->nx; ++i)
        if (!isfinite(me->x1[i]))
            return fail(me, ME_ERR_DIVERGED, tau, "state %d is not finite at t=%.9g s "
                        "(diverged)", i, tau);
    return 0;
}

static int check_stiff(me_adapter *me, double hs, double h_comm, double t)
{
    me->small_steps = hs < 1e-6 * h_comm ? me->small_steps + 1 : 0;
    if (stiff_now(me, hs)) {
        me->non_stiff = 0;
        me->stiff_count++;
    } else if (++me->non_stiff >= 6) {
        me->stiff_count = 0;
    }
    if (me->small_steps >= SMALL_STEPS_LIMIT || me->stiff_count >= STIFF_LIMIT)
        return fail(me, ME_ERR_STIFF, t, "too stiff at t=%.9g s", t);
    return 0;
}

/* After an accepted step to t1 = t + hs: state events, step events; the new point. */
static int after_step(me_adapter *me, double t, double hs, double *t_new)
{
    int st, enter = 0, terminate = 0;
    double theta = 1.0;
    if (me->nz > 0) {
        if ((st = indicators(me, t + hs, me->x1, me->z1))) return st;
        if (sign_changed(me->z, me->z1, me->nz)) {
            prepare_dense(me, hs);
            if ((st = locate(me, t, hs, &theta))) return st;
            dense_at(me, theta, me->x1);
            *t_new = t + theta * hs;
            me->t = *t_new;
            if ((st = set_point(me, me->t, me->x1))) return st;
            return event_iteration(me, me->t) ? FMI_ERROR : 1;
        }
    }
    *t_new = t + hs;
    me->t = *t_new;
    memcpy(me->x, me->x1, sizeof(double) * (size_t)me->nx);
    memcpy(me->k[0], me->k[6], sizeof(double) * (size_t)me->nx);
    memcpy(me->z, me->z1, sizeof(double) * (size_t)me->nz);
    if (me->f.completed_integrator_step) {
        /* the FMU already sits at (t1, x1): the step's last derivative (FSAL) and the
         * indicators were evaluated there; only without either must it be told */
        if (me->nx == 0 && me->nz == 0 && (st = set_point(me, me->t, me->x))) return st;
        CHECK(fmu_completed(me, &enter, &terminate), "CompletedIntegratorStep", me->t);
        if (terminate)
            return fail(me, ME_ERR_TERMINATED, me->t, "the FMU terminated the simulation at "
                        "t=%.9g s", me->t);
        if (enter) return event_iteration(me, me->t) ? FMI_ERROR : 1;
    }
    return 0;
}

/* the end of the step at t_end: inputs left at their end value, slopes reset */
static int finish_step(me_adapter *me, double t_end)
{
    int i, st;
    if ((st = set_point(me, t_end, me->x))) return st;
    if (me->sloped) {
        for (i = 0; i < me->n_in; ++i) {
            me->in_val[i] = me->in_buf[i];
            me->in_slope[i] = 0.0;
        }
        me->sloped = 0;
    }
    me->t_in = t_end;
    me->t = t_end;
    return 0;
}

/* One integration step from me->t towards at most t_stop; 1 if an event reset the state. */
static int one_step(me_adapter *me, double t_stop, double h_comm, int *need_k1)
{
    const double t = me->t;
    double hs, err, t_new;
    int st, clipped;
    if (*need_k1 && me->nx > 0) {
        if ((st = rhs(me, t, me->x, me->k[0]))) return st;
    }
    *need_k1 = 0;
    for (;;) {
        hs = me->h_prop;
        clipped = me->nx == 0 || hs >= t_stop - t - 1e-12 * h_comm;
        if (clipped) hs = t_stop - t;
        if (me->nx == 0) { err = 0.0; break; }
        if ((st = dopri_stages(me, t, hs, &err))) return st;
        if ((st = check_finite(me, t + hs))) return st;
        if (err <= 1.0) break;
        me->n_rejected++;
        me->h_prop = next_step(me, hs, err, 0);
        if (me->h_prop < 1e-14 * h_comm || t + me->h_prop == t)
            return fail(me, ME_ERR_STIFF, t, "step size underflow at t=%.9g s", t);
    }
    me->n_steps++;
    if (me->nx > 0) {
        const double h_next = next_step(me, hs, err, 1);
        me->h_prop = clipped ? fmax(h_next, me->h_prop) : h_next;
        if ((st = check_stiff(me, hs, h_comm, t))) return st;
    }
    st = after_step(me, t, hs, &t_new);
    if (st == 1) *need_k1 = 1;
    if (st > 1) return st;
    if (clipped && st != 1) me->t = t_stop; /* exact end point */
    return 0;
}

/* fmi2DoStep-shaped: integrate over [t, t + h). */
int me_do_step(me_adapter *me, double t, double h, int no_prior)
{
    const double t_end = t + h;
    long steps = 0;
    int st, need_k1 = 1;
    (void)no_prior;
    me->t = t;
    if (me->h_prop <= 0.0) me->h_prop = h;
    while (me->t < t_end) {
        double t_stop = t_end;
        if (++steps > MAX_STEPS_PER_CALL)
            return fail(me, ME_ERR_STEPS, me->t, "more than %d steps or events in one "
                        "communication step at t=%.9g s", MAX_STEPS_PER_CALL, me->t);
        if (me->time_event_defined && me->time_event <= me->t) {
            const double te = me->t;
            if ((st = set_point(me, te, me->x))) return st;
            if ((st = event_iteration(me, te))) return st;
            need_k1 = 1;
            continue;
        }
        if (me->time_event_defined && me->time_event < t_end) t_stop = me->time_event;
        if ((st = one_step(me, t_stop, h, &need_k1))) return st;
    }
    if (me->time_event_defined && me->time_event <= t_end) {
        if ((st = set_point(me, t_end, me->x))) return st;
        if ((st = event_iteration(me, t_end))) return st;
    }
    return finish_step(me, t_end);
}

static int input_slot(me_adapter *me, unsigned int vr)
{
    int i;
    for (i = 0; i < me->n_in; ++i)
        if (me->in_vr[i] == vr) return i;
    if (me->n_in == MAX_INPUTS) return -1;
    me->in_vr[me->n_in] = vr;
    me->in_val[me->n_in] = 0.0;
    me->in_slope[me->n_in] = 0.0;
    return me->n_in++;
}

/* fmi2SetReal-shaped, for inputs: held from now on (slope reset), passed to the FMU. */
int me_set_real(me_adapter *me, const unsigned int *vr, size_t n, const double *value)
{
    size_t i;
    int slot;
    for (i = 0; i < n; ++i) {
        if ((slot = input_slot(me, vr[i])) < 0)
            return fail(me, ME_ERR_FMI, me->t, "more than %d inputs", MAX_INPUTS);
        me->in_val[slot] = value[i];
        me->in_slope[slot] = 0.0;
    }
    me->sloped = 0;
    for (i = 0; i < (size_t)me->n_in; ++i)
        if (me->in_slope[i] != 0.0) me->sloped = 1;
    me->t_in = me->t;
    CHECK(fmu_set_real(me, vr, n, value), "SetReal", me->t);
    return 0;
}

/* fmi2SetRealInputDerivatives-shaped: first-order slopes of inputs (set before). */
int me_set_der(me_adapter *me, const unsigned int *vr, size_t n, const int *order,
               const double *value)
{
    size_t i;
    int slot;
    for (i = 0; i < n; ++i) {
        if (order[i] != 1)
            return fail(me, ME_ERR_FMI, me->t, "input derivatives of order %d are not "
                        "supported", order[i]);
        if ((slot = input_slot(me, vr[i])) < 0)
            return fail(me, ME_ERR_FMI, me->t, "more than %d inputs", MAX_INPUTS);
        me->in_slope[slot] = value[i];
        if (value[i] != 0.0) me->sloped = 1;
    }
    return 0;
}

/* fmi2GetReal-shaped: straight to the FMU (at the adapter's current point). */
int me_get_real(me_adapter *me, const unsigned int *vr, size_t n, double *value)
{
    CHECK(fmu_get_real(me, vr, n, value), "GetReal", me->t);
    return 0;
}

/* What failed: code (ME_ERR_*), time, message. */
const char *me_error(const me_adapter *me, int *code, double *t)
{
    *code = me->error_code;
    *t = me->error_time;
    return me->message;
}

/* counters: derivative evaluations, accepted steps, rejected steps, events */
void me_stats(const me_adapter *me, long *out)
{
    out[0] = me->n_rhs;
    out[1] = me->n_steps;
    out[2] = me->n_rejected;
    out[3] = me->n_events;
}

/* time of the last event iteration (NaN before any) */
double me_last_event(const me_adapter *me)
{
    return me->n_events ? me->last_event : NAN;
}

/* the current state vector (nx values) and the step size proposal */
double me_state(const me_adapter *me, double *x)
{
    memcpy(x, me->x, sizeof(double) * (size_t)(me->nx > 0 ? me->nx : 0));
    return me->h_prop;
}

/* ---- FMI 3.0 Co-Simulation behind the FMI 2.0 CS signatures ---------------------------- */

typedef struct {
    void *component;
    get_f64_t get_float64;
    set_f64_t set_float64;
    do_step3_t do_step;
    int slopes_requested; /* set_der was called with a non-zero slope (FMI 3 CS has none) */
    int error_code;
    double error_time;
    char message[256];
} cs3_adapter;

int cs3_get_real(cs3_adapter *cs, const unsigned int *vr, size_t n, double *value)
{
    return cs->get_float64(cs->component, vr, n, value, n);
}

int cs3_set_real(cs3_adapter *cs, const unsigned int *vr, size_t n, const double *value)
{
    return cs->set_float64(cs->component, vr, n, value, n);
}

/* FMI 3.0 CS takes no input derivatives: held inputs; a non-zero slope is recorded */
int cs3_set_der(cs3_adapter *cs, const unsigned int *vr, size_t n, const int *order,
                const double *value)
{
    size_t i;
    (void)vr; (void)order;
    for (i = 0; i < n; ++i)
        if (value[i] != 0.0) cs->slopes_requested = 1;
    return 0;
}

static int cs3_fail(cs3_adapter *cs, int code, double t, const char *what)
{
    cs->error_code = code;
    cs->error_time = t;
    snprintf(cs->message, sizeof cs->message, "%s at t=%.9g s", what, t);
    return FMI_ERROR;
}

/* fmi3DoStep over [t, t + h); an early return or a terminate request is an error */
int cs3_do_step(cs3_adapter *cs, double t, double h, int no_prior)
{
    bool event = false, terminate = false, early = false;
    double last = t;
    int st = cs->do_step(cs->component, t, h, no_prior != 0, &event, &terminate, &early, &last);
    if (st > 1) {
        snprintf(cs->message, sizeof cs->message, "fmi3DoStep returned status %d at t=%.9g s",
                 st, t);
        cs->error_code = ME_ERR_FMI;
        cs->error_time = t;
        return st;
    }
    if (terminate) return cs3_fail(cs, ME_ERR_TERMINATED, t, "the FMU terminated the simulation");
    if (early) return cs3_fail(cs, ME_ERR_STEPS, last, "fmi3DoStep returned early");
    return st;
}
