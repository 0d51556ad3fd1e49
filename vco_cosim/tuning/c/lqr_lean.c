/*
 * lqr_lean.c - the arithmetic between the LAPACK calls of the lean one-input LQR design of
 * vco_cosim.tuning.lean_design (riccati.siso_gain_unrefined, lqr.lqg_compensator and the
 * one-LU Tustin map of tuning/rco.py), for one SPSA point at a time without numpy's
 * per-call overhead. The LAPACK calls themselves (dgebal, the eigenvalues, the ordered Schur
 * form, dgeev) stay in Python, on the matrices these functions build.
 *
 * Every scaling is by powers of two (exact), so the scaled data are the same numbers however
 * they are formed; products of the one-input outer products are single roundings, as in
 * numpy. Sums (the solves, dot products, norms) are in plain loop order: they differ from
 * numpy's (BLAS, LAPACK dgesv) by rounding; tests/tuning/test_lean_design.py bounds that.
 * Matrices are row-major n x n (n <= NL) unless said otherwise; LAPACK's outputs are
 * column-major (F).
 */
#include <math.h>
#include <string.h>

#define NL 8
#define BACKWARD_TOL 1e-12
#define EIG_SAFETY 100.0
#define UNIT_ROUNDOFF 1.1102230246251565e-16

/* riccati.pow2: the power of two nearest to x > 0 in log2 (exactly, by the mantissa). */
static double pow2(double x) {
    int e;
    const double m = frexp(x, &e);
    return ldexp(1.0, m >= M_SQRT1_2 ? e : e - 1);
}

/* H = [[A, -G], [-diag(q), -A']] with G_ij = b_i (b_j inv_r), 2n x 2n row-major. */
static void hamiltonian(long n, const double *a, const double *b, double inv_r,
                        const double *q, double *h) {
    long i, j, w = 2 * n;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            h[i * w + j] = a[i * n + j];
            h[i * w + n + j] = -(b[i] * (b[j] * inv_r));
            h[(n + i) * w + j] = -(i == j ? q[i] : 0.0);
            h[(n + i) * w + n + j] = -a[j * n + i];
        }
}

/* Step 1: the Hamiltonian of the input-scaled CARE (b s_u, r s_u^2); out[0] = s_u. */
int lean_hamiltonian(long n, const double *a, const double *b, const double *q, double r,
                     double *h, double *out) {
    double s_u, r_u;
    long i;
    double bu[NL];
    if (n < 1 || n > NL || !(r > 0.0)) return 2;
    s_u = pow2(1.0 / sqrt(fabs(r)));
    r_u = r * s_u * s_u;
    for (i = 0; i < n; i++) bu[i] = b[i] * s_u;
    hamiltonian(n, a, bu, 1.0 / r_u, q, h);
    out[0] = s_u;
    return 0;
}

/* The scaled CARE: tau = omega t, u = s v, x = T z (A~ = T^-1 A T / omega, b~ = T^-1 b s /
 * omega, q~ = t q t / omega, r~ = s r s / omega). */
static double scaled(long n, const double *a, const double *b, const double *q, double r,
                     double omega, double s, const double *t, double *as, double *bs,
                     double *qs) {
    long i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) as[i * n + j] = (1.0 / t[i]) * (a[i * n + j] / omega) * t[j];
        bs[i] = (1.0 / t[i]) * (b[i] * s / omega);
        qs[i] = t[i] * (q[i] / omega) * t[i];
    }
    return (s * r * s) / omega;
}

/* Step 2: from omega = pow2(rho) and dgebal's state scaling t (n), the Hamiltonian of the
 * scaled CARE for the Schur form; out[0] = omega, out[1] = s = s_u pow2(sqrt(omega)). */
