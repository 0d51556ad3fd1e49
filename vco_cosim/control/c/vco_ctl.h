/*
 * vco_ctl: the library's controller blocks as one dependency-free C99 kernel.
 *
 * A block takes the measured acceleration y_k at t_k and returns the coil force u_k, held
 * over [t_k, t_{k+1}) (docs/architecture.md):
 *   u_k = vco_ctl_output(c, y_k)   -- no change of state;
 *   vco_ctl_advance(c, y_k)        -- state_{k+1} from (state_k, y_k);
 *   vco_ctl_step(c, y_k)           -- both, the block's step.
 *
 * Everything the law needs comes in one flat float64 array `params`
 * (vco_cosim/control/cexport.py: controller_params), laid out as
 *   [0] VCO_CTL_VERSION, [1] kind, [2] sample time Ts, then the kind's words:
 *   VCO_CTL_LINEAR: n, A (n x n, row-major), B (n), C (n), D
 *                   u = C xi + D y, xi <- A xi + B y;
 *   VCO_CTL_SMC:    Phi (4 x 4, row-major), G_y (4), G_u (4), S (4), S A / (S B2) (4),
 *                   k'' / (S B2), alpha, delta
 *                   (3.55)-(3.56) on the Kalman estimate x_hat_{k+1} = Phi x + G_y y + G_u u;
 *   VCO_CTL_ADAPTIVE_LQR (VCO-LQR-A, chapter 5, control/adaptive_lqr.py):
 *                   A (4 x 4), B2 (4) of the design plant (2.8), A_o = A - L Cy (4 x 4),
 *                   B_u = B2 - L Du (4), L (4), K_initial (4), a, c, d, m, lower (4),
 *                   upper (4), theta0 (4), seed (integer < 2^53), guard, relative, enabled.
 *                   Observer (Tustin) with u_k = K_k x_hat_k, K = (1 + theta) K_initial
 *                   (5.8); every m samples L-hat = Ts sum y^2 (5.7); after the + and the -
 *                   evaluation NLSPSA (5.5)-(5.6) updates theta (clipped to the bounds).
 *                   Delta_k: one SplitMix64 word per iteration (state starts at seed),
 *                   Delta_k,i = +1 if bit i is set, else -1 (tuning/spsa.py, the same).
 *                   Guard: an update whose design loop has eig(A + B2 K) or eig(A_o) with
 *                   Re >= 0 (the Tustin loop's pole on or outside |z| = 1) is rejected;
 *                   tested by Routh-Hurwitz on the characteristic polynomial (no LAPACK).
 * The coefficients are taken as given (controller_params checks them finite; a compiled loop
 * that runs a non-finite one stops at the first non-finite u, as its Python loop does).
 * No allocation: all storage is in struct vco_ctl (static maximum sizes, checked by
 * vco_ctl_init). Compile with -DVCO_CTL_FLOAT32 for single precision (vco_real = float);
 * params stay float64 and are rounded once, at init.
 */
#ifndef VCO_CTL_H
#define VCO_CTL_H

#ifdef VCO_CTL_FLOAT32
typedef float vco_real;
#else
typedef double vco_real;
#endif

#define VCO_CTL_VERSION 1
#define VCO_CTL_MAX_N 32 /* largest linear state dimension */

enum { VCO_CTL_LINEAR = 1, VCO_CTL_SMC = 2, VCO_CTL_ADAPTIVE_LQR = 3 };
#define VCO_CTL_P 4 /* states of the design plant, tuning parameters of VCO-LQR-A */

/* vco_ctl_init's results */
enum {
    VCO_CTL_OK = 0,
    VCO_CTL_ERR_SHORT = 1,   /* params shorter than the kind needs */
    VCO_CTL_ERR_VERSION = 2, /* unknown version word */
    VCO_CTL_ERR_KIND = 3,    /* unknown kind */
    VCO_CTL_ERR_SIZE = 4,    /* state dimension above VCO_CTL_MAX_N */
    VCO_CTL_ERR_VALUE = 5,   /* Ts not finite and > 0, or an smc law word out of range */
    VCO_CTL_ERR_LONG = 6     /* params longer than the kind's layout */
};

/* VCO-LQR-A's tuning (double, at the rate of its evaluations) */
typedef struct vco_ctl_spsa {
    double A[VCO_CTL_P * VCO_CTL_P], B2[VCO_CTL_P]; /* design plant, for the guard */
    double Ao[VCO_CTL_P * VCO_CTL_P], Bu[VCO_CTL_P], L[VCO_CTL_P], K0[VCO_CTL_P];
    double a, c, d, lower[VCO_CTL_P], upper[VCO_CTL_P], theta0[VCO_CTL_P];
    unsigned long long seed, rng; /* SplitMix64 state */
    long m;                       /* samples per evaluation */
    int guard, relative, enabled, external, observer_stable;
    /* state */
    double theta[VCO_CTL_P], delta[VCO_CTL_P], applied[VCO_CTL_P], values[2];
    double acc;                   /* sum of y^2 over the current evaluation */
    long sample, iteration, guard_rejections;
    int side;                     /* 0: theta + c Delta, 1: theta - c Delta */
} vco_ctl_spsa;

typedef struct vco_ctl {
    int kind;
    long n;                                  /* state dimension */
    double sample_time;
    vco_real A[VCO_CTL_MAX_N * VCO_CTL_MAX_N]; /* linear: A; smc: Phi */
    vco_real B[VCO_CTL_MAX_N];               /* linear: B; smc: G_y */
    vco_real C[VCO_CTL_MAX_N];               /* linear: C; smc: S */
    vco_real D;                              /* linear: D */
    vco_real Gu[VCO_CTL_MAX_N];              /* smc: G_u */
    vco_real Sa[VCO_CTL_MAX_N];              /* smc: S A / (S B2) */
    vco_real gain, alpha, delta;             /* smc: k''/(S B2), alpha, delta */
    vco_real Minv[VCO_CTL_P * VCO_CTL_P];    /* adaptive: (I - T/2 (A_o + B_u K))^-1 */
    vco_real K[VCO_CTL_P], hL[VCO_CTL_P];    /* adaptive: K_k, T/2 L */
    vco_ctl_spsa spsa;                       /* adaptive: tuning */
    vco_real x[VCO_CTL_MAX_N];               /* state: xi, x_hat or s */
    vco_real work[VCO_CTL_MAX_N];            /* scratch of advance */
} vco_ctl;

int vco_ctl_init(vco_ctl *c, const double *params, long n_params); /* 0 = ok */
void vco_ctl_reset(vco_ctl *c);
vco_real vco_ctl_output(const vco_ctl *c, vco_real y);
void vco_ctl_advance(vco_ctl *c, vco_real y);
vco_real vco_ctl_step(vco_ctl *c, vco_real y);

/* VCO-LQR-A only. A compiled loop may drive the tuning itself (external = 1): the kernel
 * then only sums y^2 and runs the observer at the gain it is given. */
void vco_ctl_adaptive_external(vco_ctl *c, int external);
double vco_ctl_adaptive_take_sum(vco_ctl *c);              /* sum y^2 so far; zeroes it */
void vco_ctl_adaptive_apply(vco_ctl *c, const double *theta); /* K = (1 + theta) K_initial */
int vco_ctl_adaptive_stable(const vco_ctl *c, const double *theta); /* the guard's verdict */
void vco_ctl_adaptive_theta(const vco_ctl *c, double *theta); /* the iterate theta_k */

#endif
