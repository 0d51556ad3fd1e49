/*
 * vco_fmi3.c - FMI 3.0 Model Exchange + Co-Simulation wrapper of vco-cosim.
 *
 * The model, its variables and the CS step live in the core shared with the FMI 2
 * wrapper (vco_core.h). Value references as there, [x | der(x) | u | z | p | pc], then
 * the Int32 and Boolean constants, then
 *     VR_TIME                 the independent variable time,
 *     VR_UDOT0 + i            der(u_i): Co-Simulation input derivatives (FMI 3 has no
 *                             fmi2SetRealInputDerivatives): the slope of u_i over the next
 *                             doStep, reset to 0 after it (u_i is then held).
 * Float64 variables are scalars (one value per value reference). No events, no clocks.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "vco_core.h"

#define VR_TIME (VR_BOOL0 + VCO_NB)
#define VR_UDOT0 (VR_TIME + 1)

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int cosim;
    int logging;
    VcoCore core;
} Instance;

static void log_msg(Instance *inst, fmi3Status status, const char *category, const char *fmt,
                    ...) {
    char buf[512];
    va_list ap;
    if (inst == NULL || inst->logger == NULL) return;
    if (status == fmi3OK && !inst->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->logger(inst->env, status, category, buf);
}

static fmi3Status fail(Instance *inst, const char *fn, const char *fmt, ...) {
    char buf[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_msg(inst, fmi3Error, "logStatusError", "%s: %s", fn, buf);
    return fmi3Error;
}

static void *core_alloc(void *env, size_t n, size_t size) {
    (void)env;
    return calloc(n ? n : 1, size);
}

static void core_release(void *env, void *p) {
    (void)env;
    free(p);
}

/* ---- Inquire version, logging, instantiation ------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *inst = (Instance *)instance;
    (void)nCategories;
    (void)categories;
    if (inst == NULL) return fmi3Error;
    inst->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

static Instance *instantiate(fmi3String name, fmi3String token, int cosim, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    Instance *inst;
    if (token == NULL || strcmp(token, VCO_GUID) != 0) {
        if (logger)
            logger(env, fmi3Error, "logStatusError",
                   "fmi3Instantiate: instantiationToken does not match this binary");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->env = env;
    inst->logger = logger;
    inst->cosim = cosim;
    inst->logging = loggingOn ? 1 : 0;
    if (vco_core_alloc(&inst->core, core_alloc, NULL)) {
        fmi3FreeInstance(inst);
        return NULL;
    }
    vco_set_defaults(&inst->core);
    log_msg(inst, fmi3OK, "logAll", "instantiated %s (%s) as %s", VCO_MODEL_IDENTIFIER,
            cosim ? "Co-Simulation" : "Model Exchange", name ? name : "");
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)eventModeUsed;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return;
    vco_core_free(&inst->core, core_release, NULL);
    free(inst);
}

/* ---- Initialization, termination, reset ------------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *inst = (Instance *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (inst == NULL) return fmi3Error;
    if (inst->core.s.mode != MODE_INSTANTIATED)
        return fail(inst, "fmi3EnterInitializationMode", "only allowed after instantiation");
    inst->core.s.time = startTime;
    inst->core.s.mode = MODE_INITIALIZATION;
    vco_apply_state_starts(&inst->core);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    if (inst->core.s.mode != MODE_INITIALIZATION)
        return fail(inst, "fmi3ExitInitializationMode", "not in initialization mode");
    vco_apply_state_starts(&inst->core);
    vco_invalidate_caches(&inst->core); /* parameters are fixed from here on */
    if (vco_update(&inst->core))
        return fail(inst, "fmi3ExitInitializationMode", "evaluation failed");
    inst->core.s.mode = MODE_RUNNING;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    inst->core.s.mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    vco_set_defaults(&inst->core);
    return fmi3OK;
}

/* ---- Float64 variables -------------------------------------------------------------- */

