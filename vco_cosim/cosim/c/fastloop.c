/*
 * Compiled master loop of vco-cosim: N coupled communication steps with a library
 * controller (the kernel vco_cosim/control/c/vco_ctl.c: every designed kind), calling the
 * FMUs' FMI 2.0 Co-Simulation functions directly. cosim/fastpath.py compiles this file
 * with the kernel's header and source in front of it (one translation unit).
 *
 * Step order (docs/architecture.md), at t_k = k h:
 *   read structure x, v, a (a reflects the command held over [t_{k-1}, t_k));
 *   record them; stop if |a| > bound or x, v, a not finite (control, force stay NaN);
 *   y = a + noise[k];  u = vco_ctl_step(ctrl, y) (output, then the state's advance);
 *   stop if u is not finite;
 *   coupled: set (u, x, v) on the actuator (+ host slopes v, a), read its force F,
 *            stop if F is not finite; doStep the actuator, read its end force F_end
 *            (predictor coupling);
 *   set (F or u, d_k) on the structure, with the slopes (F_end - F)/h and
 *   (d_{k+1} - d_k)/h where enabled; doStep the structure over [t_k, t_k + h).
 * The Python path in vco_cosim/cosim/master.py does exactly the same; a test proves it.
 *
 * Breadcrumb (vco_cosim/cosim/breadcrumb.py): before every FMI call the loop adds 1 to
 * crumb->seq and stores the call's code in crumb->state (the slave's crumb_base | call id),
 * and the step's time once per step; vco_run negates the state when it returns, so a
 * supervising parent can tell "stuck in this call" from "returned".
 *
 * dist, noise and the record hold one chunk: they are indexed by k - k_begin.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "../../control/c/vco_ctl.h"

/* No SLP vectorisation of the loop (GCC -O2 has it since 12): it reads pairs of the values
 * an FMU has just stored one by one as a 16-byte load, which store forwarding cannot serve
 * (a stall on every step). Vectorising reorders no arithmetic: the results are the same. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-tree-slp-vectorize")
#endif

typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*set_der_t)(void *, const unsigned int *, size_t, const int *, const double *);
typedef int (*do_step_t)(void *, double, double, int);

typedef struct {
    void *component;
    get_real_t get_real;
    set_real_t set_real;
    set_der_t set_der;
    do_step_t do_step;
    unsigned int out_vr[3]; /* structure/rig: x, v, a; actuator: F */
    unsigned int in_vr[3];  /* structure: F_actuator, F_disturbance; rig: u, F_disturbance;
                               actuator: u, x_host, v_host */
    long crumb_base;        /* breadcrumb code of the slave (its label index << 8) */
} vco_slave;

typedef struct {
    volatile long seq;   /* +1 before every FMI call */
    volatile long state; /* +code during a call, -code after vco_run returned */
    volatile double t;   /* simulated time of the current step */
} vco_crumb;

/* call ids: positions in breadcrumb.CALLS (tests/cosim/test_isolation.py checks them) */
enum { CRUMB_GET_REAL = 6, CRUMB_SET_REAL = 7, CRUMB_SET_DER = 8, CRUMB_DO_STEP = 9 };
/* seq counts in a register (crumb_seq, loaded once per vco_run): the stores are the same,
 * without a load of the volatile field before each */
#define MARK(sl, call) (crumb->seq = ++crumb_seq, crumb->state = (sl)->crumb_base | (call))

typedef struct {
    double *disturbance, *control, *acceleration, *acceleration_true;
    double *displacement, *velocity, *force;
} vco_record;

enum { VCO_DONE = 0, VCO_DIVERGED = 1, VCO_FMI_ERROR = 2 };
enum {
    CALL_STRUCT_GET = 1, CALL_ACT_SET, CALL_ACT_GET, CALL_STRUCT_SET, CALL_STRUCT_DER,
    CALL_STRUCT_STEP, CALL_ACT_STEP, CALL_ACT_DER
};

/* Size of the controller struct, so the caller can hold one (cosim/fastpath.py). */
long vco_ctl_struct_size(void)
{
    return (long)sizeof(vco_ctl);
}

#define FAIL(call, st) do { *fail_call = (call); *fail_status = (st); *k_stop = k; \
                            return VCO_FMI_ERROR; } while (0)

/* flags: 1 = disturbance slope, 2 = force slope from the actuator's end force,
 *        4 = host-motion slopes (v_k, a_k) on the actuator. */
enum { INTERP_D = 1, PREDICT_F = 2, HOST_SLOPES = 4 };

/* Run steps k_begin .. k_end - 1 (dist[0] = d_{k_begin}, noise[0] and the record's rows
 * 0 .. k_end - k_begin - 1 likewise). act == NULL: s is a monolithic rig FMU. */