int lean_scaled_hamiltonian(long n, const double *a, const double *b, const double *q,
                            double r, double s_u, double rho, const double *t, double *h,
                            double *out) {
    double as[NL * NL], bs[NL], qs[NL], rs, omega, s;
    if (n < 1 || n > NL) return 2;
    omega = rho > 0.0 ? pow2(rho) : 1.0;
    s = s_u * pow2(sqrt(omega));
    rs = scaled(n, a, b, q, r, omega, s, t, as, bs, qs);
    hamiltonian(n, as, bs, 1.0 / rs, qs, h);
    out[0] = omega;
    out[1] = s;
    return 0;
}

/* x = M^-1 rhs for k right-hand sides (columns of rhs, n x k row-major), Gaussian
 * elimination with partial pivoting on a copy of M; 1 if M is singular. */
static int solve(long n, const double *m, long k, double *rhs) {
    double lu[NL * NL], piv, f, tmp;
    long i, j, c, p;
    memcpy(lu, m, sizeof(double) * n * n);
    for (c = 0; c < n; c++) {
        p = c;
        for (i = c + 1; i < n; i++)
            if (fabs(lu[i * n + c]) > fabs(lu[p * n + c])) p = i;
        if (lu[p * n + c] == 0.0) return 1;
        if (p != c) {
            for (j = 0; j < n; j++) {
                tmp = lu[c * n + j], lu[c * n + j] = lu[p * n + j], lu[p * n + j] = tmp;
            }
            for (j = 0; j < k; j++) {
                tmp = rhs[c * k + j], rhs[c * k + j] = rhs[p * k + j], rhs[p * k + j] = tmp;
            }
        }
        piv = lu[c * n + c];
        for (i = c + 1; i < n; i++) {
            f = lu[i * n + c] / piv;
            for (j = c + 1; j < n; j++) lu[i * n + j] -= f * lu[c * n + j];
            for (j = 0; j < k; j++) rhs[i * k + j] -= f * rhs[c * k + j];
        }
    }
    for (c = n - 1; c >= 0; c--)
        for (j = 0; j < k; j++) {
            double v = rhs[c * k + j];
            for (i = c + 1; i < n; i++) v -= lu[c * n + i] * rhs[i * k + j];
            rhs[c * k + j] = v / lu[c * n + c];
        }
    return 0;
}

static double frob(long rows, long cols, const double *x) {
    double s = 0.0;
    long i;
    for (i = 0; i < rows * cols; i++) s += x[i] * x[i];
    return sqrt(s);
}

/* riccati.backward_error for one input: ||A'P + PA - P G P + Q|| / (2||A|| ||P|| +
 * ||G|| ||P||^2 + ||Q||), G = b b' / r, Q = diag(q). */
static double backward_error(long n, const double *a, const double *b, const double *q,
                             double r, const double *p) {
    double g[NL * NL], res[NL * NL], pa[NL * NL], pb[NL], np_, size, qn = 0.0;
    long i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double s = 0.0;
            g[i * n + j] = b[i] * (b[j] * (1.0 / r));
            for (k = 0; k < n; k++) s += p[i * n + k] * a[k * n + j];
            pa[i * n + j] = s;
        }
    for (i = 0; i < n; i++) {
        double s = 0.0;
        for (k = 0; k < n; k++) s += p[i * n + k] * b[k];
        pb[i] = s; /* P G P = (P b)(P b)' / r */
        qn += q[i] * q[i];
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            res[i * n + j] = pa[i * n + j] + pa[j * n + i] - pb[i] * (pb[j] * (1.0 / r)) +
                             (i == j ? q[i] : 0.0);
    np_ = frob(n, n, p);
    size = 2.0 * frob(n, n, a) * np_ + frob(n, n, g) * np_ * np_ + sqrt(qn);
    return frob(n, n, res) / (size > 1e-300 ? size : 1e-300);
}