static int is_float64(fmi3ValueReference v) {
    return v < VCO_NR || v == VR_TIME || (v >= VR_UDOT0 && v < VR_UDOT0 + VCO_NU);
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (inst == NULL) return fmi3Error;
    if (nValues != nvr) return fail(inst, "fmi3GetFloat64", "nValues %u != %u", (unsigned)nValues,
                                    (unsigned)nvr);
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference v = vr[i];
        if (!is_float64(v)) return fail(inst, "fmi3GetFloat64", "unknown value reference %u", v);
        if (v == VR_TIME) {
            values[i] = inst->core.s.time;
        } else if (v >= VR_UDOT0) {
            values[i] = inst->core.s.udot[v - VR_UDOT0];
        } else {
            if (((v >= OFF_DX && v < OFF_U) || v >= OFF_PC) && vco_update(&inst->core))
                return fail(inst, "fmi3GetFloat64", "evaluation failed");
            if (v >= OFF_Z && v < OFF_P && vco_update_z(&inst->core))
                return fail(inst, "fmi3GetFloat64", "evaluation failed");
            values[i] = inst->core.s.r[v];
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    int before_init;
    size_t i;
    if (inst == NULL) return fmi3Error;
    if (nValues != nvr) return fail(inst, "fmi3SetFloat64", "nValues %u != %u", (unsigned)nValues,
                                    (unsigned)nvr);
    before_init = inst->core.s.mode == MODE_INSTANTIATED || inst->core.s.mode == MODE_INITIALIZATION;
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference v = vr[i];
        if (v >= VR_UDOT0 && v < VR_UDOT0 + VCO_NU) {
            inst->core.s.udot[v - VR_UDOT0] = values[i];
            continue;
        }
        if (v < OFF_DX) {
            if (!before_init)
                return fail(inst, "fmi3SetFloat64",
                            "state (value reference %u) can only be set before "
                            "fmi3ExitInitializationMode (use fmi3SetContinuousStates)", v);
            inst->core.s.x_set[v - OFF_X] = 1;
        } else if (v >= OFF_P && v < OFF_PC) {
            if (!before_init)
                return fail(inst, "fmi3SetFloat64",
                            "parameter (value reference %u) is fixed after initialization", v);
            vco_invalidate_caches(&inst->core);
        } else if (!(v >= OFF_U && v < OFF_Z)) {
            return fail(inst, "fmi3SetFloat64", "value reference %u is not settable", v);
        }
        inst->core.s.r[v] = values[i];
        inst->core.s.dirty = VCO_STALE;
    }
    return fmi3OK;
}

/* ---- Int32 and Boolean constants; the other types have no variables ----------------- */

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    (void)nValues;
    if (inst == NULL) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < VR_INT0 || vr[i] >= VR_INT0 + VCO_NI)
            return fail(inst, "fmi3GetInt32", "unknown value reference %u", vr[i]);
        values[i] = VCO_INT_VALUES[vr[i] - VR_INT0];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    (void)nValues;
    if (inst == NULL) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < VR_BOOL0 || vr[i] >= VR_BOOL0 + VCO_NB)
            return fail(inst, "fmi3GetBoolean", "unknown value reference %u", vr[i]);
        values[i] = VCO_BOOL_VALUES[vr[i] - VR_BOOL0] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

static fmi3Status no_variables(fmi3Instance instance, const char *fn,
                               const fmi3ValueReference vr[], size_t nvr) {
    if (nvr == 0) return fmi3OK;
    return fail((Instance *)instance, fn, "no settable variable of this type (value reference %u)",
                vr ? vr[0] : 0u);
}

#define NO_GET(NAME, T)                                                                      \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,         \
                    T values[], size_t nValues) {                                            \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        return no_variables(instance, #NAME, vr, nvr);                                       \
    }
#define NO_SET(NAME, T)                                                                      \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,         \
                    const T values[], size_t nValues) {                                      \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        return no_variables(instance, #NAME, vr, nvr);                                       \
    }

NO_GET(fmi3GetFloat32, fmi3Float32)
NO_GET(fmi3GetInt8, fmi3Int8)
NO_GET(fmi3GetUInt8, fmi3UInt8)
NO_GET(fmi3GetInt16, fmi3Int16)
NO_GET(fmi3GetUInt16, fmi3UInt16)
NO_GET(fmi3GetUInt32, fmi3UInt32)
NO_GET(fmi3GetInt64, fmi3Int64)
NO_GET(fmi3GetUInt64, fmi3UInt64)
NO_GET(fmi3GetString, fmi3String)
NO_SET(fmi3SetFloat32, fmi3Float32)
NO_SET(fmi3SetInt8, fmi3Int8)
NO_SET(fmi3SetUInt8, fmi3UInt8)
NO_SET(fmi3SetInt16, fmi3Int16)
NO_SET(fmi3SetUInt16, fmi3UInt16)
NO_SET(fmi3SetInt32, fmi3Int32)
NO_SET(fmi3SetUInt32, fmi3UInt32)
NO_SET(fmi3SetInt64, fmi3Int64)
NO_SET(fmi3SetUInt64, fmi3UInt64)
NO_SET(fmi3SetBoolean, fmi3Boolean)
NO_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3GetBinary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3SetBinary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, "fmi3GetClock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, "fmi3SetClock", vr, nvr);
}

