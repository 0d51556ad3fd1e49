/*
 * A misbehaving FMI 2.0 FMU for the isolation tests (tests/cosim/fault_fmus.py builds it).
 *
 * The model is the SDOF structure of the library (Table 3.1 / RCO): inputs F_actuator,
 * F_disturbance; outputs x, v, a of the damping point; parameters m, k, c; the same value
 * references as fmus/sdof.fmu. Co-Simulation steps it with RK4 (substeps <= 1e-5 s); Model
 * Exchange exposes the ODE. One FMI function misbehaves, chosen at compile time:
 *
 *   FAULT_CALL: 0 none, 1 fmi2Instantiate, 2 fmi2ExitInitializationMode,
 *               3 fmi2GetReal (t >= FAULT_TIME), 4 fmi2DoStep (t >= FAULT_TIME),
 *               5 fmi2GetDerivatives
 *   FAULT_KIND: 1 segfault (write through NULL), 2 hang (endless loop), 3 abort()
 */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef FAULT_CALL
#define FAULT_CALL 0
#endif
#ifndef FAULT_KIND
#define FAULT_KIND 1
#endif
#define FAULT_TIME 0.01

enum { VR_X, VR_V, VR_DX, VR_DV, VR_FA, VR_FD, VR_A, VR_M, VR_K, VR_C, N_VR };

typedef struct {
    double r[N_VR];
    double time;
    double slope[2]; /* dF_actuator/dt, dF_disturbance/dt over the current step */
} Model;

static void misbehave(void)
{
#if FAULT_KIND == 1
    int *volatile nowhere = NULL; /* volatile: the compiler cannot drop the write */
    *nowhere = 1;
    raise(SIGSEGV); /* should the write not fault */
#elif FAULT_KIND == 2
    volatile unsigned long spin = 0;
    const char *mark = getenv("FAULT_FMU_HANG_MARK"); /* tells a test the hang has begun */
    FILE *f = mark ? fopen(mark, "w") : NULL;
    if (f)
        fclose(f);
    for (;;)
        ++spin;
#else
    abort();
#endif
}

#define FAULT_AT(call, when) do { if (FAULT_CALL == (call) && (when)) misbehave(); } while (0)

static double accel(const double *r, double x, double v, double fa, double fd)
{
    return (fa + fd - r[VR_K] * x - r[VR_C] * v) / r[VR_M];
}

static void outputs(Model *m)
{
    double *r = m->r;
    r[VR_DX] = r[VR_V];
    r[VR_A] = accel(r, r[VR_X], r[VR_V], r[VR_FA], r[VR_FD]);
    r[VR_DV] = r[VR_A];
}

/* ---- common ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[])
{
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging)
{
    Model *m;
    FAULT_AT(1, 1);
    m = calloc(1, sizeof(Model));
    if (!m)
        return NULL;
    m->r[VR_M] = 1.2;
    m->r[VR_K] = 1.0e6;
    m->r[VR_C] = 10.95;
    outputs(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_on, fmi2Real stop)
{
    ((Model *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FAULT_AT(2, 1);
    outputs((Model *)c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c)
{
    Model *m = c;
    double mass = 1.2, k = 1.0e6, damping = 10.95;
    memset(m, 0, sizeof(*m));
    m->r[VR_M] = mass;
    m->r[VR_K] = k;
    m->r[VR_C] = damping;
    outputs(m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Model *m = c;
    size_t i;
    FAULT_AT(3, m->time >= FAULT_TIME - 1e-12);
    outputs(m);
    for (i = 0; i < n; ++i) {
        if (vr[i] >= N_VR)
            return fmi2Error;
        v[i] = m->r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[])
{
    Model *m = c;
    size_t i;
    for (i = 0; i < n; ++i) {
        if (vr[i] >= N_VR)
            return fmi2Error;
        m->r[vr[i]] = v[i];
        if (vr[i] == VR_FA || vr[i] == VR_FD)
            m->slope[vr[i] - VR_FA] = 0.0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s)
{
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dz[], fmi2Real du[])
{
    return fmi2Error;
}

/* ---- Model Exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    memset(info, 0, sizeof(*info));
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior,
                                       fmi2Boolean *enter_event, fmi2Boolean *terminate)
{
    *enter_event = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t)
{
    ((Model *)c)->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n)
{
    Model *m = c;
    if (n != 2)
        return fmi2Error;
    m->r[VR_X] = x[0];
    m->r[VR_V] = x[1];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n)
{
    Model *m = c;
    FAULT_AT(5, 1);
    if (n != 2)
        return fmi2Error;
    outputs(m);
    dx[0] = m->r[VR_DX];
    dx[1] = m->r[VR_DV];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n)
{
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n)
{
    Model *m = c;
    if (n != 2)
        return fmi2Error;
    x[0] = m->r[VR_X];
    x[1] = m->r[VR_V];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n)
{
    if (n != 2)
        return fmi2Error;
    x[0] = 1e-6;
    x[1] = 1e-4;
    return fmi2OK;
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    Model *m = c;
    size_t i;
    for (i = 0; i < n; ++i) {
        if ((vr[i] != VR_FA && vr[i] != VR_FD) || order[i] != 1)
            return fmi2Error;
        m->slope[vr[i] - VR_FA] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[], fmi2Real v[])
{
    return fmi2Error;
}

static void derivative(const Model *m, double s, const double *y, double *dy)
{
    const double *r = m->r;
    dy[0] = y[1];
    dy[1] = accel(r, y[0], y[1], r[VR_FA] + m->slope[0] * s, r[VR_FD] + m->slope[1] * s);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    Model *m = c;
    int i, j, n = (int)ceil(h / 1e-5 - 1e-9);
    double y[2] = {m->r[VR_X], m->r[VR_V]}, dt = h / (n > 0 ? n : 1), s = 0.0;
    FAULT_AT(4, t >= FAULT_TIME - 1e-12);
    for (i = 0; i < n; ++i, s += dt) {
        double k1[2], k2[2], k3[2], k4[2], tmp[2];
        derivative(m, s, y, k1);
        for (j = 0; j < 2; ++j) tmp[j] = y[j] + 0.5 * dt * k1[j];
        derivative(m, s + 0.5 * dt, tmp, k2);
        for (j = 0; j < 2; ++j) tmp[j] = y[j] + 0.5 * dt * k2[j];
        derivative(m, s + 0.5 * dt, tmp, k3);
        for (j = 0; j < 2; ++j) tmp[j] = y[j] + dt * k3[j];
        derivative(m, s + dt, tmp, k4);
        for (j = 0; j < 2; ++j) y[j] += dt / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
    m->r[VR_FA] += m->slope[0] * h;
    m->r[VR_FD] += m->slope[1] * h;
    m->r[VR_X] = y[0];
    m->r[VR_V] = y[1];
    m->time = t + h;
    outputs(m);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    return fmi2Error;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    return fmi2Error;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    return fmi2Error;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    return fmi2Error;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    return fmi2Error;
}