/* Step 3: from the ordered Schur vectors u (2n x 2n, column-major) of the scaled
 * Hamiltonian: P~ = U21 U11^-1 (symmetrised), rescaled to unit diagonal, accepted by its
 * backward error; K = -b'P / r in original coordinates (k, n) and the scaled closed loop
 * a_cl = A~ - b~ b~'P~ / r~ (n x n, row-major) for the certificate. out[0] = the backward
 * error. Returns 0, or 1 (no Schur solution, not finite), 3 (backward error too large). */
int lean_gain(long n, const double *a, const double *b, const double *q, double r,
              double omega, double s, const double *t, const double *u, double *k,
              double *a_cl, double *out) {
    double as[NL * NL], bs[NL], qs[NL], rs, x[NL * NL], m[NL * NL], p[NL * NL];
    double d_max = 0.0, f[NL], t2[NL], eta;
    long i, j, w = 2 * n;
    if (n < 1 || n > NL) return 2;
    /* U11' X = U21' (column-major u: U_ij = u[i + j w]) */
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            m[i * n + j] = u[j + i * w];      /* (U11')_ij = U11_ji */
            x[i * n + j] = u[(n + j) + i * w]; /* (U21')_ij = U21_ji */
        }
    if (solve(n, m, n, x)) return 1;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            const double v = 0.5 * (x[j * n + i] + x[i * n + j]); /* P = X', symmetrised */
            if (!isfinite(v)) return 1;
            p[i * n + j] = v;
        }
    for (i = 0; i < n; i++)
        if (fabs(p[i * n + i]) > d_max) d_max = fabs(p[i * n + i]);
    for (i = 0; i < n; i++) {
        const double d = fabs(p[i * n + i]), floor = d_max * 1e-30 + 1e-300;
        f[i] = pow2(1.0 / sqrt(d > floor ? d : floor));
        t2[i] = t[i] * f[i];
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) p[i * n + j] = f[i] * p[i * n + j] * f[j];
    rs = scaled(n, a, b, q, r, omega, s, t2, as, bs, qs);
    eta = backward_error(n, as, bs, qs, rs, p);
    out[0] = eta;
    if (!(eta < BACKWARD_TOL)) return 3;
    for (j = 0; j < n; j++) {
        double sk = 0.0, sc = 0.0;
        for (i = 0; i < n; i++) {
            const double po = 0.5 * ((1.0 / t2[i]) * p[i * n + j] * (1.0 / t2[j]) +
                                     (1.0 / t2[j]) * p[j * n + i] * (1.0 / t2[i]));
            sk += b[i] * po;
            sc += bs[i] * p[i * n + j];
        }
        k[j] = -(sk * (1.0 / r));
        x[j] = sc * (1.0 / rs); /* (b~'P~ / r~)_j */
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) a_cl[i * n + j] = as[i * n + j] - bs[i] * x[j];
    return 0;
}

/* Step 4: riccati.certified_poles' test on dgeev's output for a (n x n row-major): wr, wi,
 * vl, vr (column-major; a pair j, j+1 with wi_j > 0 is re +- i im). 0 if every
 * Re(lambda_i) + EIG_SAFETY n u kappa_i < 0 (all finite), else 1. */