/* ---- Unsupported optional features (capability flags say so) ------------------------ */

static fmi3Status unsupported(fmi3Instance instance, const char *fn) {
    return fail((Instance *)instance, fn, "not supported by this FMU");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode");
}

#define NO_CLOCKS(NAME, ...)                                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,         \
                    __VA_ARGS__) {                                                           \
        return no_variables(instance, #NAME, vr, nvr);                                       \
    }

NO_CLOCKS(fmi3GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
          fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetShiftDecimal, fmi3Float64 shifts[])
NO_CLOCKS(fmi3GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetIntervalDecimal, const fmi3Float64 intervals[])
NO_CLOCKS(fmi3SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetShiftDecimal, const fmi3Float64 shifts[])
NO_CLOCKS(fmi3SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition");
}

/* ---- FMU state ---------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *inst = (Instance *)instance;
    Snapshot *snap;
    if (inst == NULL || FMUState == NULL) return fmi3Error;
    snap = (Snapshot *)*FMUState;
    if (snap == NULL) {
        snap = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (snap == NULL) return fail(inst, "fmi3GetFMUState", "out of memory");
        *FMUState = snap;
    }
    *snap = inst->core.s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL || FMUState == NULL) return fmi3Error;
    inst->core.s = *(const Snapshot *)FMUState;
    vco_invalidate_caches(&inst->core); /* the snapshot may hold other parameter values */
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    if (instance == NULL || FMUState == NULL) return fmi3Error;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    (void)instance;
    (void)FMUState;
    if (size == NULL) return fmi3Error;
    *size = sizeof(Snapshot) + sizeof(VCO_GUID);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL || FMUState == NULL || serializedState == NULL) return fmi3Error;
    if (size < sizeof(Snapshot) + sizeof(VCO_GUID))
        return fail(inst, "fmi3SerializeFMUState", "buffer too small");
    memcpy(serializedState, VCO_GUID, sizeof(VCO_GUID));
    memcpy(serializedState + sizeof(VCO_GUID), FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL || serializedState == NULL || FMUState == NULL) return fmi3Error;
    if (size != sizeof(Snapshot) + sizeof(VCO_GUID) ||
        memcmp(serializedState, VCO_GUID, sizeof(VCO_GUID)) != 0)
        return fail(inst, "fmi3DeserializeFMUState", "data is not a state of this FMU");
    if (*FMUState == NULL) {
        *FMUState = calloc(1, sizeof(Snapshot));
        if (*FMUState == NULL) return fail(inst, "fmi3DeserializeFMUState", "out of memory");
    }
    memcpy(*FMUState, serializedState + sizeof(VCO_GUID), sizeof(Snapshot));
    return fmi3OK;
}

/* ---- Directional derivatives -------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    Instance *inst = (Instance *)instance;
    double dx[AT_LEAST_1(VCO_NX)], du[AT_LEAST_1(VCO_NU)];
    double dxdot[AT_LEAST_1(VCO_NX)], dz[AT_LEAST_1(VCO_NZ)];
    const char *fn = "fmi3GetDirectionalDerivative";
    size_t i;
    if (inst == NULL) return fmi3Error;
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return fail(inst, fn, "seed/sensitivity sizes must equal the numbers of variables");
    memset(dx, 0, sizeof dx);
    memset(du, 0, sizeof du);
    for (i = 0; i < nKnowns; i++) {
        fmi3ValueReference v = knowns[i];
        if (v < OFF_DX)
            dx[v - OFF_X] += seed[i];
        else if (v >= OFF_U && v < OFF_Z)
            du[v - OFF_U] += seed[i];
        else
            return fail(inst, fn, "known value reference %u is not a state or an input", v);
    }
    if (vco_directional(&inst->core, dx, du, dxdot, dz)) return fail(inst, fn, "evaluation failed");
    for (i = 0; i < nUnknowns; i++) {
        fmi3ValueReference v = unknowns[i];
        if (v < OFF_DX)
            sensitivity[i] = dx[v - OFF_X];
        else if (v < OFF_U)
            sensitivity[i] = dxdot[v - OFF_DX];
        else if (v >= OFF_Z && v < OFF_P)
            sensitivity[i] = dz[v - OFF_Z];
        else
            return fail(inst, fn, "unknown value reference %u is not a derivative or an output", v);
    }
    return fmi3OK;
}

/* ---- Model Exchange ----------------------------------------------------------------- */

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return instance ? fmi3OK : fmi3Error;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (instance == NULL) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return instance ? fmi3OK : fmi3Error;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance == NULL || enterEventMode == NULL || terminateSimulation == NULL)
        return fmi3Error;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    inst->core.s.time = time;
    inst->core.s.dirty = VCO_STALE;
    return fmi3OK;
}

