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
#define P VCO_CTL_P
#define ADAPTIVE_LEN (3 + 2 * P * P + 4 * P + 4 + 3 * P + 4)

static void copy_real(vco_real *dst, const double *src, long n)
{
    long i;
    for (i = 0; i < n; ++i)
        dst[i] = (vco_real)src[i];
}

/* sum_j row[j] x[j], left to right (the order of the Python blocks) */
static inline vco_real dot(const vco_real *row, const vco_real *x, long n)
{
    long j;
    vco_real s = 0;
    for (j = 0; j < n; ++j)
        s += row[j] * x[j];
    return s;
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


/* --- VCO-LQR-A: the guard (Routh-Hurwitz, no LAPACK) ------------------------------------ */

/* D^-1 M D with D a diagonal of powers of two (exact, the eigenvalues stay), rows and
 * columns of similar size, so the principal minors below lose no digits to scaling. */
static void balance(double *m)
{
    int changed = 1, sweeps = 0, i, j;
    while (changed && sweeps++ < 64) {
        changed = 0;
        for (i = 0; i < P; ++i) {
            double r = 0.0, c = 0.0, f = 1.0;
            for (j = 0; j < P; ++j)
                if (j != i) {
                    r += fabs(m[i * P + j]);
                    c += fabs(m[j * P + i]);
                }
            if (r == 0.0 || c == 0.0)
                continue;
            while (c * f * 2.0 < r / (f * 2.0))
                f *= 2.0;
            while (c * f / 2.0 > r * 2.0 / f)
                f /= 2.0;
            if (f != 1.0 && (c * f + r / f) < 0.95 * (c + r)) {
                changed = 1;
                for (j = 0; j < P; ++j) {
                    m[i * P + j] /= f;
                    m[j * P + i] *= f;
                }
            }
        }
    }
}

/* Determinant of the principal submatrix of m on the rows/columns in mask (Gaussian
 * elimination with partial pivoting). */
static double principal_minor(const double *m, unsigned mask)
{
    double a[P * P], det = 1.0;
    int idx[P], n = 0, i, j, k;
    for (i = 0; i < P; ++i)
        if (mask & (1u << i))
            idx[n++] = i;
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            a[i * n + j] = m[idx[i] * P + idx[j]];
    for (k = 0; k < n; ++k) {
        int piv = k;
        for (i = k + 1; i < n; ++i)
            if (fabs(a[i * n + k]) > fabs(a[piv * n + k]))
                piv = i;
        if (a[piv * n + k] == 0.0)
            return 0.0;
        if (piv != k) {
            for (j = 0; j < n; ++j) {
                double t = a[k * n + j];
                a[k * n + j] = a[piv * n + j];
                a[piv * n + j] = t;
            }
            det = -det;
        }
        det *= a[k * n + k];
        for (i = k + 1; i < n; ++i) {
            double f = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; ++j)
                a[i * n + j] -= f * a[k * n + j];
        }
    }
    return det;
}

/* All eigenvalues of the 4 x 4 m in Re s < 0: det(sI - m) = s^4 + a1 s^3 + ... + a4 with
 * a_k = (-1)^k (sum of the k x k principal minors), and Routh-Hurwitz: a_k > 0,
 * a1 a2 - a3 > 0, a1 a2 a3 - a3^2 - a1^2 a4 > 0. The verdict can differ from an eigenvalue
 * test only where a pole is within rounding of the imaginary axis. */
static int hurwitz(const double *matrix)
{
    double m[P * P], e[P + 1] = {0.0, 0.0, 0.0, 0.0, 0.0};
    unsigned mask;
    int i;
    for (i = 0; i < P * P; ++i)
        m[i] = matrix[i];
    balance(m);
    for (mask = 1; mask < (1u << P); ++mask) {
        int bits = 0;
        for (i = 0; i < P; ++i)
            bits += (mask >> i) & 1u;
        e[bits] += principal_minor(m, mask);
    }
    {
        double a1 = -e[1], a2 = e[2], a3 = -e[3], a4 = e[4];
        if (!(a1 > 0.0 && a2 > 0.0 && a3 > 0.0 && a4 > 0.0))
            return 0;
        return a1 * a2 - a3 > 0.0 && a1 * a2 * a3 - a3 * a3 - a1 * a1 * a4 > 0.0;
    }
}

int vco_ctl_adaptive_stable(const vco_ctl *c, const double *theta)
{
    const vco_ctl_spsa *t = &c->spsa;
    double m[P * P];
    int i, j;
    if (!t->observer_stable)
        return 0;
    for (i = 0; i < P; ++i)
        for (j = 0; j < P; ++j)
            m[i * P + j] = t->A[i * P + j] + t->B2[i] * ((1.0 + theta[j]) * t->K0[j]);
    return hurwitz(m);
}

