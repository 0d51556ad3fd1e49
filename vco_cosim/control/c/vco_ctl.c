/*
 * vco_ctl: the controller kernel (layout of params and the laws: vco_ctl.h).
 * Dependency-free C99 (libm only); no allocation; the step path has no branches on size
 * beyond the state dimension n.
 */
#include "vco_ctl.h"

#include <math.h>

#define LINEAR_HEAD 4 /* version, kind, Ts, n */
#define SMC_N 4
#define SMC_LEN (3 + SMC_N * SMC_N + 4 * SMC_N + 3)

static void copy_real(vco_real *dst, const double *src, long n)
{
    long i;
    for (i = 0; i < n; ++i)
        dst[i] = (vco_real)src[i];
}

static int init_linear(vco_ctl *c, const double *p, long n_params)
{
    long n, nn;
    if (n_params < LINEAR_HEAD + 1)
        return VCO_CTL_ERR_SHORT;
    if (!(p[3] >= 0.0 && p[3] <= VCO_CTL_MAX_N) || p[3] != floor(p[3]))
        return VCO_CTL_ERR_SIZE;
    n = (long)p[3];
    nn = n * n;
    if (n_params < LINEAR_HEAD + nn + 2 * n + 1)
        return VCO_CTL_ERR_SHORT;
    if (n_params > LINEAR_HEAD + nn + 2 * n + 1)
        return VCO_CTL_ERR_LONG;
    p += LINEAR_HEAD;
    c->n = n;
    copy_real(c->A, p, nn);
    copy_real(c->B, p + nn, n);
    copy_real(c->C, p + nn + n, n);
    c->D = (vco_real)p[nn + 2 * n];
    return VCO_CTL_OK;
}

static int init_smc(vco_ctl *c, const double *p, long n_params)
{
    const long n = SMC_N;
    if (n_params < SMC_LEN)
        return VCO_CTL_ERR_SHORT;
    if (n_params > SMC_LEN)
        return VCO_CTL_ERR_LONG;
    p += 3;
    c->n = n;
    copy_real(c->A, p, n * n);
    copy_real(c->B, p + n * n, n);
    copy_real(c->Gu, p + n * n + n, n);
    copy_real(c->C, p + n * n + 2 * n, n);
    copy_real(c->Sa, p + n * n + 3 * n, n);
    p += n * n + 4 * n;
    if (!(p[1] > 0.0 && p[1] < 1.0 && p[2] > 0.0))
        return VCO_CTL_ERR_VALUE;
    c->gain = (vco_real)p[0];
    c->alpha = (vco_real)p[1];
    c->delta = (vco_real)p[2];
    return VCO_CTL_OK;
}

int vco_ctl_init(vco_ctl *c, const double *params, long n_params)
{
    int result;
    if (n_params < 3)
        return VCO_CTL_ERR_SHORT;
    if (params[0] != VCO_CTL_VERSION)
        return VCO_CTL_ERR_VERSION;
    if (!(params[2] > 0.0 && isfinite(params[2])))
        return VCO_CTL_ERR_VALUE;
    c->sample_time = params[2];
    c->kind = (int)params[1];
    if (params[1] == VCO_CTL_LINEAR)
        result = init_linear(c, params, n_params);
    else if (params[1] == VCO_CTL_SMC)
        result = init_smc(c, params, n_params);
    else
        result = VCO_CTL_ERR_KIND;
    if (result == VCO_CTL_OK)
        vco_ctl_reset(c);
    return result;
}

void vco_ctl_reset(vco_ctl *c)
{
    long i;
    for (i = 0; i < VCO_CTL_MAX_N; ++i)
        c->x[i] = 0;
}

/* sum_j row[j] x[j], left to right (the order of the Python blocks) */
static vco_real dot(const vco_real *row, const vco_real *x, long n)
{
    long j;
    vco_real s = 0;
    for (j = 0; j < n; ++j)
        s += row[j] * x[j];
    return s;
}

/* (3.55)-(3.56) on x_hat_k: u = -Sa x - gain |sigma|^alpha ||x|| tanh(sigma / delta) */
static vco_real smc_output(const vco_ctl *c)
{
    const vco_real *x = c->x;
    vco_real sigma = dot(c->C, x, SMC_N);
    vco_real u_l = -dot(c->Sa, x, SMC_N);
    vco_real norm = (vco_real)sqrt(dot(x, x, SMC_N));
    vco_real sw = c->gain * (vco_real)pow(fabs(sigma), c->alpha) * norm;
    return u_l - sw * (vco_real)tanh(sigma / c->delta);
}

/* x_hat_{k+1} = Phi x_hat_k + G_y y_k + G_u u_k */
static void smc_advance(vco_ctl *c, vco_real y, vco_real u)
{
    long i;
    for (i = 0; i < SMC_N; ++i)
        c->work[i] = dot(c->A + i * SMC_N, c->x, SMC_N) + c->B[i] * y + c->Gu[i] * u;
    for (i = 0; i < SMC_N; ++i)
        c->x[i] = c->work[i];
}

static void linear_advance(vco_ctl *c, vco_real y)
{
    long i, n = c->n;
    for (i = 0; i < n; ++i)
        c->work[i] = dot(c->A + i * n, c->x, n) + c->B[i] * y;
    for (i = 0; i < n; ++i)
        c->x[i] = c->work[i];
}

vco_real vco_ctl_output(const vco_ctl *c, vco_real y)
{
    if (c->kind == VCO_CTL_SMC)
        return smc_output(c);
    return dot(c->C, c->x, c->n) + c->D * y;
}

void vco_ctl_advance(vco_ctl *c, vco_real y)
{
    if (c->kind == VCO_CTL_SMC)
        smc_advance(c, y, smc_output(c));
    else
        linear_advance(c, y);
}

vco_real vco_ctl_step(vco_ctl *c, vco_real y)
{
    vco_real u = vco_ctl_output(c, y);
    if (c->kind == VCO_CTL_SMC)
        smc_advance(c, y, u);
    else
        linear_advance(c, y);
    return u;
}
