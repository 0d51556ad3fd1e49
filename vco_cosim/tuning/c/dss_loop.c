/*
 * dss_loop.c - the closed loop of vco_cosim.tuning.linear_rig, driven by the disturbance
 * d_0 .. d_n and the sensor noise n_0 .. n_{n-1} directly (no excitation matrix):
 *
 *     e_k = [d_k, d_{k+1}, n_k],   y_k = C x_k + D e_k,   x_{k+1} = A x_k + B e_k.
 *
 * The same sums in the same order as dss.c (so the same numbers), laid out so that the
 * compiler can vectorise across the rows: At is A transposed (At[j*nx + i] = A[i][j]), Ct
 * is C transposed (Ct[j*ny + i] = C[i][j]), B and D are row-major with 3 columns. noise
 * may be NULL (all zero: the noise terms add exact zeros, which are skipped). y (n x ny,
 * row-major) must hold NaN on entry: the rows after a stop stay NaN. The run stops (return
 * 1, *k_stop = k) when |y_k[row]| exceeds bound or an output is not finite.
 */
#include <math.h>
#include <string.h>

#define NMAX 64

/* The loop; inlined with constant nx, ny for the common sizes (the compiler then unrolls
 * and keeps the state in registers; the sums and their order are the same). */
static inline __attribute__((always_inline)) int
run_loop(long n, const long nx, const long ny, const double *restrict At,
         const double *restrict B, const double *restrict Ct, const double *restrict D,
         double *restrict x, const double *restrict d, const double *restrict noise,
         double *restrict y, double bound, long row, long *k_stop) {
    double xn[NMAX];
    long k, i, j;
    for (k = 0; k < n; k++) {
        const double e0 = d[k], e1 = d[k + 1], e2 = noise ? noise[k] : 0.0;
        double *yk = y + k * ny;
        int bad = 0;
        for (i = 0; i < ny; i++) yk[i] = 0.0;
        for (j = 0; j < nx; j++) {
            const double xj = x[j], *cj = Ct + j * ny;
            for (i = 0; i < ny; i++) yk[i] += cj[i] * xj;
        }
        for (i = 0; i < ny; i++) {
            const double *di = D + i * 3;
            double s = yk[i] + di[0] * e0;
            s += di[1] * e1;
            if (noise) s += di[2] * e2;
            yk[i] = s;
            if (!isfinite(s)) bad = 1;
        }
        if (bad || (row >= 0 && row < ny && fabs(yk[row]) > bound)) {
            *k_stop = k;
            return 1;
        }
        for (i = 0; i < nx; i++) xn[i] = 0.0;
        for (j = 0; j < nx; j++) {
            const double xj = x[j], *aj = At + j * nx;
            for (i = 0; i < nx; i++) xn[i] += aj[i] * xj;
        }
        for (i = 0; i < nx; i++) {
            const double *bi = B + i * 3;
            double s = xn[i] + bi[0] * e0;
            s += bi[1] * e1;
            if (noise) s += bi[2] * e2;
            x[i] = s;
        }
    }
    *k_stop = n;
    return 0;
}

int dss_loop(long n, long nx, long ny, const double *restrict At, const double *restrict B,
             const double *restrict Ct,
             const double *restrict D, double *restrict x, const double *restrict d,
             const double *restrict noise, double *restrict y,
             double bound, long row, long *k_stop) {
    if (nx > NMAX || ny > NMAX) return 2;
    if (nx == 10 && ny == 3) /* actuator + RCO (4 + 2 states) + LQG compensator (4) */
        return run_loop(n, 10, 3, At, B, Ct, D, x, d, noise, y, bound, row, k_stop);
    return run_loop(n, nx, ny, At, B, Ct, D, x, d, noise, y, bound, row, k_stop);
}