int lean_certify(long n, const double *a, const double *wr, const double *wi,
                 const double *vl, const double *vr) {
    double ml[NL * NL], mr[NL * NL], dots[NL];
    long i, j, l, c;
    if (n < 1 || n > NL) return 2;
    for (c = 0; c < n; c++) {
        if (wi[c] > 0.0 && c + 1 < n) { /* the pair c, c + 1 */
            double re = 0.0, im = 0.0;
            for (i = 0; i < n; i++) {
                const double la = vl[i + c * n], lb = vl[i + (c + 1) * n];
                const double ra = vr[i + c * n], rb = vr[i + (c + 1) * n];
                ml[i * n + c] = ml[i * n + c + 1] = hypot(la, lb);
                mr[i * n + c] = mr[i * n + c + 1] = hypot(ra, rb);
                re += la * ra + lb * rb;
                im += la * rb - lb * ra;
            }
            dots[c] = dots[c + 1] = hypot(re, im);
            c++;
        } else {
            double s = 0.0;
            for (i = 0; i < n; i++) {
                ml[i * n + c] = fabs(vl[i + c * n]);
                mr[i * n + c] = fabs(vr[i + c * n]);
                s += vl[i + c * n] * vr[i + c * n];
            }
            dots[c] = fabs(s);
        }
    }
    for (c = 0; c < n; c++) {
        double kappa = 0.0, bound;
        for (i = 0; i < n; i++)
            for (l = 0; l < n; l++) kappa += ml[i * n + c] * fabs(a[i * n + l]) * mr[l * n + c];
        kappa /= dots[c] > 1e-300 ? dots[c] : 1e-300;
        bound = EIG_SAFETY * (double)n * UNIT_ROUNDOFF * kappa;
        if (!isfinite(wr[c]) || !isfinite(wi[c]) || !(wr[c] + bound < 0.0)) return 1;
    }
    (void)j;
    return 0;
}

/* Step 5: the observer-based compensator xi' = (A + B2 K - L (Cy + Du K)) xi + L y, u = K xi
 * (lqr.lqg_compensator), its Tustin map at ts with M = I - (ts/2) Ac (rco._tustin_one_lu):
 * ad (n x n), bd (n), cd (n), dd (1); and dss_split_loss's controller part of it (cp rows per
 * column, cp a multiple of 4 above n: [ad; cd ad] columns, [bd; cd bd], then dd). */
int lean_compensator(long n, const double *a, const double *b2, const double *cy, double du,
                     const double *k, const double *l, double ts, double *ad, double *bd,
                     double *cd, double *dd, double *part) {
    double ac[NL * NL], m[NL * NL], rhs[NL * (NL + 1)], half = 0.5 * ts, s;
    long i, j, c, cp = (n + 4) / 4 * 4;
    if (n < 1 || n > NL) return 2;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            ac[i * n + j] = (a[i * n + j] + b2[i] * k[j]) - l[i] * (cy[j] + du * k[j]);
            m[i * n + j] = (i == j ? 1.0 : 0.0) - half * ac[i * n + j];
        }
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) rhs[i * (n + 1) + j] = (i == j ? 1.0 : 0.0) + half * ac[i * n + j];
        rhs[i * (n + 1) + n] = ts * l[i];
    }
    if (solve(n, m, n + 1, rhs)) return 1;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) ad[i * n + j] = rhs[i * (n + 1) + j];
        bd[i] = rhs[i * (n + 1) + n];
    }
    /* cd = K M^-1: M' cd' = K' */
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) rhs[i * n + j] = m[j * n + i];
        cd[i] = k[i];
    }
    if (solve(n, rhs, 1, cd)) return 1;
    s = 0.0;
    for (i = 0; i < n; i++) s += k[i] * bd[i];
    dd[0] = 0.0 + 0.5 * s;
    memset(part, 0, sizeof(double) * ((n + 1) * cp + 1));
    for (c = 0; c <= n; c++) {
        double out = 0.0;
        for (i = 0; i < n; i++) {
            const double v = c < n ? ad[i * n + c] : bd[i];
            part[c * cp + i] = v;
            out += cd[i] * v;
        }
        part[c * cp + n] = out;
    }
    part[(n + 1) * cp] = dd[0];
    return 0;
}

/* ------------------------------------------------------------------ the whole design
 * lean_design: steps 1-5 with the LAPACK routines called here, through the pointers scipy
 * exports for Cython (scipy.linalg.cython_lapack: the routines scipy.linalg.lapack wraps,
 * so the same numbers as the Python-driven steps, from the same inputs, with the same
 * workspace sizes; Fortran conventions: column-major, arguments by reference). */
typedef void dgebal_t(char *, int *, double *, int *, int *, int *, double *, int *);
typedef void dgeev_t(char *, char *, int *, double *, int *, double *, double *, double *,
                     int *, double *, int *, double *, int *, int *);
