/*
 * A vendor-style FMI 3.0 FMU for the tests (tests/cosim/vendor3_fmus.py builds it): a
 * two-mass chain whose forces, positions, velocities, accelerations and parameters are
 * all Float64 arrays [2]. Mass 1 is the damping point, tied to ground by k[1], c[1];
 * mass 2 hangs on it by k[2], c[2]:
 *
 *   m1 a1 = -k1 x1 - c1 v1 - k2 (x1 - x2) - c2 (v1 - v2) + F_act[1] + F_dist[1]
 *   m2 a2 = -k2 (x2 - x1) - c2 (v2 - v1) + F_act[2] + F_dist[2]
 *
 * Model Exchange exposes the ODE (4 states, no events); Co-Simulation steps it with RK4,
 * substeps <= 1e-5 s, inputs held over the step. Functions the tests do not use are
 * exported (fmpy loads every fmi3 symbol) and return fmi3Error. The value references
 * are in VR below and in vendor3_fmus.py's modelDescription.xml.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

typedef int fmi3Status;
enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal };
typedef void (*LogMessage)(void *env, fmi3Status status, const char *category,
                           const char *message);

enum { VR_TIME, VR_MASS, VR_STIFF, VR_DAMP, VR_FACT, VR_FDIST, VR_POS, VR_VEL, VR_ACC,
       VR_DPOS, VR_DVEL, N_ARRAYS };

typedef struct {
    double time;
    double mass[2], stiff[2], damp[2], f_act[2], f_dist[2];
    double x[4]; /* pos[1], pos[2], vel[1], vel[2] */
    void *env;
    LogMessage log;
} Model;

static void derivatives(const Model *m, const double *x, double *dx)
{
    double s1 = -m->stiff[0] * x[0] - m->damp[0] * x[2];
    double s2 = -m->stiff[1] * (x[0] - x[1]) - m->damp[1] * (x[2] - x[3]);
    dx[0] = x[2];
    dx[1] = x[3];
    dx[2] = (s1 + s2 + m->f_act[0] + m->f_dist[0]) / m->mass[0];
    dx[3] = (-s2 + m->f_act[1] + m->f_dist[1]) / m->mass[1];
}

static double *array_of(Model *m, unsigned vr, double *scratch)
{
    switch (vr) {
    case VR_TIME: scratch[0] = m->time; return scratch;
    case VR_MASS: return m->mass;
    case VR_STIFF: return m->stiff;
    case VR_DAMP: return m->damp;
    case VR_FACT: return m->f_act;
    case VR_FDIST: return m->f_dist;
    case VR_POS: return m->x;
    case VR_VEL: return m->x + 2;
    default: return NULL;
    }
}

static size_t size_of(unsigned vr) { return vr == VR_TIME ? 1 : 2; }

