/*
 * exact_step.c - matrix exponential (balancing, scaling and squaring, Taylor order 16)
 * for the exact step x(h) = Phi x0 + G0 w0 + G1 w1 (see exact_step.h; vco_core.c applies
 * the map).
 *
 * Accuracy: after balancing (exact powers of two) the matrix is scaled by 2^-s to a
 * 1-norm theta <= 1/2, where the Taylor remainder of order 16 is below
 * theta^17 / 17! * e^theta < 3e-20, far under double rounding; the s squarings then
 * dominate the error (about s * 1e-16 relative). A matrix whose balanced norm needs more
 * than MAX_SQUARINGS squarings (stiffness far beyond any physical model) is refused.
 */
#include <math.h>
#include <string.h>

#include "exact_step.h"

#define TAYLOR_ORDER 16
#define THETA_MAX 0.5
#define MAX_SQUARINGS 100 /* ||M h|| <= 2^99 ~ 6e29 after balancing */

static void matmul(int n, const double *a, const double *b, double *out) {
    int i, j, k;
    for (i = 0; i < n; i++) {
        double *row = out + i * n;
        for (j = 0; j < n; j++) row[j] = 0.0;
        for (k = 0; k < n; k++) {
            double aik = a[i * n + k];
            const double *bk = b + k * n;
            if (aik == 0.0) continue;
            for (j = 0; j < n; j++) row[j] += aik * bk[j];
        }
    }
}

static double norm1(int n, const double *a) {
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double s = 0.0;
        for (i = 0; i < n; i++) s += fabs(a[i * n + j]);
        if (s > best || s != s) best = s;
    }
    return best;
}

/* Parlett-Reinsch balancing by powers of two: a <- D^-1 a D, d = diag(D). */
static void balance(int n, double *a, double *d) {
    int i, j, iter, done = 0;
    for (i = 0; i < n; i++) d[i] = 1.0;
    for (iter = 0; iter < 100 && !done; iter++) {
        done = 1;
        for (i = 0; i < n; i++) {
            double c = 0.0, r = 0.0, f = 1.0, s;
            for (j = 0; j < n; j++) {
                if (j == i) continue;
                c += fabs(a[j * n + i]);
                r += fabs(a[i * n + j]);
            }
            if (c == 0.0 || r == 0.0) continue;
            s = c + r;
            while (c < r / 2.0) {
                c *= 4.0;
                f *= 2.0;
            }
            while (c >= r * 2.0) {
                c /= 4.0;
                f /= 2.0;
            }
            if ((c + r) / f < 0.95 * s) { /* c is now c f^2: new sums c f + r / f */
                done = 0;
                d[i] *= f;
                for (j = 0; j < n; j++) a[j * n + i] *= f; /* column i */
                for (j = 0; j < n; j++) a[i * n + j] /= f; /* row i */
            }
        }
    }
}

int vco_expm(int n, double *a, double *e, double *w, double *d) {
    double theta;
    int i, j, k, s = 0;
    balance(n, a, d);
    theta = norm1(n, a);
    if (!isfinite(theta)) return 1;
    while (theta > THETA_MAX) {
        if (++s > MAX_SQUARINGS) return 1; /* beyond what the squarings can resolve */
        theta /= 2.0;
    }
    for (i = 0; i < n * n; i++) a[i] = ldexp(a[i], -s);
    /* Horner: e = I + a (I + a/2 (I + ... (I + a/16))) */
    memset(e, 0, sizeof(double) * (size_t)(n * n));
    for (i = 0; i < n; i++) e[i * n + i] = 1.0;
    for (k = TAYLOR_ORDER; k >= 1; k--) {
        matmul(n, a, e, w);
        for (i = 0; i < n * n; i++) e[i] = w[i] / (double)k;
        for (i = 0; i < n; i++) e[i * n + i] += 1.0;
    }
    for (k = 0; k < s; k++) {
        matmul(n, e, e, w);
        memcpy(e, w, sizeof(double) * (size_t)(n * n));
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) e[i * n + j] *= d[i] / d[j];
    return 0;
}