static int run_steps(const vco_slave *s, const vco_slave *act, vco_ctl *ctrl,
                     const double *dist, const double *noise, double h, long k_begin,
                     long k_end, double bound, int flags, vco_record *rec,
                     long *k_stop, int *fail_call, int *fail_status, vco_crumb *crumb)
{
    static const int order1[2] = {1, 1};
    double out[3], in[3], slopes[2], F, F_end;
    long k, crumb_seq = crumb->seq;
    int st;

    for (k = k_begin; k < k_end; ++k) {
        const long j = k - k_begin;
        double t = (double)k * h, x, v, a, y, u, d = dist[j];
        crumb->t = t;
        MARK(s, CRUMB_GET_REAL);
        st = s->get_real(s->component, s->out_vr, 3, out);
        if (st > 1) FAIL(CALL_STRUCT_GET, st);
        x = out[0]; v = out[1]; a = out[2];
        y = a + noise[j];
        rec->disturbance[j] = d;
        rec->acceleration[j] = y;
        rec->acceleration_true[j] = a;
        rec->displacement[j] = x;
        rec->velocity[j] = v;
        if (!(fabs(a) <= bound) || !isfinite(x) || !isfinite(v)) {
            *k_stop = k;
            return VCO_DIVERGED;
        }
        u = ctl_step(ctrl, y); /* vco_ctl_step, called directly (same translation unit) */
        rec->control[j] = u;
        if (!isfinite(u)) {
            *k_stop = k;
            return VCO_DIVERGED;
        }
        slopes[0] = 0.0;
        if (act) {
            in[0] = u; in[1] = x; in[2] = v;
            MARK(act, CRUMB_SET_REAL);
            st = act->set_real(act->component, act->in_vr, 3, in);
            if (st > 1) FAIL(CALL_ACT_SET, st);
            if (flags & HOST_SLOPES) {
                slopes[0] = v; slopes[1] = a;
                MARK(act, CRUMB_SET_DER);
                st = act->set_der(act->component, &act->in_vr[1], 2, order1, slopes);
                if (st > 1) FAIL(CALL_ACT_DER, st);
                slopes[0] = 0.0;
            }
            MARK(act, CRUMB_GET_REAL);
            st = act->get_real(act->component, act->out_vr, 1, &F);
            if (st > 1) FAIL(CALL_ACT_GET, st);
            rec->force[j] = F;
            if (!isfinite(F)) {
                *k_stop = k;
                return VCO_DIVERGED;
            }
            MARK(act, CRUMB_DO_STEP);
            st = act->do_step(act->component, t, h, 1);
            if (st > 1) FAIL(CALL_ACT_STEP, st);
            if (flags & PREDICT_F) {
                MARK(act, CRUMB_GET_REAL);
                st = act->get_real(act->component, act->out_vr, 1, &F_end);
                if (st > 1) FAIL(CALL_ACT_GET, st);
                slopes[0] = (F_end - F) / h;
            }
            in[0] = F;
        } else {
            F = NAN;
            in[0] = u;
        }
        rec->force[j] = F;
        in[1] = d;
        MARK(s, CRUMB_SET_REAL);
        st = s->set_real(s->component, s->in_vr, 2, in);
        if (st > 1) FAIL(CALL_STRUCT_SET, st);
        if (flags & (INTERP_D | PREDICT_F)) {
            slopes[1] = (flags & INTERP_D) ? (dist[j + 1] - d) / h : 0.0;
            MARK(s, CRUMB_SET_DER);
            st = s->set_der(s->component, s->in_vr, 2, order1, slopes);
            if (st > 1) FAIL(CALL_STRUCT_DER, st);
        }
        MARK(s, CRUMB_DO_STEP);
        st = s->do_step(s->component, t, h, 1);
        if (st > 1) FAIL(CALL_STRUCT_STEP, st);
    }
    *k_stop = k_end;
    return VCO_DONE;
}

/* Run steps k_begin .. k_end - 1 (chunk-local arrays, see run_steps) and mark the crumb's
 * last call as returned. act == NULL: s is a monolithic rig FMU. */
int vco_run(const vco_slave *s, const vco_slave *act, vco_ctl *ctrl,
            const double *dist, const double *noise, double h, long k_begin, long k_end,
            double bound, int flags, vco_record *rec,
            long *k_stop, int *fail_call, int *fail_status, vco_crumb *crumb)
{
    int result = run_steps(s, act, ctrl, dist, noise, h, k_begin, k_end, bound, flags, rec,
                           k_stop, fail_call, fail_status, crumb);
    if (crumb->state > 0)
        crumb->state = -crumb->state;
    return result;
}