typedef int select_t(double *, double *);
typedef void dgees_t(char *, char *, select_t *, int *, double *, int *, int *, double *,
                     double *, double *, int *, double *, int *, int *, int *);

static int left_half_plane(double *re, double *im) {
    (void)im;
    return *re < 0.0;
}

/* column-major copy of the row-major r x c matrix a */
static void to_fortran(long r, long c, const double *a, double *f) {
    long i, j;
    for (i = 0; i < r; i++)
        for (j = 0; j < c; j++) f[i + j * r] = a[i * c + j];
}

#define WORK 1024

/* lapack: dgebal, dgeev, dgees; lwork[0] dgeev without vectors (3 w), lwork[1] dgees (2n),
 * lwork[2] dgeev with vectors (n). Outputs as lean_compensator, k (n). Returns 0, or the
 * step that did not accept (10 + LAPACK info where a routine failed). */
int lean_design(void *const *lapack, const int *lwork, long n, const double *a,
                const double *b2, const double *cy, double du, const double *l, double ts,
                const double *q, double r, double *k, double *ad, double *bd, double *cd,
                double *dd, double *part) {
    dgebal_t *gebal = (dgebal_t *)lapack[0];
    dgeev_t *geev = (dgeev_t *)lapack[1];
    dgees_t *gees = (dgees_t *)lapack[2];
    double h[4 * NL * NL], f[4 * NL * NL], g[4 * NL * NL], scale[2 * NL], t[NL], out[2];
    double wr[2 * NL], wi[2 * NL], work[WORK], vs[4 * NL * NL], a_cl[NL * NL], eta, rho = 0.0;
    double vl[NL * NL], vr[NL * NL];
    int w = (int)(2 * n), ni = (int)n, one = 1, ilo, ihi, info, sdim, bwork[2 * NL], i;
    char job_s = 'S', no = 'N', yes = 'V', sort = 'S';
    if (n < 1 || n > NL || lwork[0] > WORK || lwork[1] > WORK || lwork[2] > WORK) return 2;
    if (lean_hamiltonian(n, a, b2, q, r, h, out) != 0) return 2;
    for (i = 0; i < w * w; i++)
        if (!isfinite(h[i])) return 2;
    to_fortran(w, w, h, f);
    gebal(&job_s, &w, f, &w, &ilo, &ihi, scale, &info);
    if (info != 0) return 10 + info;
    memcpy(g, f, sizeof(double) * w * w);
    geev(&no, &no, &w, g, &w, wr, wi, vl, &one, vr, &one, work, (int *)&lwork[0], &info);
    if (info != 0) return 10 + info;
    for (i = 0; i < w; i++) {
        const double m = hypot(wr[i], wi[i]);
        if (m > rho || i == 0) rho = m;
    }
    for (i = 0; i < ni; i++) t[i] = scale[i];
    lean_scaled_hamiltonian(n, a, b2, q, r, out[0], rho, t, h, out);
    to_fortran(w, w, h, f);
    gees(&yes, &sort, left_half_plane, &w, f, &w, &sdim, wr, wi, vs, &w, work,
         (int *)&lwork[1], bwork, &info);
    if (info != 0) return 10 + info;
    if (sdim != ni) return 3;
    if (lean_gain(n, a, b2, q, r, out[0], out[1], t, vs, k, a_cl, &eta) != 0) return 4;
    to_fortran(n, n, a_cl, f);
    geev(&yes, &yes, &ni, f, &ni, wr, wi, vl, &ni, vr, &ni, work, (int *)&lwork[2], &info);
    if (info != 0) return 10 + info;
    if (lean_certify(n, a_cl, wr, wi, vl, vr) != 0) return 5;
    return lean_compensator(n, a, b2, cy, du, k, l, ts, ad, bd, cd, dd, part) ? 6 : 0;
}