static void *instantiate(const char *token, void *env, LogMessage log)
{
    Model *m;
    if (!token || strcmp(token, "{6f1c0a52-3b0e-4c9e-9d57-vendor3}") != 0)
        return NULL;
    m = calloc(1, sizeof(Model));
    if (!m)
        return NULL;
    m->mass[0] = 1.2; m->mass[1] = 0.3;
    m->stiff[0] = 1.0e6; m->stiff[1] = 2.0e5;
    m->damp[0] = 10.95; m->damp[1] = 2.0;
    m->env = env;
    m->log = log;
    return m;
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT fmi3Status fmi3SetDebugLogging(void *i, bool on, size_t n, const char *const c[])
{
    return fmi3OK;
}

EXPORT void *fmi3InstantiateModelExchange(const char *name, const char *token,
                                          const char *resources, bool visible, bool logging,
                                          void *env, LogMessage log)
{
    return instantiate(token, env, log);
}

EXPORT void *fmi3InstantiateCoSimulation(const char *name, const char *token,
                                         const char *resources, bool visible, bool logging,
                                         bool event_mode, bool early_return,
                                         const unsigned *required, size_t n_required,
                                         void *env, LogMessage log, void *intermediate)
{
    return instantiate(token, env, log);
}

EXPORT void fmi3FreeInstance(void *i) { free(i); }

EXPORT fmi3Status fmi3EnterInitializationMode(void *i, bool tol_defined, double tol,
                                              double start, bool stop_defined, double stop)
{
    ((Model *)i)->time = start;
    return fmi3OK;
}

EXPORT fmi3Status fmi3ExitInitializationMode(void *i) { return fmi3OK; }
EXPORT fmi3Status fmi3EnterEventMode(void *i) { return fmi3OK; }
EXPORT fmi3Status fmi3Terminate(void *i) { return fmi3OK; }
EXPORT fmi3Status fmi3EnterContinuousTimeMode(void *i) { return fmi3OK; }
EXPORT fmi3Status fmi3EnterStepMode(void *i) { return fmi3OK; }

EXPORT fmi3Status fmi3Reset(void *i)
{
    Model *m = i;
    void *env = m->env;
    LogMessage log = m->log;
    Model *fresh = instantiate("{6f1c0a52-3b0e-4c9e-9d57-vendor3}", env, log);
    if (!fresh)
        return fmi3Error;
    *m = *fresh;
    free(fresh);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFloat64(void *i, const unsigned vr[], size_t nvr, double values[],
                                 size_t n_values)
{
    Model *m = i;
    size_t k = 0;
    double scratch[4];
    for (size_t j = 0; j < nvr; ++j) {
        const double *src = array_of(m, vr[j], scratch);
        if (vr[j] == VR_ACC || vr[j] == VR_DPOS || vr[j] == VR_DVEL) {
            derivatives(m, m->x, scratch);
            src = vr[j] == VR_DPOS ? scratch : scratch + 2;
        }
        if (!src || k + size_of(vr[j]) > n_values) {
            if (m->log)
                m->log(m->env, fmi3Error, "logStatusError", "fmi3GetFloat64: bad reference");
            return fmi3Error;
        }
        memcpy(values + k, src, size_of(vr[j]) * sizeof(double));
        k += size_of(vr[j]);
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetFloat64(void *i, const unsigned vr[], size_t nvr,
                                 const double values[], size_t n_values)
{
    Model *m = i;
    size_t k = 0;
    double scratch[4];
    for (size_t j = 0; j < nvr; ++j) {
        double *dst = array_of(m, vr[j], scratch);
        if (!dst || vr[j] == VR_TIME || k + size_of(vr[j]) > n_values) {
            if (m->log)
                m->log(m->env, fmi3Error, "logStatusError", "fmi3SetFloat64: bad reference");
            return fmi3Error;
        }
        memcpy(dst, values + k, size_of(vr[j]) * sizeof(double));
        k += size_of(vr[j]);
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3UpdateDiscreteStates(void *i, bool *update, bool *terminate,
                                           bool *nominals_changed, bool *values_changed,
                                           bool *next_defined, double *next_time)
{
    *update = *terminate = *nominals_changed = *values_changed = *next_defined = false;
    *next_time = 0.0;
    return fmi3OK;
}

EXPORT fmi3Status fmi3CompletedIntegratorStep(void *i, bool no_prior, bool *enter_event,
                                              bool *terminate)
{
    *enter_event = *terminate = false;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetTime(void *i, double t)
{
    ((Model *)i)->time = t;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetContinuousStates(void *i, const double x[], size_t n)
{
    if (n != 4)
        return fmi3Error;
    memcpy(((Model *)i)->x, x, sizeof(double) * 4);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetContinuousStates(void *i, double x[], size_t n)
{
    if (n != 4)
        return fmi3Error;
    memcpy(x, ((Model *)i)->x, sizeof(double) * 4);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetContinuousStateDerivatives(void *i, double dx[], size_t n)
{
    if (n != 4)
        return fmi3Error;
    derivatives(i, ((Model *)i)->x, dx);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(void *i, double nominals[], size_t n)
{
    static const double nominal[4] = {1e-6, 1e-6, 1e-4, 1e-4};
    if (n != 4)
        return fmi3Error;
    memcpy(nominals, nominal, sizeof nominal);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetEventIndicators(void *i, double z[], size_t n)
{
    return n == 0 ? fmi3OK : fmi3Error;
}

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(void *i, size_t *n)
{
    *n = 0;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(void *i, size_t *n)
{
    *n = 4;
    return fmi3OK;
}

static void rk4(Model *m, double h)
{
    double k1[4], k2[4], k3[4], k4[4], y[4];
    derivatives(m, m->x, k1);
    for (int j = 0; j < 4; ++j) y[j] = m->x[j] + 0.5 * h * k1[j];
    derivatives(m, y, k2);
    for (int j = 0; j < 4; ++j) y[j] = m->x[j] + 0.5 * h * k2[j];
    derivatives(m, y, k3);
    for (int j = 0; j < 4; ++j) y[j] = m->x[j] + h * k3[j];
    derivatives(m, y, k4);
    for (int j = 0; j < 4; ++j)
        m->x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
}

EXPORT fmi3Status fmi3DoStep(void *i, double t, double h, bool no_prior, bool *event,
                             bool *terminate, bool *early, double *last)
{
    Model *m = i;
    int n = (int)ceil(h / 1e-5 - 1e-9);
    if (n < 1)
        n = 1;
    for (int k = 0; k < n; ++k)
        rk4(m, h / n);
    m->time = t + h;
    *event = *terminate = *early = false;
    *last = m->time;
    return fmi3OK;
}

#define UNUSED(name) EXPORT fmi3Status name(void) { return fmi3Error; }
UNUSED(fmi3ActivateModelPartition)
UNUSED(fmi3DeserializeFMUState)
UNUSED(fmi3EnterConfigurationMode)
UNUSED(fmi3EvaluateDiscreteStates)
UNUSED(fmi3ExitConfigurationMode)
UNUSED(fmi3FreeFMUState)
UNUSED(fmi3GetAdjointDerivative)
UNUSED(fmi3GetBinary)
UNUSED(fmi3GetBoolean)
UNUSED(fmi3GetClock)
UNUSED(fmi3GetDirectionalDerivative)
UNUSED(fmi3GetFMUState)
UNUSED(fmi3GetFloat32)
UNUSED(fmi3GetInt16)
UNUSED(fmi3GetInt32)
UNUSED(fmi3GetInt64)
UNUSED(fmi3GetInt8)
UNUSED(fmi3GetIntervalDecimal)
UNUSED(fmi3GetIntervalFraction)
UNUSED(fmi3GetNumberOfVariableDependencies)
UNUSED(fmi3GetOutputDerivatives)
UNUSED(fmi3GetShiftDecimal)
UNUSED(fmi3GetShiftFraction)
UNUSED(fmi3GetString)
UNUSED(fmi3GetUInt16)
UNUSED(fmi3GetUInt32)
UNUSED(fmi3GetUInt64)
UNUSED(fmi3GetUInt8)
UNUSED(fmi3GetVariableDependencies)
UNUSED(fmi3SerializeFMUState)
UNUSED(fmi3SerializedFMUStateSize)
UNUSED(fmi3SetBinary)
UNUSED(fmi3SetBoolean)
UNUSED(fmi3SetClock)
UNUSED(fmi3SetFMUState)
UNUSED(fmi3SetFloat32)
UNUSED(fmi3SetInt16)
UNUSED(fmi3SetInt32)
UNUSED(fmi3SetInt64)
UNUSED(fmi3SetInt8)
UNUSED(fmi3SetIntervalDecimal)
UNUSED(fmi3SetIntervalFraction)
UNUSED(fmi3SetShiftDecimal)
UNUSED(fmi3SetShiftFraction)
UNUSED(fmi3SetString)
UNUSED(fmi3SetUInt16)
UNUSED(fmi3SetUInt32)
UNUSED(fmi3SetUInt64)
UNUSED(fmi3SetUInt8)
UNUSED(fmi3InstantiateScheduledExecution)