static fmi3Status check_nx(Instance *inst, const char *fn, size_t nx) {
    if (inst == NULL) return fmi3Error;
    if (nx != VCO_NX) return fail(inst, fn, "nContinuousStates=%u, expected %d", (unsigned)nx,
                                  VCO_NX);
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    Instance *inst = (Instance *)instance;
    if (check_nx(inst, "fmi3SetContinuousStates", nx) != fmi3OK) return fmi3Error;
    if (nx > 0) memcpy(inst->core.s.r + OFF_X, x, sizeof(double) * nx);
    inst->core.s.dirty = VCO_STALE;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nx) {
    Instance *inst = (Instance *)instance;
    if (check_nx(inst, "fmi3GetContinuousStateDerivatives", nx) != fmi3OK) return fmi3Error;
    if (vco_update(&inst->core))
        return fail(inst, "fmi3GetContinuousStateDerivatives", "evaluation failed");
    if (nx > 0) memcpy(derivatives, inst->core.s.r + OFF_DX, sizeof(double) * nx);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    if (instance == NULL) return fmi3Error;
    if (nEventIndicators != 0)
        return fail((Instance *)instance, "fmi3GetEventIndicators", "no event indicators");
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    Instance *inst = (Instance *)instance;
    if (check_nx(inst, "fmi3GetContinuousStates", nx) != fmi3OK) return fmi3Error;
    if (nx > 0) memcpy(x, inst->core.s.r + OFF_X, sizeof(double) * nx);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nx) {
    Instance *inst = (Instance *)instance;
    if (check_nx(inst, "fmi3GetNominalsOfContinuousStates", nx) != fmi3OK) return fmi3Error;
    if (nx > 0) memcpy(nominals, VCO_X_NOMINAL, sizeof(double) * nx);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (instance == NULL || nEventIndicators == NULL) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (instance == NULL || nContinuousStates == NULL) return fmi3Error;
    *nContinuousStates = VCO_NX;
    return fmi3OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return instance ? fmi3OK : fmi3Error; }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)orders;
    (void)values;
    (void)nValues;
    if (nvr == 0) return fmi3OK;
    (void)vr;
    return fail((Instance *)instance, "fmi3GetOutputDerivatives",
                "not supported (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)instance;
    double h = communicationStepSize, t0 = currentCommunicationPoint;
    int bad = 0;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst == NULL) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->core.s.time;
    if (inst->core.s.mode == MODE_ERROR)
        return fail(inst, "fmi3DoStep", "a previous step diverged; reset or free the instance");
    if (inst->core.s.mode != MODE_RUNNING)
        return fail(inst, "fmi3DoStep", "only allowed after fmi3ExitInitializationMode");
    if (!(h >= 0.0) || !isfinite(h))
        return fail(inst, "fmi3DoStep", "communication step size %g is negative or not finite", h);
    if (h == 0.0) return fmi3OK;
    switch (vco_do_step(&inst->core, t0, h, &bad)) {
    case 1:
        return fail(inst, "fmi3DoStep", "evaluation failed at t=%g", t0);
    case 2:
        return fail(inst, "fmi3DoStep", "state %d is not finite at t=%g (diverged)", bad, t0 + h);
    case 3:
        return fail(inst, "fmi3DoStep",
                    "the exact step map over h=%g is not finite or the model too stiff", h);
    default:
        break;
    }
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->core.s.time;
    return fmi3OK;
}
