/*
 * dss.c - discrete state-space simulation kernel of vco_cosim.tuning.linear_rig.
 *
 *     y_k = C x_k + D e_k,    x_{k+1} = A x_k + B e_k,    k = 0 .. n-1
 *
 * Matrices are row-major; x (length nx) is updated in place so that consecutive calls
 * continue one run. The run stops early (return 1, *k_stop = k) when |y_k[row]| exceeds
 * bound or any output is not finite; otherwise returns 0 and *k_stop = n.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

int dss_run(long n, long nx, long ne, long ny, const double *A, const double *B,
            const double *C, const double *D, double *x, const double *e, double *y,
            double bound, long row, long *k_stop) {
    double *xn = (double *)malloc(sizeof(double) * (size_t)(nx > 0 ? nx : 1));
    long k, i, j;
    if (xn == NULL) return 2;
    for (k = 0; k < n; k++) {
        const double *ek = e + k * ne;
        double *yk = y + k * ny;
        int bad = 0;
        for (i = 0; i < ny; i++) {
            double s = 0.0;
            const double *ci = C + i * nx, *di = D + i * ne;
            for (j = 0; j < nx; j++) s += ci[j] * x[j];
            for (j = 0; j < ne; j++) s += di[j] * ek[j];
            yk[i] = s;
            if (!isfinite(s)) bad = 1;
        }
        if (bad || (row >= 0 && row < ny && fabs(yk[row]) > bound)) {
            *k_stop = k;
            free(xn);
            return 1;
        }
        for (i = 0; i < nx; i++) {
            double s = 0.0;
            const double *ai = A + i * nx, *bi = B + i * ne;
            for (j = 0; j < nx; j++) s += ai[j] * x[j];
            for (j = 0; j < ne; j++) s += bi[j] * ek[j];
            xn[i] = s;
        }
        memcpy(x, xn, sizeof(double) * (size_t)nx);
    }
    *k_stop = n;
    free(xn);
    return 0;
}
