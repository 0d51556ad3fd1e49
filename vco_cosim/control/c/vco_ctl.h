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
 *                   (3.55)-(3.56) on the Kalman estimate x_hat_{k+1} = Phi x + G_y y + G_u u.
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

enum { VCO_CTL_LINEAR = 1, VCO_CTL_SMC = 2 };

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
    vco_real x[VCO_CTL_MAX_N];               /* state: xi or x_hat */
    vco_real work[VCO_CTL_MAX_N];            /* scratch of advance */
} vco_ctl;

int vco_ctl_init(vco_ctl *c, const double *params, long n_params); /* 0 = ok */
void vco_ctl_reset(vco_ctl *c);
vco_real vco_ctl_output(const vco_ctl *c, vco_real y);
void vco_ctl_advance(vco_ctl *c, vco_real y);
vco_real vco_ctl_step(vco_ctl *c, vco_real y);

#endif
