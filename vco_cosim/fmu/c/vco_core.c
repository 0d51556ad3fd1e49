/*
 * vco_core.c - the model core shared by the FMI 2 and FMI 3 wrappers (see vco_core.h).
 */
#include <math.h>
#include <string.h>

#include "vco_core.h"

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

int vco_update(VcoCore *core) {
    double *r = core->s.r;
    if (!core->s.dirty) return 0;
    core->arg[0] = &core->s.time;
    core->arg[1] = r + OFF_X;
    core->arg[2] = r + OFF_U;
    core->arg[3] = r + OFF_P;
    core->res[0] = r + OFF_DX;
    core->res[1] = r + OFF_Z;
    core->res[2] = r + OFF_PC;
    if (VCO_ODE(core->arg, core->res, core->iw, core->w, 0)) return 1;
    core->s.dirty = 0;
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
    core->s.dirty = 1;
}

void vco_set_defaults(VcoCore *core) {
    memset(&core->s, 0, sizeof core->s);
    memcpy(core->s.r, VCO_REAL_START, sizeof(double) * VCO_NR);
    core->s.dirty = 1;
    core->s.mode = MODE_INSTANTIATED;
    vco_invalidate_maps(core);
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

void vco_invalidate_maps(VcoCore *core) {
    core->maps.count = 0;
    core->maps.next = 0;
}

/* x(t0 + h) by the exact discretisation for the held or ramped input (exact_step.h). */
static int advance(VcoCore *core, double t0, double h) {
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
    vco_apply_map(VCO_NX, VCO_NW, map, core->s.r + OFF_X, w0, w1);
    return 0;
}
#else
void vco_invalidate_maps(VcoCore *core) { (void)core; }

/* x(t0 + h) by classical RK4 in ceil(h / VCO_MAX_STEP) equal substeps. */
static int advance(VcoCore *core, double t0, double h) {
    double *x = core->s.r + OFF_X, *u0 = core->s.r + OFF_U, *udot = core->s.udot, dt;
    long n = (long)ceil(h / VCO_MAX_STEP - 1e-9), s;
    int i, j;
    if (n < 1) n = 1;
    dt = h / (double)n;
    for (s = 0; s < n; s++) {
        double ts = t0 + (double)s * dt;
        double off[4] = {0.0, 0.5, 0.5, 1.0};
        for (j = 0; j < 4; j++) {
            const double *xs = x;
            double tj = ts + off[j] * dt;
            if (j > 0) {
                for (i = 0; i < VCO_NX; i++) core->xt[i] = x[i] + off[j] * dt * core->k[j - 1][i];
                xs = core->xt;
            }
            for (i = 0; i < VCO_NU; i++) core->ut[i] = u0[i] + udot[i] * (tj - t0);
            if (eval_rhs(core, tj, xs, core->ut, core->k[j])) return 1;
        }
        for (i = 0; i < VCO_NX; i++)
            x[i] += dt / 6.0 * (core->k[0][i] + 2.0 * core->k[1][i] + 2.0 * core->k[2][i] +
                                core->k[3][i]);
    }
    return 0;
}
#endif

int vco_do_step(VcoCore *core, double t0, double h, int *bad_state) {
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
    core->s.dirty = 1;
    return 0;
}
