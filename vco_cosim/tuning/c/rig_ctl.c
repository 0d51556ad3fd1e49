/*
 * rig_ctl.c - a linear sampled rig (vco_cosim.tuning.linear_rig.SampledRig) closed with the
 * controller kernel (control/c/vco_ctl.[ch], every designed kind), one step at a time:
 *
 *     a_k = ca r_k,   y_k = a_k + noise_k,   u_k = vco_ctl_step(ctrl, y_k)  (0 if no ctrl)
 *     z_k = oc r_k + od [u_k, d_k, d_{k+1}]                               (extra outputs)
 *     r_{k+1} = A r_k + bu u_k + bd0 d_k + bd1 d_{k+1}
 *
 * The master's step order; the controller runs the same arithmetic as in the compiled FMU
 * loop (cosim/c/fastloop.c). A is given column-major (at[j * nr + i] = A[i][j]) so that
 * A r is a sum of columns, vectorisable across rows. r (length nr) is updated in place so
 * that consecutive calls continue one run (the compiled loops' window-by-window tuning of
 * VCO-LQR-A). Steps k0 .. k1-1 read d[k], d[k+1], noise[k] and write acc[k], u[k] (u may
 * be NULL) and z[k * nz + i]. The run stops early (return 1, *k_stop = k, row k written)
 * at the first k with |a_k| > bound or a non-finite a_k, u_k or z_k; else returns 0 and
 * *k_stop = k1. Built as one source with the kernel (cosim/fastpath.py loop_source).
 */
#include <math.h>

#include "../../control/c/vco_ctl.h"

#define RIG_CTL_MAX_NR 256

/* bytes of the kernel state the caller allocates (as in cosim/c/fastloop.c) */
long vco_ctl_struct_size(void)
{
    return (long)sizeof(vco_ctl);
}

int rig_ctl_run(long k0, long k1, long nr, const double *at, const double *bu,
                const double *bd0, const double *bd1, const double *ca, long nz,
                const double *oc, const double *od, vco_ctl *ctrl, double *r,
                const double *d, const double *noise, double bound, double *acc,
                double *u_rec, double *z, long *k_stop)
{
    double rn[RIG_CTL_MAX_NR];
    long k, i, j;
    if (nr > RIG_CTL_MAX_NR)
        return 2;
    for (k = k0; k < k1; ++k) {
        double a = 0.0, u = 0.0, d0 = d[k], d1 = d[k + 1];
        int bad;
        for (j = 0; j < nr; ++j)
            a += ca[j] * r[j];
        if (ctrl != 0)
            u = (double)vco_ctl_step(ctrl, (vco_real)(a + noise[k]));
        acc[k] = a;
        if (u_rec != 0)
            u_rec[k] = u;
        bad = !isfinite(a) || !isfinite(u) || fabs(a) > bound;
        for (i = 0; i < nz; ++i) {
            const double *ci = oc + i * nr;
            double s = 0.0;
            for (j = 0; j < nr; ++j)
                s += ci[j] * r[j];
            s += od[3 * i] * u + od[3 * i + 1] * d0 + od[3 * i + 2] * d1;
            z[k * nz + i] = s;
            bad = bad || !isfinite(s);
        }
        if (bad) {
            *k_stop = k;
            return 1;
        }
        for (i = 0; i < nr; ++i)
            rn[i] = 0.0;
        for (j = 0; j < nr; ++j) {
            const double *col = at + j * nr;
            const double rj = r[j];
            for (i = 0; i < nr; ++i)
                rn[i] += col[i] * rj;
        }
        for (i = 0; i < nr; ++i)
            r[i] = rn[i] + bu[i] * u + bd0[i] * d0 + bd1[i] * d1;
    }
    *k_stop = k1;
    return 0;
}
