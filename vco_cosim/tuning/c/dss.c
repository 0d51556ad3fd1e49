/*
 * dss.c - discrete state-space simulation kernel of vco_cosim.tuning.linear_rig.
 *
 *     y_k = C x_k + D e_k,    x_{k+1} = A x_k + B e_k,    k = 0 .. n-1
 *
 * Matrices are row-major; x (length nx) is updated in place so that consecutive calls
 * continue one run. The state update runs over the columns of A and B (transposed once per
 * call): each x_{k+1}[i] still sums its terms in the order j = 0, 1, ... (the same bits as
 * the row-by-row dot products), but the rows are independent and vectorise, instead of
 * one serial add chain of length nx + ne per row. The run stops early (return 1, *k_stop = k) when |y_k[row]| exceeds
 * bound or any output is not finite; otherwise returns 0 and *k_stop = n.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

int dss_run(long n, long nx, long ne, long ny, const double *A, const double *B,
            const double *C, const double *D, double *x, const double *e, double *y,
            double bound, long row, long *k_stop) {
    size_t cells = (size_t)(nx > 0 ? nx : 1) * (size_t)(nx + ne + 1);
    double *work = (double *)malloc(sizeof(double) * cells);
    double *xn, *at, *bt;
    long k, i, j;
    if (work == NULL) return 2;
    xn = work;
    at = work + nx;           /* at[j * nx + i] = A[i][j] */
    bt = at + nx * nx;        /* bt[j * nx + i] = B[i][j] */
    for (i = 0; i < nx; i++) {
        for (j = 0; j < nx; j++) at[j * nx + i] = A[i * nx + j];
        for (j = 0; j < ne; j++) bt[j * nx + i] = B[i * ne + j];
    }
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
            free(work);
            return 1;
        }
        for (i = 0; i < nx; i++) xn[i] = 0.0;
        for (j = 0; j < nx; j++) {
            const double *col = at + j * nx;
            const double xj = x[j];
            for (i = 0; i < nx; i++) xn[i] += col[i] * xj;
        }
        for (j = 0; j < ne; j++) {
            const double *col = bt + j * nx;
            const double ej = ek[j];
            for (i = 0; i < nx; i++) xn[i] += col[i] * ej;
        }
        memcpy(x, xn, sizeof(double) * (size_t)nx);
    }
    *k_stop = n;
    free(work);
    return 0;
}