/* --- VCO-LQR-A: gain, observer, tuning ------------------------------------------------- */

/* SplitMix64: one 64-bit word per call */
static unsigned long long splitmix64(unsigned long long *state)
{
    unsigned long long z = (*state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Inverse of the 4 x 4 a (Gauss-Jordan, partial pivoting) into inv; 0 if singular. */
static int invert(double *a, double *inv)
{
    int i, j, k;
    for (i = 0; i < P; ++i)
        for (j = 0; j < P; ++j)
            inv[i * P + j] = (i == j) ? 1.0 : 0.0;
    for (k = 0; k < P; ++k) {
        int piv = k;
        double d;
        for (i = k + 1; i < P; ++i)
            if (fabs(a[i * P + k]) > fabs(a[piv * P + k]))
                piv = i;
        if (a[piv * P + k] == 0.0)
            return 0;
        for (j = 0; j < P; ++j) {
            double t = a[k * P + j];
            a[k * P + j] = a[piv * P + j];
            a[piv * P + j] = t;
            t = inv[k * P + j];
            inv[k * P + j] = inv[piv * P + j];
            inv[piv * P + j] = t;
        }
        d = a[k * P + k];
        for (j = 0; j < P; ++j) {
            a[k * P + j] /= d;
            inv[k * P + j] /= d;
        }
        for (i = 0; i < P; ++i)
            if (i != k) {
                double f = a[i * P + k];
                for (j = 0; j < P; ++j) {
                    a[i * P + j] -= f * a[k * P + j];
                    inv[i * P + j] -= f * inv[k * P + j];
                }
            }
    }
    return 1;
}

/* K = (1 + theta) K_initial (5.8) and the observer's (I - T/2 (A_o + B_u K))^-1 */
void vco_ctl_adaptive_apply(vco_ctl *c, const double *theta)
{
    vco_ctl_spsa *t = &c->spsa;
    const double h = 0.5 * c->sample_time;
    double k[P], a[P * P], inv[P * P];
    int i, j;
    for (j = 0; j < P; ++j) {
        t->applied[j] = theta[j];
        k[j] = (1.0 + theta[j]) * t->K0[j];
        c->K[j] = (vco_real)k[j];
    }
    for (i = 0; i < P; ++i)
        for (j = 0; j < P; ++j)
            a[i * P + j] = (i == j ? 1.0 : 0.0) - h * (t->Ao[i * P + j] + t->Bu[i] * k[j]);
    if (!invert(a, inv))
        for (i = 0; i < P * P; ++i)
            inv[i] = NAN; /* a singular observer: the commands turn NaN, the loop stops */
    copy_real(c->Minv, inv, P * P);
}

static void clip(const vco_ctl_spsa *t, const double *v, double *out)
{
    int i;
    for (i = 0; i < P; ++i)
        out[i] = v[i] < t->lower[i] ? t->lower[i] : (v[i] > t->upper[i] ? t->upper[i] : v[i]);
}

/* the next proposal: Delta_k from one SplitMix64 word, then the + point */
static void ask(vco_ctl *c)
{
    vco_ctl_spsa *t = &c->spsa;
    unsigned long long word = splitmix64(&t->rng);
    double point[P];
    int i;
    for (i = 0; i < P; ++i) {
        t->delta[i] = ((word >> i) & 1ULL) ? 1.0 : -1.0;
        point[i] = t->theta[i] + t->c * t->delta[i];
    }
    t->side = 0;
    vco_ctl_adaptive_apply(c, point);
}

/* delta of (5.6), as numpy's sign(x) min(|x|, d) (NaN stays NaN) */
static double saturate(double x, double d)
{
    if (isnan(x))
        return x;
    return (x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0)) * (fabs(x) < d ? fabs(x) : d);
}

/* NLSPSA (5.5)-(5.6) with the losses of the + and - evaluations; the guard */
static void tell(vco_ctl *c)
{
    vco_ctl_spsa *t = &c->spsa;
    double v0 = t->values[0], v1 = t->values[1], mean = 0.5 * (v0 + v1);
    double step[P], cand[P];
    int i, finite = 1;
    if (t->relative && isfinite(mean) && mean > 0.0) {
        v0 /= mean;
        v1 /= mean;
    }
    for (i = 0; i < P; ++i) {
        double g = (v0 - v1) / (2.0 * t->c) / t->delta[i];
        step[i] = saturate(t->a * g, t->d);
        finite = finite && isfinite(step[i]);
    }
    if (finite) {
        for (i = 0; i < P; ++i)
            cand[i] = t->theta[i] - step[i];
        clip(t, cand, cand);
        if (t->guard && !vco_ctl_adaptive_stable(c, cand)) {
            finite = 0;
            t->guard_rejections++;
        }
    }
    for (i = 0; i < P; ++i)
        cand[i] = t->theta[i] - (finite ? step[i] : 0.0);
    clip(t, cand, t->theta);
    t->iteration++;
}

/* the end of an evaluation of m samples: L-hat (5.7), the next point */
static void close_evaluation(vco_ctl *c)
{
    vco_ctl_spsa *t = &c->spsa;
    double value = t->acc * c->sample_time, point[P];
    int i;
    t->acc = 0.0;
    if (!t->enabled)
        return;
    t->values[t->side] = value;
    if (t->side == 0) {
        t->side = 1;
        for (i = 0; i < P; ++i)
            point[i] = t->theta[i] - t->c * t->delta[i];
        vco_ctl_adaptive_apply(c, point);
        return;
    }
    tell(c);
    ask(c);
}

/* x_hat_k = M (s_{k-1} + T/2 L y_k), u_k = K_k x_hat_k */
static vco_real adaptive_estimate(const vco_ctl *c, vco_real y, vco_real *x_hat)
{
    vco_real v[P];
    int i;
    for (i = 0; i < P; ++i)
        v[i] = c->x[i] + c->hL[i] * y;
    for (i = 0; i < P; ++i)
        x_hat[i] = dot(c->Minv + i * P, v, P);
    return dot(c->K, x_hat, P);
}

/* s_k = x_hat_k + T/2 (A_o x_hat_k + L y_k + B_u u_k); sum y^2; the evaluation's end */
static void adaptive_advance(vco_ctl *c, vco_real y, const vco_real *x_hat, vco_real u)
{
    const vco_real h = (vco_real)(0.5 * c->sample_time);
    vco_ctl_spsa *t = &c->spsa;
    int i;
    for (i = 0; i < P; ++i) {
        vco_real r = dot(c->A + i * P, x_hat, P) + c->B[i] * y + c->Gu[i] * u;
        c->x[i] = x_hat[i] + h * r;
    }
    t->acc += (double)y * (double)y;
    t->sample++;
    if (!t->external && t->sample % t->m == 0)
        close_evaluation(c);
}

static int init_adaptive(vco_ctl *c, const double *p, long n_params)
{
    vco_ctl_spsa *t = &c->spsa;
    int i;
    if (n_params < ADAPTIVE_LEN)
        return VCO_CTL_ERR_SHORT;
    if (n_params > ADAPTIVE_LEN)
        return VCO_CTL_ERR_LONG;
    p += 3;
    for (i = 0; i < P * P; ++i) {
        t->A[i] = p[i];
        t->Ao[i] = p[P * P + P + i];
    }
    for (i = 0; i < P; ++i) {
        t->B2[i] = p[P * P + i];
        t->Bu[i] = p[2 * P * P + P + i];
        t->L[i] = p[2 * P * P + 2 * P + i];
        t->K0[i] = p[2 * P * P + 3 * P + i];
    }
    p += 2 * P * P + 4 * P;
    t->a = p[0];
    t->c = p[1];
    t->d = p[2];
    if (!(p[3] >= 1.0 && p[3] < 1e15 && p[3] == floor(p[3])))
        return VCO_CTL_ERR_VALUE;
    t->m = (long)p[3];
    p += 4;
    for (i = 0; i < P; ++i) {
        t->lower[i] = p[i];
        t->upper[i] = p[P + i];
        t->theta0[i] = p[2 * P + i];
        if (!(t->lower[i] < t->upper[i]))
            return VCO_CTL_ERR_VALUE;
    }
    p += 3 * P;
    if (!(p[0] >= 0.0 && p[0] < 9007199254740992.0 && p[0] == floor(p[0])))
        return VCO_CTL_ERR_VALUE;
    t->seed = (unsigned long long)p[0];
    t->guard = p[1] != 0.0;
    t->relative = p[2] != 0.0;
    t->enabled = p[3] != 0.0;
    t->external = 0;
    t->observer_stable = hurwitz(t->Ao);
    c->n = P;
    for (i = 0; i < P; ++i) {
        c->hL[i] = (vco_real)(0.5 * c->sample_time * t->L[i]);
        c->B[i] = (vco_real)t->L[i];
        c->Gu[i] = (vco_real)t->Bu[i];
    }
    copy_real(c->A, t->Ao, P * P);
    return VCO_CTL_OK;
}

static void reset_adaptive(vco_ctl *c)
{
    vco_ctl_spsa *t = &c->spsa;
    int i;
    for (i = 0; i < P; ++i)
        t->theta[i] = t->theta0[i];
    t->rng = t->seed;
    t->acc = 0.0;
    t->sample = t->iteration = t->guard_rejections = 0;
    t->side = 0;
    if (t->enabled)
        ask(c);
    else
        vco_ctl_adaptive_apply(c, t->theta0);
}

void vco_ctl_adaptive_external(vco_ctl *c, int external)
{
    c->spsa.external = external;
}

void vco_ctl_adaptive_theta(const vco_ctl *c, double *theta)
{
    int i;
    for (i = 0; i < P; ++i)
        theta[i] = c->spsa.theta[i];
}

double vco_ctl_adaptive_take_sum(vco_ctl *c)
{
    double sum = c->spsa.acc;
    c->spsa.acc = 0.0;
    return sum;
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
    else if (params[1] == VCO_CTL_ADAPTIVE_LQR)
        result = init_adaptive(c, params, n_params);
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
    if (c->kind == VCO_CTL_ADAPTIVE_LQR)
        reset_adaptive(c);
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

/* Inlined where called with a constant n, so that the compiler unrolls its loops. */
#if defined(__GNUC__)
#define VCO_INLINE static inline __attribute__((always_inline))
#else
#define VCO_INLINE static inline
#endif

/* x_{k+1} = A x_k + B y_k for a state of n */
VCO_INLINE void advance_n(vco_ctl *c, vco_real y, long n)
{
    long i;
    for (i = 0; i < n; ++i)
        c->work[i] = dot(c->A + i * n, c->x, n) + c->B[i] * y;
    for (i = 0; i < n; ++i)
        c->x[i] = c->work[i];
}

/* advance_n with the small state dimensions spelt out (the same operations in the same
 * order, so the same results; only the loop overhead goes) */
static void linear_advance(vco_ctl *c, vco_real y)
{
    switch (c->n) {
    case 1: advance_n(c, y, 1); break;
    case 2: advance_n(c, y, 2); break;
    case 3: advance_n(c, y, 3); break;
    case 4: advance_n(c, y, 4); break;
    case 5: advance_n(c, y, 5); break;
    case 6: advance_n(c, y, 6); break;
    default: advance_n(c, y, c->n); break;
    }
}

/* u_k = C x_k + D y_k, small state dimensions spelt out as in linear_advance */
static vco_real linear_output(const vco_ctl *c, vco_real y)
{
    switch (c->n) {
    case 1: return dot(c->C, c->x, 1) + c->D * y;
    case 2: return dot(c->C, c->x, 2) + c->D * y;
    case 3: return dot(c->C, c->x, 3) + c->D * y;
    case 4: return dot(c->C, c->x, 4) + c->D * y;
    case 5: return dot(c->C, c->x, 5) + c->D * y;
    case 6: return dot(c->C, c->x, 6) + c->D * y;
    default: return dot(c->C, c->x, c->n) + c->D * y;
    }
}

/* vco_ctl_output and vco_ctl_step as static functions: a caller compiled in the same
 * translation unit (the compiled master loop, cosim/c/fastloop.c) calls ctl_step directly
 * and can inline it, where a call of the exported symbol in a shared library goes through
 * the PLT. */
static vco_real ctl_output(const vco_ctl *c, vco_real y)
{
    vco_real x_hat[P];
    if (c->kind == VCO_CTL_SMC)
        return smc_output(c);
    if (c->kind == VCO_CTL_ADAPTIVE_LQR)
        return adaptive_estimate(c, y, x_hat);
    return linear_output(c, y);
}

static vco_real ctl_step(vco_ctl *c, vco_real y)
{
    vco_real x_hat[P], u;
    if (c->kind == VCO_CTL_ADAPTIVE_LQR) {
        u = adaptive_estimate(c, y, x_hat);
        adaptive_advance(c, y, x_hat, u);
        return u;
    }
    u = ctl_output(c, y);
    if (c->kind == VCO_CTL_SMC)
        smc_advance(c, y, u);
    else
        linear_advance(c, y);
    return u;
}

vco_real vco_ctl_output(const vco_ctl *c, vco_real y)
{
    return ctl_output(c, y);
}

void vco_ctl_advance(vco_ctl *c, vco_real y)
{
    vco_real x_hat[P];
    if (c->kind == VCO_CTL_ADAPTIVE_LQR) {
        vco_real u = adaptive_estimate(c, y, x_hat);
        adaptive_advance(c, y, x_hat, u);
    } else if (c->kind == VCO_CTL_SMC)
        smc_advance(c, y, smc_output(c));
    else
        linear_advance(c, y);
}

vco_real vco_ctl_step(vco_ctl *c, vco_real y)
{
    return ctl_step(c, y);
}
