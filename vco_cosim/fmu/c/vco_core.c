/*
 * vco_core.c - the model core shared by the FMI 2 and FMI 3 wrappers (see vco_core.h).
 *
 * Unity build: the generated CasADi code (model_casadi.inc) is compiled in this
 * translation unit, so the compiler inlines the RK4 stage function (its argument arrays,
 * null checks and call) into the substep loop (VCO_FLATTEN; build.py compiles -O3, no
 * -ffast-math and no -march, so the arithmetic is IEEE double as written, with no FMA
 * contraction).
 * It is shipped as a .inc, not a .c, so that an importer compiling every .c gets its
 * symbols once.
 */
#include <math.h>
#include <string.h>

#include "vco_core.h"
#include "model_casadi.inc"

/* Inline every call in the function (the generated model code), where the compiler can. */
#if defined(__GNUC__)
#define VCO_FLATTEN __attribute__((flatten))
#else
#define VCO_FLATTEN
#endif

/* No vectorisation (GCC -O3) of the exact step of a small model: it would load the inputs
 * and slopes, which fmi2SetReal and fmi2SetRealInputDerivatives have just stored one by
 * one, in 16-byte pairs, which store forwarding cannot serve: a stall in every step, about
 * as long as applying the map of a 2-state model. Vectorising reorders no arithmetic, so
 * the results are the same bits either way; larger models keep it (their map costs more). */
#if defined(__GNUC__) && !defined(__clang__) && VCO_NX <= 4
#define VCO_NO_VECTORIZE __attribute__((optimize("no-tree-vectorize")))
#else
#define VCO_NO_VECTORIZE
#endif

/* ---- CasADi calls ------------------------------------------------------------------- */

static void work_size(int (*work)(casadi_int *, casadi_int *, casadi_int *, casadi_int *),
                      casadi_int sz[4]) {
    casadi_int a, r, i, w;
    work(&a, &r, &i, &w);
    if (a > sz[0]) sz[0] = a;
    if (r > sz[1]) sz[1] = r;
    if (i > sz[2]) sz[2] = i;
    if (w > sz[3]) sz[3] = w;
}

int vco_core_alloc(VcoCore *core, VcoAlloc alloc, void *env) {
    casadi_int sz[4] = {0, 0, 0, 0};
    work_size(VCO_RHS_WORK, sz);
    work_size(VCO_ODE_WORK, sz);
    work_size(VCO_FWD_WORK, sz);
    work_size(VCO_START_WORK, sz);
    work_size(VCO_TQ_WORK, sz);
    work_size(VCO_RHSQ_WORK, sz);
    work_size(VCO_ODEQ_WORK, sz);
    work_size(VCO_ZQ_WORK, sz);
    core->arg = (const casadi_real **)alloc(env, (size_t)sz[0], sizeof(casadi_real *));
    core->res = (casadi_real **)alloc(env, (size_t)sz[1], sizeof(casadi_real *));
    core->iw = (casadi_int *)alloc(env, (size_t)sz[2], sizeof(casadi_int));
    core->w = (casadi_real *)alloc(env, (size_t)sz[3], sizeof(casadi_real));
    return !core->arg || !core->res || !core->iw || !core->w;
}

void vco_core_free(VcoCore *core, VcoFree release, void *env) {
    if (core->arg) release(env, (void *)core->arg);
    if (core->res) release(env, core->res);
    if (core->iw) release(env, core->iw);
    if (core->w) release(env, core->w);
}

/* der(x) only, for the integrator. */
static int eval_rhs(VcoCore *core, double t, const double *x, const double *u, double *xdot) {
    core->arg[0] = &t;
    core->arg[1] = x;
    core->arg[2] = u;
    core->arg[3] = core->s.r + OFF_P;
    core->res[0] = xdot;
    return VCO_RHS(core->arg, core->res, core->iw, core->w, 0);
}

static int eval_fwd(VcoCore *core, const double *x, const double *u, const double *dx,
                    const double *du, double *dxdot, double *dz) {
    core->arg[0] = &core->s.time;
    core->arg[1] = x;
    core->arg[2] = u;
    core->arg[3] = core->s.r + OFF_P;
    core->arg[4] = dx;
    core->arg[5] = du;
    core->res[0] = dxdot;
    core->res[1] = dz;
    return VCO_FWD(core->arg, core->res, core->iw, core->w, 0);
}

