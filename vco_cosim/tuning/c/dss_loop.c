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

/*
 * dss_loss - the loss sums of (4.18) for m = 1 or 2 closed loops driven by the SAME
 * d and noise (the SPSA pair theta +- c Delta under common random numbers), interleaved
 * in one loop. Each system's arithmetic is that of dss_loop (per state and output row the
 * same products added in the same order, IEEE double, no contraction), only done several
 * rows at a time (GCC vector extensions, element-wise: 2 lanes (SSE2, NEON), or 4 (AVX,
 * chosen at run time where the CPU has it; no FMA), so the same numbers.
 *
 * The state update and the outputs are one product: the rows of M are those of A, then
 * the acceleration_true row of C, then the control row (the measured acceleration is
 * acceleration_true + n_k: the caller checks that C and D say so exactly, so adding n_k
 * here is what dss_loop's D row adds), the columns of E are those of [B; D] for d_k,
 * d_{k+1}, n_k. Layout (rows zero-padded to np, a multiple of 4, >= nx + 2):
 * Mt[j*np + i] = M[i][j] (nx columns), Et[c*np + i] = E[i][c]; x holds np doubles.
 * A system stops (stopped[s] = 1, k_stop[s] = k) at the first k where
 * |acceleration_true_k| > bound or an output is not finite; sums[2 s] = sum_k acc_k^2
 * and sums[2 s + 1] = sum_k u_k^2 over the steps before (added in k order). Return 2
 * (nothing computed) if the sizes are out of range.
 */
typedef double v2d __attribute__((vector_size(16)));
typedef double v4d __attribute__((vector_size(32)));

#define LOSS_STEP(NAME, VT, W, ATTR)                                                        \
    static inline ATTR int NAME(const long nx, const long np, const double *restrict Mt,    \
                                const double *restrict Et, double *restrict x, double e0,   \
                                double e1, double e2, int noisy, double bound,              \
                                double *restrict sums) {                                    \
        VT z[NMAX / W], t;                                                                  \
        double a, acc, u;                                                                   \
        long j, v;                                                                          \
        _Pragma("GCC unroll 16") for (v = 0; v < np / W; v++) z[v] = (VT){0.0};            \
        _Pragma("GCC unroll 16") for (j = 0; j < nx; j++) {                                 \
            const double xj = x[j], *mj = Mt + j * np;                                      \
            _Pragma("GCC unroll 16") for (v = 0; v < np / W; v++) {                         \
                memcpy(&t, mj + v * W, sizeof t);                                           \
                z[v] += t * xj;                                                             \
            }                                                                               \
        }                                                                                   \
        _Pragma("GCC unroll 16") for (v = 0; v < np / W; v++) {                             \
            memcpy(&t, Et + v * W, sizeof t);                                               \
            z[v] += t * e0;                                                                 \
            memcpy(&t, Et + np + v * W, sizeof t);                                          \
            z[v] += t * e1;                                                                 \
            if (noisy) {                                                                    \
                memcpy(&t, Et + 2 * np + v * W, sizeof t);                                  \
                z[v] += t * e2;                                                             \
            }                                                                               \
            memcpy(x + v * W, z + v, sizeof t);                                             \
        }                                                                                   \
        a = x[nx];                                                                          \
        u = x[nx + 1];                                                                      \
        acc = noisy ? a + e2 : a;                                                           \
        if (!isfinite(a) || !isfinite(acc) || !isfinite(u) || fabs(a) > bound) return 1;   \
        sums[0] += acc * acc;                                                               \
        sums[1] += u * u;                                                                   \
        return 0;                                                                           \
    }

/* The loop over k for m systems, each step of each system by STEP. */
#define LOSS_LOOP(NAME, STEP, ATTR)                                                         \
    static inline ATTR void NAME(long n, const long m, const long nx, const long np,        \
                                 const double *const *Mt, const double *const *Et,          \
                                 double *const *x, const double *restrict d,                \
                                 const double *restrict noise, double bound,                \
                                 double *restrict sums, long *restrict k_stop,              \
                                 int *restrict stopped) {                                   \
        long k, s;                                                                          \
        int alive = (int)m;                                                                 \
        for (k = 0; k < n && alive > 0; k++) {                                              \
            const double e0 = d[k], e1 = d[k + 1], e2 = noise ? noise[k] : 0.0;             \
            for (s = 0; s < m; s++) {                                                       \
                if (stopped[s]) continue;                                                   \
                if (STEP(nx, np, Mt[s], Et[s], x[s], e0, e1, e2, noise != 0, bound,         \
                         sums + 2 * s)) {                                                   \
                    stopped[s] = 1;                                                         \
                    k_stop[s] = k;                                                          \
                    alive--;                                                                \
                }                                                                           \
            }                                                                               \
        }                                                                                   \
    }

