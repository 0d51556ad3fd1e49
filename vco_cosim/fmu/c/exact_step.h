/*
 * exact_step.h - exact discretisation of a linear time-invariant ODE for fmi2DoStep.
 *
 * For x' = A x + B u(s) + c with u(s) = u0 + du s over a step h (first-order hold; du = 0
 * is the zero-order hold), the exact solution is the top block row of the exponential of
 * the augmented matrix (Van Loan)
 *
 *         [ A  W  0 ]                         w0 = [u0; 1],   W = [B | c]
 *     M = [ 0  0  I ] h,   x(h) = Phi x0 + G0 w0 + G1 w1,      w1 = [du; 0]
 *         [ 0  0  0 ]
 *
 * with exp(M) = [[Phi, G0, G1], [0, I, I], [0, 0, I]]: ZOH and FOH terms from one
 * exponential. The maps are cached per distinct h (VCO_NMAPS entries, round robin).
 */
#ifndef VCO_EXACT_STEP_H
#define VCO_EXACT_STEP_H

#include "model.h"

#define VCO_NW (VCO_NU + 1)            /* inputs and the constant term c */
#define VCO_NA (VCO_NX + 2 * VCO_NW)   /* order of the augmented matrix */
#define VCO_NMAPS 4                    /* distinct step sizes kept */

typedef struct {
    int count;                         /* valid entries (0: invalidated) */
    int next;                          /* entry replaced next */
    double h[VCO_NMAPS];
    double map[VCO_NMAPS][VCO_NX * VCO_NA]; /* rows 0..nx-1 of exp(M), row-major */
    double work[3][VCO_NA * VCO_NA];
    double scale[VCO_NA];
} StepMapCache;

/* exp(a) of the n x n row-major matrix a (destroyed) into e; w: n*n scratch, d: n scratch.
 * Returns 0, or 1 when a is not finite or too large (balanced 1-norm > 2^99). */
int vco_expm(int n, double *a, double *e, double *w, double *d);

#endif