int vco_directional(VcoCore *core, const double *dx, const double *du, double *dxdot,
                    double *dz) {
    return eval_fwd(core, core->s.r + OFF_X, core->s.r + OFF_U, dx, du, dxdot, dz);
}

/* ---- the time part q = g(t, p) (codegen.time_split) ---------------------------------- */

/* Same bits (so +0 and -0 differ): a cached q serves only the time it was made for. */
static int same_time(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* q(t): from the cache when one of its two latest times is t (the hits that occur: a
 * substep's last stage time is the next one's first, or the step's end time), else
 * evaluated into the oldest slot. The pointer stays valid for the next VCO_NTQ - 1
 * evaluations. */
static const double *time_part(VcoCore *core, const double *p, double t) {
    TimePartCache *c = &core->tq;
    const casadi_real *arg[2];
    casadi_real *res[1];
    int k = (c->next + VCO_NTQ - 1) % VCO_NTQ, j = (c->next + VCO_NTQ - 2) % VCO_NTQ;
    if (VCO_NQ == 0) return c->q[0];
    if (c->count > 0 && same_time(c->t[k], t)) return c->q[k];
    if (c->count > 1 && same_time(c->t[j], t)) return c->q[j];
    k = c->next;
    c->t[k] = t;
    arg[0] = &c->t[k];
    arg[1] = p;
    res[0] = c->q[k];
    VCO_TQ(arg, res, core->iw, core->w, 0);
    c->next = (k + 1) % VCO_NTQ;
    if (c->count < VCO_NTQ) c->count++;
    return c->q[k];
}

/* The generated functions' arguments at the current point: t, x, u, p and the
 * time-dependent parameters */
static void model_args(VcoCore *core, const casadi_real *arg[5]) {
    double *r = core->s.r;
    arg[4] = time_part(core, r + OFF_P, core->s.time);
    arg[0] = &core->s.time;
    arg[1] = r + OFF_X;
    arg[2] = r + OFF_U;
    arg[3] = r + OFF_P;
}

int vco_update(VcoCore *core) {
    double *r = core->s.r;
    const casadi_real *arg[5];
    casadi_real *res[3];
    if (!core->s.dirty) return 0;
    model_args(core, arg);
    res[0] = r + OFF_DX;
    res[1] = r + OFF_Z;
    res[2] = r + OFF_PC;
    if (VCO_ODEQ(arg, res, core->iw, core->w, 0)) return 1;
    core->s.dirty = 0;
    return 0;
}

int vco_update_z(VcoCore *core) {
    double *r = core->s.r;
    const casadi_real *arg[5];
    casadi_real *res[1];
    if (!(core->s.dirty & VCO_STALE_Z)) return 0;
    model_args(core, arg);
    res[0] = r + OFF_Z;
    if (VCO_ZQ(arg, res, core->iw, core->w, 0)) return 1;
    core->s.dirty &= ~VCO_STALE_Z;
    return 0;
}

void vco_apply_state_starts(VcoCore *core) {
    double x0[AT_LEAST_1(VCO_NX)];
    int i;
    core->arg[0] = core->s.r + OFF_P;
    core->res[0] = x0;
    if (VCO_START(core->arg, core->res, core->iw, core->w, 0)) return;
    for (i = 0; i < VCO_NX; i++)
        if (!core->s.x_set[i]) core->s.r[OFF_X + i] = x0[i];
    core->s.dirty = VCO_STALE;
}

void vco_set_defaults(VcoCore *core) {
    memset(&core->s, 0, sizeof core->s);
    memcpy(core->s.r, VCO_REAL_START, sizeof(double) * VCO_NR);
    core->s.dirty = VCO_STALE;
    core->s.mode = MODE_INSTANTIATED;
    vco_invalidate_caches(core);
    vco_apply_state_starts(core);
}

/* ---- the state update over one step ------------------------------------------------- */

#if VCO_STEPPING_EXACT
/* h * [[A, B, c, 0], [0, 0, 0, I], [0, 0, 0, 0]] into m (VCO_NA x VCO_NA). Columns of A
 * and B come from the CasADi forward derivative (exact for the affine f, no differencing);
 * c = f(t, 0, 0, p). */
static int augmented_matrix(VcoCore *core, double h, double *m) {
    double zx[AT_LEAST_1(VCO_NX)], zu[AT_LEAST_1(VCO_NU)], col[AT_LEAST_1(VCO_NX)];
    double dx[AT_LEAST_1(VCO_NX)], du[AT_LEAST_1(VCO_NU)], dz[AT_LEAST_1(VCO_NZ)];
    int i, j;
    memset(zx, 0, sizeof zx);
    memset(zu, 0, sizeof zu);
    memset(m, 0, sizeof(double) * VCO_NA * VCO_NA);
    for (j = 0; j < VCO_NX + VCO_NU; j++) {
        memset(dx, 0, sizeof dx);
        memset(du, 0, sizeof du);
        if (j < VCO_NX)
            dx[j] = 1.0;
        else
            du[j - VCO_NX] = 1.0;
        if (eval_fwd(core, zx, zu, dx, du, col, dz)) return 1;
        for (i = 0; i < VCO_NX; i++) m[i * VCO_NA + j] = h * col[i];
    }
    if (eval_rhs(core, core->s.time, zx, zu, col)) return 1;
    for (i = 0; i < VCO_NX; i++) m[i * VCO_NA + VCO_NX + VCO_NU] = h * col[i];
    for (i = 0; i < VCO_NW; i++) m[(VCO_NX + i) * VCO_NA + VCO_NX + VCO_NW + i] = h;
    return 0;
}

/* The cached map (top rows of exp(M h)) for step h, computed on first use; NULL with
 * *status 1 (evaluation failed) or 3 (the map is not finite: A, B or c are not). */
static const double *step_map(VcoCore *core, double h, int *status) {
    StepMapCache *c = &core->maps;
    double *a = c->work[0], *e = c->work[1];
    int k, i;
    for (k = 0; k < c->count; k++)
        if (c->h[k] == h) return c->map[k];
    k = c->next;
    *status = 1;
    if (augmented_matrix(core, h, a)) return NULL;
    *status = 3;
    if (vco_expm(VCO_NA, a, e, c->work[2], c->scale)) return NULL;
    for (i = 0; i < VCO_NX * VCO_NA; i++)
        if (!isfinite(e[i])) return NULL;
    memcpy(c->map[k], e, sizeof(double) * VCO_NX * VCO_NA);
    c->h[k] = h;
    c->next = (k + 1) % VCO_NMAPS;
    if (c->count < VCO_NMAPS) c->count++;
    return c->map[k];
}

static void invalidate_maps(VcoCore *core) {
    core->maps.count = 0;
    core->maps.next = 0;
}

/* x <- Phi x + G0 w0 + G1 w1 for the top rows "map" (VCO_NX x VCO_NA) of exp(M), the
 * sizes known here so that the compiler unrolls the loops; per row the sum runs left to
 * right, x terms first, then (G0 w0 + G1 w1) per input (the same operations
 * as the earlier loops with the sizes as arguments, so the same bits). */
VCO_NO_VECTORIZE static void apply_map(const double *map, double *x, const double *w0,
                                 const double *w1) {
    double xn[AT_LEAST_1(VCO_NX)];
    int i, j;
    for (i = 0; i < VCO_NX; i++) {
        const double *row = map + i * VCO_NA;
        double s = 0.0;
        for (j = 0; j < VCO_NX; j++) s += row[j] * x[j];
        for (j = 0; j < VCO_NW; j++) s += row[VCO_NX + j] * w0[j] + row[VCO_NX + VCO_NW + j] * w1[j];
        xn[i] = s;
    }
    memcpy(x, xn, sizeof(double) * VCO_NX);
}

/* x(t0 + h) by the exact discretisation for the held or ramped input (exact_step.h). */
VCO_NO_VECTORIZE static int advance(VcoCore *core, double t0, double h) {
    double w0[VCO_NW], w1[VCO_NW];
    int i, status = 0;
    const double *map = step_map(core, h, &status);
    (void)t0;
    if (map == NULL) return status;
    for (i = 0; i < VCO_NU; i++) {
        w0[i] = core->s.r[OFF_U + i];
        w1[i] = core->s.udot[i];
    }
    w0[VCO_NU] = 1.0;
    w1[VCO_NU] = 0.0;
    apply_map(map, core->s.r + OFF_X, w0, w1);
    return 0;
}
#else
static void invalidate_maps(VcoCore *core) { (void)core; }

/* What an RK4 stage needs of its time tj: the inputs u(tj) and the time part q(tj). */
typedef struct {
    double t;
    double u[AT_LEAST_1(VCO_NU)];
    const double *q; /* in the TimePartCache */
} StageTime;

static void stage_time(VcoCore *core, const double *p, double t0, double tj, StageTime *st) {
    int i;
    st->t = tj;
    for (i = 0; i < VCO_NU; i++) st->u[i] = core->s.r[OFF_U + i] + core->s.udot[i] * (tj - t0);
    st->q = time_part(core, p, tj);
}

/* der(x) at stage time st for state x: f(t, x, u, p, q), inlined (unity build). */
static int stage_rhs(const VcoCore *core, const double *p, const StageTime *st,
                     const double *x, double *xdot) {
    const casadi_real *arg[5];
    casadi_real *res[1];
    arg[0] = &st->t;
    arg[1] = x;
    arg[2] = st->u;
    arg[3] = p;
    arg[4] = st->q;
    res[0] = xdot;
    return VCO_RHSQ(arg, res, core->iw, core->w, 0);
}

/* x(t0 + h) by classical RK4 in n = ceil(h / VCO_MAX_STEP) equal substeps. The stage
 * times of a substep are ts, ts + dt/2 (stages 2 and 3) and ts + dt; each one's inputs
 * and time part are computed once, and the time part is reused wherever ts + dt is the
 * next substep's ts (or the step's end time, for the outputs and the next step).
 * Arithmetic and operation order are those of the textbook loop (xt = x + (c dt) k,
 * x += dt/6 (k1 + 2 k2 + 2 k3 + k4)), so the results are the same bits. */
VCO_FLATTEN static int advance(VcoCore *core, double t0, double h) {
    double x[AT_LEAST_1(VCO_NX)], p[AT_LEAST_1(VCO_NP)], xt[AT_LEAST_1(VCO_NX)];
    double k[4][AT_LEAST_1(VCO_NX)], dt, half, whole;
    StageTime start, mid, end;
    long n = (long)ceil(h / VCO_MAX_STEP - 1e-9), s;
    int i, status = 0;
    if (n < 1) n = 1;
    dt = h / (double)n;
    half = 0.5 * dt;
    whole = 1.0 * dt;
    memcpy(x, core->s.r + OFF_X, sizeof(double) * VCO_NX);
    memcpy(p, core->s.r + OFF_P, sizeof(double) * VCO_NP);
    for (s = 0; s < n; s++) {
        double ts = t0 + (double)s * dt;
        stage_time(core, p, t0, ts + 0.0 * dt, &start);
        stage_time(core, p, t0, ts + half, &mid);
        stage_time(core, p, t0, ts + whole, &end);
        status |= stage_rhs(core, p, &start, x, k[0]);
        for (i = 0; i < VCO_NX; i++) xt[i] = x[i] + half * k[0][i];
        status |= stage_rhs(core, p, &mid, xt, k[1]);
        for (i = 0; i < VCO_NX; i++) xt[i] = x[i] + half * k[1][i];
        status |= stage_rhs(core, p, &mid, xt, k[2]);
        for (i = 0; i < VCO_NX; i++) xt[i] = x[i] + whole * k[2][i];
        status |= stage_rhs(core, p, &end, xt, k[3]);
        if (status) break;
        for (i = 0; i < VCO_NX; i++)
            x[i] += dt / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
    memcpy(core->s.r + OFF_X, x, sizeof(double) * VCO_NX);
    return status ? 1 : 0;
}
#endif

void vco_invalidate_caches(VcoCore *core) {
    core->tq.count = 0;
    core->tq.next = 0;
    invalidate_maps(core);
}

VCO_NO_VECTORIZE int vco_do_step(VcoCore *core, double t0, double h, int *bad_state) {
    double *x = core->s.r + OFF_X, *u0 = core->s.r + OFF_U, *udot = core->s.udot;
    int i, status = advance(core, t0, h);
    if (status) return status;
    for (i = 0; i < VCO_NX; i++) {
        if (!isfinite(x[i])) {
            core->s.mode = MODE_ERROR;
            *bad_state = i;
            return 2;
        }
    }
    for (i = 0; i < VCO_NU; i++) {
        u0[i] += udot[i] * h;
        udot[i] = 0.0;
    }
    core->s.time = t0 + h;
    core->s.dirty = VCO_STALE;
    return 0;
}