#define INLINE __attribute__((always_inline))
LOSS_STEP(step_v2, v2d, 2, INLINE)
LOSS_LOOP(loop_v2, step_v2, INLINE)

/* The RCO pair (10 states + 2 outputs = 12 rows) and any other size. */
static void run_v2(long n, long m, long nx, long np, const double *const *Mt,
                   const double *const *Et, double *const *x, const double *d,
                   const double *noise, double bound, double *sums, long *k_stop,
                   int *stopped) {
    if (nx == 10 && np == 12 && m == 2)
        loop_v2(n, 2, 10, 12, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
    else
        loop_v2(n, m, nx, np, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
}

#if defined(__x86_64__) && defined(__GNUC__)
#define HAVE_V4 1
#define AVX __attribute__((target("avx"), always_inline))
LOSS_STEP(step_v4, v4d, 4, AVX)
LOSS_LOOP(loop_v4, step_v4, AVX)

__attribute__((target("avx"))) static void
run_v4(long n, long m, long nx, long np, const double *const *Mt, const double *const *Et,
       double *const *x, const double *d, const double *noise, double bound, double *sums,
       long *k_stop, int *stopped) {
    if (nx == 10 && np == 12 && m == 2)
        loop_v4(n, 2, 10, 12, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
    else
        loop_v4(n, m, nx, np, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
}
#endif

/* The copy dss_loss runs for the lanes asked: 4 (AVX, where the CPU has it) or 2. */
int dss_loss_lanes(long lanes) {
#ifdef HAVE_V4
    if (lanes != 2 && __builtin_cpu_supports("avx")) return 4;
#endif
    return 2;
}

/* lanes: 0 the widest the CPU has, 2 or 4 to choose (4 falls back to 2 without AVX). */
int dss_loss(long n, long m, long nx, long np, const double *const *Mt,
             const double *const *Et, double *const *x, const double *restrict d,
             const double *restrict noise, double bound, double *restrict sums,
             long *restrict k_stop, int *restrict stopped, long lanes) {
    long s;
    if (nx < 1 || np < nx + 2 || np % 4 || np > NMAX || m < 1 || m > 2) return 2;
    for (s = 0; s < m; s++) {
        stopped[s] = 0;
        k_stop[s] = n;
        sums[2 * s] = sums[2 * s + 1] = 0.0;
    }
#ifdef HAVE_V4
    if (dss_loss_lanes(lanes) == 4) {
        run_v4(n, m, nx, np, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
        return 0;
    }
#endif
    run_v2(n, m, nx, np, Mt, Et, x, d, noise, bound, sums, k_stop, stopped);
    return 0;
}

/*
 * dss_split_loss - dss_loss for closed loops of vco_cosim.tuning.linear_rig built from
 * their parts, a rig (r' = A r + b_0 d_k + b_1 d_{k+1} + b_u u, acceleration a = c_a r)
 * and a SISO controller (xi' = Ac xi + bc y, u = cc xi + dc y), y = a + n_k:
 *
 *     u_k = dc y_k + s_k,
 *     [r; a]_{k+1} = [A; c_a A] r_k + [b_0; c_a b_0] d_k + [b_1; c_a b_1] d_{k+1}
 *                    + [b_u; c_a b_u] u_k,
 *     [xi; s]_{k+1} = [Ac; cc Ac] xi_k + [bc; cc bc] y_k        (s_k = cc xi_k).
 *
 * The loop of LinearRig.close's (A, B, C, D) with the rank-one couplings of its matrix
 * applied through the scalars u and y: 51 instead of 72 vector products per step for the
 * RCO (6 rig + 4 controller states), and the outputs of the next step come with the state
 * (one row more each), so the chain from one step to the next is u alone. Sums grouped
 * otherwise than dss_loss's: the numbers differ from its by rounding (each system's own
 * arithmetic, the same whatever m and the lanes: no sum across lanes).
 * Layout: the rig's rows [r; a] zero-padded to rp (a multiple of 4, > nr), its columns [A; c_a A]
 * (nr of them), then the d_k, d_{k+1} and u columns: rig[j*rp + i]; the controller's
 * rows [xi; s] padded to cp (a multiple of 4, > nc), columns nc, then y, then dc: ctl[s][j*cp + i],
 * ctl[s][(nc + 1) cp] = dc; state[s] = [r, a, pad, xi, s, pad] (rp + cp), zero on entry.
 * Stops, sums and the return value as dss_loss.
 */
#define SPLIT_STEP(NAME, VT, W, ATTR)                                                       \
    static inline ATTR int NAME(const long nr, const long rp, const long nc, const long cp, \
                                const double *restrict rig, const double *restrict ctl,     \
                                double *restrict z, double e0, double e1, double e2,        \
                                int noisy, double bound, double *restrict sums) {           \
        const double *Mu = rig + (nr + 2) * rp, dc = ctl[(nc + 1) * cp];                    \
        double *restrict r = z, *restrict xi = z + rp;                                      \
        VT rn[NMAX / W], xn[NMAX / W], t, w;                                                \
        const double a = r[nr], y = noisy ? a + e2 : a, u = dc * y + xi[nc];                \
        long b, j;                                                                          \
        if (!isfinite(a) || !isfinite(y) || !isfinite(u) || fabs(a) > bound) return 1;     \
        sums[0] += y * y;                                                                   \
        sums[1] += u * u;                                                                   \
        /* the terms known first first, the coupling through u last */                      \
        _Pragma("GCC unroll 16") for (b = 0; b < rp / W; b++) {                             \
            memcpy(&t, rig + nr * rp + W * b, sizeof t);                                    \
            memcpy(&w, rig + (nr + 1) * rp + W * b, sizeof w);                              \
            rn[b] = t * e0 + w * e1;                                                        \
        }                                                                                   \
        _Pragma("GCC unroll 16") for (j = 0; j < nr; j++) {                                 \
            const double rj = r[j];                                                         \
            _Pragma("GCC unroll 16") for (b = 0; b < rp / W; b++) {                         \
                memcpy(&t, rig + j * rp + W * b, sizeof t);                                 \
                rn[b] += t * rj;                                                            \
            }                                                                               \
        }                                                                                   \
        _Pragma("GCC unroll 16") for (b = 0; b < cp / W; b++) xn[b] = (VT){0.0};            \
        _Pragma("GCC unroll 16") for (j = 0; j < nc; j++) {                                 \
            const double xj = xi[j];                                                        \
            _Pragma("GCC unroll 16") for (b = 0; b < cp / W; b++) {                         \
                memcpy(&t, ctl + j * cp + W * b, sizeof t);                                 \
                xn[b] += t * xj;                                                            \
            }                                                                               \
        }                                                                                   \
        _Pragma("GCC unroll 16") for (b = 0; b < cp / W; b++) {                             \
            memcpy(&t, ctl + nc * cp + W * b, sizeof t);                                    \
            xn[b] += t * y;                                                                 \
            memcpy(xi + W * b, xn + b, sizeof t);                                           \
        }                                                                                   \
        _Pragma("GCC unroll 16") for (b = 0; b < rp / W; b++) {                             \
            memcpy(&t, Mu + W * b, sizeof t);                                               \
            rn[b] += t * u;                                                                 \
            memcpy(r + W * b, rn + b, sizeof t);                                            \
        }                                                                                   \
        return 0;                                                                           \
    }

#define SPLIT_LOOP(NAME, STEP, ATTR)                                                        \
    static inline ATTR void NAME(long n, const long m, const long nr, const long rp,        \
                                 const long nc, const long cp, const double *rig,           \
                                 const double *const *ctl, double *const *state,            \
                                 const double *restrict d, const double *restrict noise,    \
                                 double bound, double *restrict sums,                       \
                                 long *restrict k_stop, int *restrict stopped) {            \
        long k, s;                                                                          \
        int alive = (int)m;                                                                 \
        for (k = 0; k < n && alive > 0; k++) {                                              \
            const double e0 = d[k], e1 = d[k + 1], e2 = noise ? noise[k] : 0.0;             \
            for (s = 0; s < m; s++) {                                                       \
                if (stopped[s]) continue;                                                   \
                if (STEP(nr, rp, nc, cp, rig, ctl[s], state[s], e0, e1, e2, noise != 0,     \
                         bound, sums + 2 * s)) {                                            \
                    stopped[s] = 1;                                                         \
                    k_stop[s] = k;                                                          \
                    alive--;                                                                \
                }                                                                           \
            }                                                                               \
        }                                                                                   \
    }

/* The RCO pair (6 rig + 4 controller states: 8 + 8 rows) unrolled, any other size too. */
#define SPLIT_RUN(NAME, LOOP, ATTR)                                                         \
    ATTR static void NAME(long n, long m, long nr, long rp, long nc, long cp,               \
                          const double *rig, const double *const *ctl,                      \
                          double *const *state, const double *d, const double *noise,       \
                          double bound, double *sums, long *k_stop, int *stopped) {         \
        if (nr == 6 && nc == 4 && rp == 8 && cp == 8 && m == 2)                             \
            LOOP(n, 2, 6, 8, 4, 8, rig, ctl, state, d, noise, bound, sums, k_stop,          \
                 stopped);                                                                  \
        else                                                                                \
            LOOP(n, m, nr, rp, nc, cp, rig, ctl, state, d, noise, bound, sums, k_stop,      \
                 stopped);                                                                  \
    }

SPLIT_STEP(split_step_v2, v2d, 2, INLINE)
SPLIT_LOOP(split_loop_v2, split_step_v2, INLINE)
SPLIT_RUN(split_run_v2, split_loop_v2, )

#ifdef HAVE_V4
SPLIT_STEP(split_step_v4, v4d, 4, AVX)
SPLIT_LOOP(split_loop_v4, split_step_v4, AVX)
SPLIT_RUN(split_run_v4, split_loop_v4, __attribute__((target("avx"))))

/* 8 lanes (AVX-512F): the RCO's rig and controller parts are one vector per column. The
 * target has FMA, so contraction is switched off: the same products and sums as above.
 * GCC 5 or later only (the first to ask __builtin_cpu_supports for avx512f): clang
 * ignores optimize("fp-contract=off") (it would fuse) and has no __builtin_shuffle; there
 * the 4 and 2 lanes run, the same numbers. */
#if !defined(__clang__) && __GNUC__ >= 5
#define HAVE_V8 1
typedef double v8d __attribute__((vector_size(64)));
#define AVX512 __attribute__((target("avx512f"), optimize("fp-contract=off"), always_inline))
SPLIT_STEP(split_step_v8, v8d, 8, AVX512)
SPLIT_LOOP(split_loop_v8, split_step_v8, AVX512)
SPLIT_RUN(split_run_v8, split_loop_v8,
          __attribute__((target("avx512f"), optimize("fp-contract=off"))))

/* The RCO loops (6 rig + 4 controller states, both parts one 8-lane vector per column) with
 * the columns and the states held in registers: the scalars r_j, xi_j, a, s are lanes
 * broadcast by a permute, not reloaded from the vector just stored (the store-to-load
 * round trip lay on the step-to-step chain). split_step_v8's arithmetic, in its order. */
typedef long v8l __attribute__((vector_size(64)));
#define LANE(v, j) __builtin_shuffle((v), (v8l){j, j, j, j, j, j, j, j})
#define V8LOAD(p) ({ v8d v_; memcpy(&v_, (p), sizeof v_); v_; })

AVX512 static inline int rco_v8_step(const v8d *restrict R, const v8d *restrict C,
                                     double dc, v8d *restrict r, v8d *restrict x, double e0,
                                     double e1, double e2, int noisy, double bound,
                                     double *restrict s_y, double *restrict s_u) {
    const double a = (*r)[6], y = noisy ? a + e2 : a, u = dc * y + (*x)[4];
    v8d rn, xn;
    if (!isfinite(a) || !isfinite(y) || !isfinite(u) || fabs(a) > bound) return 1;
    *s_y += y * y;
    *s_u += u * u;
    rn = R[6] * e0 + R[7] * e1;
    rn += R[0] * LANE(*r, 0);
    rn += R[1] * LANE(*r, 1);
    rn += R[2] * LANE(*r, 2);
    rn += R[3] * LANE(*r, 3);
    rn += R[4] * LANE(*r, 4);
    rn += R[5] * LANE(*r, 5);
    xn = (v8d){0.0};
    xn += C[0] * LANE(*x, 0);
    xn += C[1] * LANE(*x, 1);
    xn += C[2] * LANE(*x, 2);
    xn += C[3] * LANE(*x, 3);
    *x = xn + C[4] * y;
    *r = rn + R[8] * u;
    return 0;
}

/* One loop (m = 1, the J of an iterate) or the pair (m = 2). */
__attribute__((target("avx512f"), optimize("fp-contract=off"))) static void
rco_pair_v8(long n, long m, const double *rig, const double *const *ctl,
            double *const *state, const double *d, const double *noise, double bound,
            double *sums, long *k_stop, int *stopped) {
    v8d R[9], C[2][5], r[2], x[2];
    double dc[2], acc[4] = {0.0, 0.0, 0.0, 0.0};
    long k, j, s;
    int alive = (int)m;
    for (j = 0; j < 9; j++) R[j] = V8LOAD(rig + 8 * j);
    for (s = 0; s < m; s++) {
        for (j = 0; j < 5; j++) C[s][j] = V8LOAD(ctl[s] + 8 * j);
        dc[s] = ctl[s][40];
        r[s] = V8LOAD(state[s]);
        x[s] = V8LOAD(state[s] + 8);
    }
    if (m == 1) {
        for (k = 0; k < n; k++) {
            const double e0 = d[k], e1 = d[k + 1], e2 = noise ? noise[k] : 0.0;
            if (rco_v8_step(R, C[0], dc[0], &r[0], &x[0], e0, e1, e2, noise != 0, bound,
                            &acc[0], &acc[1])) {
                stopped[0] = 1;
                k_stop[0] = k;
                break;
            }
        }
    } else {
        for (k = 0; k < n && alive > 0; k++) {
            const double e0 = d[k], e1 = d[k + 1], e2 = noise ? noise[k] : 0.0;
            for (s = 0; s < 2; s++) {
                if (stopped[s]) continue;
                if (rco_v8_step(R, C[s], dc[s], &r[s], &x[s], e0, e1, e2, noise != 0, bound,
                                &acc[2 * s], &acc[2 * s + 1])) {
                    stopped[s] = 1;
                    k_stop[s] = k;
                    alive--;
                }
            }
        }
    }
    for (s = 0; s < m; s++) {
        memcpy(state[s], &r[s], sizeof r[s]);
        memcpy(state[s] + 8, &x[s], sizeof x[s]);
    }
    for (j = 0; j < 2 * m; j++) sums[j] = acc[j];
}
#endif /* HAVE_V8 */
#endif

/* The copy dss_split_loss runs for the lanes asked and nr rig, nc controller states: 8
 * (AVX-512F, where built and the padded rows are multiples of 8), 4 (AVX) or 2. */
int dss_split_lanes(long lanes, long nr, long nc) {
#ifdef HAVE_V8
    if ((lanes == 0 || lanes == 8) && (nr + 4) / 4 % 2 == 0 && (nc + 4) / 4 % 2 == 0 &&
        __builtin_cpu_supports("avx512f"))
        return 8; /* rp = (nr + 4) / 4 * 4 and cp a multiple of 8 */
#endif
#ifdef HAVE_V4
    if (lanes != 2 && __builtin_cpu_supports("avx")) return 4;
#endif
    return 2;
}

/* 1 where the AVX-512F copies are built (GCC >= 5 on x86-64), else 0. */
int dss_v8_built(void) {
#ifdef HAVE_V8
    return 1;
#else
    return 0;
#endif
}

/* Rows padded to rp, cp: multiples of 4 above nr and nc; lanes as dss_loss, and 8 (AVX-512F,
 * where rp and cp are multiples of 8; otherwise 4, then 2: the same numbers). */
int dss_split_loss(long n, long m, long nr, long nc, const double *rig,
                   const double *const *ctl, double *const *state, const double *restrict d,
                   const double *restrict noise, double bound, double *restrict sums,
                   long *restrict k_stop, int *restrict stopped, long lanes) {
    const long rp = (nr + 4) / 4 * 4, cp = (nc + 4) / 4 * 4;
    long s;
    if (nr < 1 || nc < 0 || rp > NMAX || cp > NMAX || m < 1 || m > 2) return 2;
    for (s = 0; s < m; s++) {
        stopped[s] = 0;
        k_stop[s] = n;
        sums[2 * s] = sums[2 * s + 1] = 0.0;
    }
#ifdef HAVE_V8
    if (dss_split_lanes(lanes, nr, nc) == 8) {
        if (nr == 6 && nc == 4)
            rco_pair_v8(n, m, rig, ctl, state, d, noise, bound, sums, k_stop, stopped);
        else
            split_run_v8(n, m, nr, rp, nc, cp, rig, ctl, state, d, noise, bound, sums,
                         k_stop, stopped);
        return 0;
    }
#endif
#ifdef HAVE_V4
    if (dss_split_lanes(lanes, nr, nc) == 4) {
        split_run_v4(n, m, nr, rp, nc, cp, rig, ctl, state, d, noise, bound, sums, k_stop,
                     stopped);
        return 0;
    }
#endif
    split_run_v2(n, m, nr, rp, nc, cp, rig, ctl, state, d, noise, bound, sums, k_stop, stopped);
    return 0;
}
