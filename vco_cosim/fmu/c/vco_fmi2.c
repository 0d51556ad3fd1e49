/*
 * vco_fmi2.c - FMI 2.0 Model Exchange + Co-Simulation wrapper of vco-cosim.
 *
 * The model, its variables and the CS step live in the core shared with the FMI 3
 * wrapper (vco_core.h: value references, input interpolation, RK4 or exact stepping).
 * Co-Simulation: fmi2SetRealInputDerivatives (order 1) sets the slope of an input over
 * the next step. Model Exchange: no event indicators, no discrete states; the integrator
 * of the importer calls fmi2GetDerivatives. fmi2GetDirectionalDerivative uses the CasADi
 * forward derivative of f and g with respect to states and inputs.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "vco_core.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Type type;
    int logging;
    VcoCore core;
} Instance;

static void log_msg(Instance *inst, fmi2Status status, const char *category, const char *fmt,
                    ...) {
    char buf[512];
    va_list ap;
    if (inst == NULL || inst->cb.logger == NULL) return;
    if (status == fmi2OK && !inst->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", buf);
}

static fmi2Status fail(Instance *inst, const char *fn, const char *fmt, ...) {
    char buf[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_msg(inst, fmi2Error, "logStatusError", "%s: %s", fn, buf);
    return fmi2Error;
}

/* ---- Common functions --------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (inst == NULL) return fmi2Error;
    inst->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

static void *alloc(const fmi2CallbackFunctions *cb, size_t n, size_t size) {
    if (cb->allocateMemory) return cb->allocateMemory(n ? n : 1, size);
    return calloc(n ? n : 1, size);
}

static void release(const fmi2CallbackFunctions *cb, void *p) {
    if (p == NULL) return;
    if (cb->freeMemory)
        cb->freeMemory(p);
    else
        free(p);
}

static void *core_alloc(void *env, size_t n, size_t size) {
    return alloc((const fmi2CallbackFunctions *)env, n, size);
}

static void core_release(void *env, void *p) { release((const fmi2CallbackFunctions *)env, p); }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (instanceName == NULL) instanceName = "";
    if (fmuGUID == NULL || strcmp(fmuGUID, VCO_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError",
                              "fmi2Instantiate: GUID %s does not match this binary (%s)",
                              fmuGUID ? fmuGUID : "(null)", VCO_GUID);
        return NULL;
    }
    inst = (Instance *)alloc(functions, 1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->cb = *functions;
    inst->type = fmuType;
    inst->logging = loggingOn ? 1 : 0;
    inst->name = (char *)alloc(functions, strlen(instanceName) + 1, 1);
    if (inst->name) strcpy(inst->name, instanceName);
    if (vco_core_alloc(&inst->core, core_alloc, (void *)functions) || !inst->name) {
        fmi2FreeInstance(inst);
        return NULL;
    }
    vco_set_defaults(&inst->core);
    log_msg(inst, fmi2OK, "logAll", "instantiated %s (%s)", VCO_MODEL_IDENTIFIER,
            fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFunctions cb;
    if (inst == NULL) return;
    cb = inst->cb;
    vco_core_free(&inst->core, core_release, &cb);
    release(&cb, inst->name);
    release(&cb, inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (inst == NULL) return fmi2Error;
    if (inst->core.s.mode != MODE_INSTANTIATED)
        return fail(inst, "fmi2SetupExperiment", "only allowed after fmi2Instantiate");
    inst->core.s.time = startTime;
    inst->core.s.dirty = VCO_STALE;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (inst->core.s.mode != MODE_INSTANTIATED)
        return fail(inst, "fmi2EnterInitializationMode", "only allowed after fmi2Instantiate");
    inst->core.s.mode = MODE_INITIALIZATION;
    vco_apply_state_starts(&inst->core);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (inst->core.s.mode != MODE_INITIALIZATION)
        return fail(inst, "fmi2ExitInitializationMode", "not in initialization mode");
    vco_apply_state_starts(&inst->core);
    vco_invalidate_caches(&inst->core); /* parameters are fixed from here on */
    if (vco_update(&inst->core)) return fail(inst, "fmi2ExitInitializationMode", "evaluation failed");
    inst->core.s.mode = MODE_RUNNING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    inst->core.s.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    vco_set_defaults(&inst->core);
    return fmi2OK;
}

/* ---- Getting and setting variables -------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (inst == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(inst, "fmi2GetReal", "null argument");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= VCO_NR) return fail(inst, "fmi2GetReal", "unknown value reference %u", vr[i]);
        if ((vr[i] >= OFF_DX && vr[i] < OFF_U) || vr[i] >= OFF_PC) {
            if (vco_update(&inst->core)) return fail(inst, "fmi2GetReal", "evaluation failed");
        } else if (vr[i] >= OFF_Z && vr[i] < OFF_P) {
            if (vco_update_z(&inst->core)) return fail(inst, "fmi2GetReal", "evaluation failed");
        }
        value[i] = inst->core.s.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    int before_init;
    if (inst == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(inst, "fmi2SetReal", "null argument");
    before_init = inst->core.s.mode == MODE_INSTANTIATED || inst->core.s.mode == MODE_INITIALIZATION;
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference v = vr[i];
        if (v < OFF_DX) {
            if (!before_init)
                return fail(inst, "fmi2SetReal",
                            "state (value reference %u) can only be set before "
                            "fmi2ExitInitializationMode (use fmi2SetContinuousStates)",
                            v);
            inst->core.s.x_set[v - OFF_X] = 1;
        } else if (v >= OFF_U && v < OFF_Z) {
            /* inputs: always settable */
        } else if (v >= OFF_P && v < OFF_PC) {
            if (!before_init)
                return fail(inst, "fmi2SetReal",
                            "parameter (value reference %u) is fixed after initialization", v);
            vco_invalidate_caches(&inst->core);
        } else {
            return fail(inst, "fmi2SetReal", "value reference %u is not settable", v);
        }
        inst->core.s.r[v] = value[i];
    }
    if (nvr > 0) inst->core.s.dirty = VCO_STALE;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (inst == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < VR_INT0 || vr[i] >= VR_INT0 + VCO_NI)
            return fail(inst, "fmi2GetInteger", "unknown value reference %u", vr[i]);
        value[i] = VCO_INT_VALUES[vr[i] - VR_INT0];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (inst == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < VR_BOOL0 || vr[i] >= VR_BOOL0 + VCO_NB)
            return fail(inst, "fmi2GetBoolean", "unknown value reference %u", vr[i]);
        value[i] = VCO_BOOL_VALUES[vr[i] - VR_BOOL0] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Instance *)c, "fmi2GetString", "no String variables (value reference %u)",
                vr ? vr[0] : 0u);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Instance *)c, "fmi2SetInteger", "Integer variables are constants (vr %u)",
                vr ? vr[0] : 0u);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Instance *)c, "fmi2SetBoolean", "Boolean variables are constants (vr %u)",
                vr ? vr[0] : 0u);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Instance *)c, "fmi2SetString", "no String variables (value reference %u)",
                vr ? vr[0] : 0u);
}

/* ---- FMU state ---------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    Snapshot *snap;
    if (inst == NULL || FMUstate == NULL) return fmi2Error;
    snap = (Snapshot *)*FMUstate;
    if (snap == NULL) {
        snap = (Snapshot *)alloc(&inst->cb, 1, sizeof(Snapshot));
        if (snap == NULL) return fail(inst, "fmi2GetFMUstate", "out of memory");
        *FMUstate = snap;
    }
    *snap = inst->core.s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || FMUstate == NULL) return fmi2Error;
    inst->core.s = *(const Snapshot *)FMUstate;
    vco_invalidate_caches(&inst->core); /* the snapshot may hold other parameter values */
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || FMUstate == NULL) return fmi2Error;
    release(&inst->cb, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)c;
    (void)FMUstate;
    if (size == NULL) return fmi2Error;
    *size = sizeof(Snapshot) + sizeof(VCO_GUID);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte data[],
                                 size_t size) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || FMUstate == NULL || data == NULL) return fmi2Error;
    if (size < sizeof(Snapshot) + sizeof(VCO_GUID))
        return fail(inst, "fmi2SerializeFMUstate", "buffer too small");
    memcpy(data, VCO_GUID, sizeof(VCO_GUID));
    memcpy(data + sizeof(VCO_GUID), FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || data == NULL || FMUstate == NULL) return fmi2Error;
    if (size != sizeof(Snapshot) + sizeof(VCO_GUID) ||
        memcmp(data, VCO_GUID, sizeof(VCO_GUID)) != 0)
        return fail(inst, "fmi2DeSerializeFMUstate", "data is not a state of this FMU");
    if (*FMUstate == NULL) {
        *FMUstate = alloc(&inst->cb, 1, sizeof(Snapshot));
        if (*FMUstate == NULL) return fail(inst, "fmi2DeSerializeFMUstate", "out of memory");
    }
    memcpy(*FMUstate, data + sizeof(VCO_GUID), sizeof(Snapshot));
    return fmi2OK;
}

/* ---- Directional derivatives -------------------------------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    Instance *inst = (Instance *)c;
    double dx[AT_LEAST_1(VCO_NX)], du[AT_LEAST_1(VCO_NU)];
    double dxdot[AT_LEAST_1(VCO_NX)], dz[AT_LEAST_1(VCO_NZ)];
    size_t i;
    if (inst == NULL) return fmi2Error;
    memset(dx, 0, sizeof dx);
    memset(du, 0, sizeof du);
    for (i = 0; i < nKnown; i++) {
        fmi2ValueReference v = vKnown_ref[i];
        if (v < OFF_DX)
            dx[v - OFF_X] += dvKnown[i];
        else if (v >= OFF_U && v < OFF_Z)
            du[v - OFF_U] += dvKnown[i];
        else
            return fail(inst, "fmi2GetDirectionalDerivative",
                        "known value reference %u is not a state or an input", v);
    }
    if (vco_directional(&inst->core, dx, du, dxdot, dz))
        return fail(inst, "fmi2GetDirectionalDerivative", "evaluation failed");
    for (i = 0; i < nUnknown; i++) {
        fmi2ValueReference v = vUnknown_ref[i];
        if (v < OFF_DX)
            dvUnknown[i] = dx[v - OFF_X];
        else if (v < OFF_U)
            dvUnknown[i] = dxdot[v - OFF_DX];
        else if (v >= OFF_Z && v < OFF_P)
            dvUnknown[i] = dz[v - OFF_Z];
        else
            return fail(inst, "fmi2GetDirectionalDerivative",
                        "unknown value reference %u is not a derivative or an output", v);
    }
    return fmi2OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (inst == NULL) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < OFF_U || vr[i] >= OFF_Z)
            return fail(inst, "fmi2SetRealInputDerivatives",
                        "value reference %u is not a Real input", vr[i]);
        if (order[i] != 1)
            return fail(inst, "fmi2SetRealInputDerivatives",
                        "order %d not supported (only 1: linear interpolation)", (int)order[i]);
        inst->core.s.udot[vr[i] - OFF_U] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail((Instance *)c, "fmi2GetRealOutputDerivatives",
                "not supported (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    double h = communicationStepSize, t0 = currentCommunicationPoint;
    int bad = 0;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst == NULL) return fmi2Error;
    if (inst->core.s.mode == MODE_ERROR)
        return fail(inst, "fmi2DoStep", "a previous step diverged; reset or free the instance");
    if (inst->core.s.mode != MODE_RUNNING)
        return fail(inst, "fmi2DoStep", "only allowed after fmi2ExitInitializationMode");
    if (!(h >= 0.0) || !isfinite(h))
        return fail(inst, "fmi2DoStep", "communication step size %g is negative or not finite", h);
    if (h == 0.0) return fmi2OK;
    switch (vco_do_step(&inst->core, t0, h, &bad)) {
    case 1:
        return fail(inst, "fmi2DoStep", "evaluation failed at t=%g", t0);
    case 2:
        return fail(inst, "fmi2DoStep", "state %d is not finite at t=%g (diverged)", bad, t0 + h);
    case 3:
        return fail(inst, "fmi2DoStep",
                    "the exact step map over h=%g is not finite or the model too stiff", h);
    default:
        break;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail((Instance *)c, "fmi2CancelStep", "doStep is synchronous; nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    if (c == NULL || value == NULL) return fmi2Error;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime)
        return fail(inst, "fmi2GetRealStatus", "status kind %d not supported", (int)s);
    *value = inst->core.s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetIntegerStatus", "not supported");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fail(inst, "fmi2GetBooleanStatus", "not supported");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetStringStatus", "not supported");
}

/* ---- Model Exchange ----------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return c ? fmi2OK : fmi2Error; }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    if (c == NULL || eventInfo == NULL) return fmi2Error;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return c ? fmi2OK : fmi2Error; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL || enterEventMode == NULL || terminateSimulation == NULL) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    inst->core.s.time = time;
    inst->core.s.dirty = VCO_STALE;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (nx != VCO_NX)
        return fail(inst, "fmi2SetContinuousStates", "nx=%u, expected %d", (unsigned)nx, VCO_NX);
    if (nx > 0) memcpy(inst->core.s.r + OFF_X, x, sizeof(double) * nx);
    inst->core.s.dirty = VCO_STALE;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (nx != VCO_NX)
        return fail(inst, "fmi2GetDerivatives", "nx=%u, expected %d", (unsigned)nx, VCO_NX);
    if (vco_update(&inst->core)) return fail(inst, "fmi2GetDerivatives", "evaluation failed");
    if (nx > 0) memcpy(derivatives, inst->core.s.r + OFF_DX, sizeof(double) * nx);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    Instance *inst = (Instance *)c;
    (void)eventIndicators;
    if (inst == NULL) return fmi2Error;
    if (ni != 0) return fail(inst, "fmi2GetEventIndicators", "the model has no event indicators");
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (nx != VCO_NX)
        return fail(inst, "fmi2GetContinuousStates", "nx=%u, expected %d", (unsigned)nx, VCO_NX);
    if (nx > 0) memcpy(x, inst->core.s.r + OFF_X, sizeof(double) * nx);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return fmi2Error;
    if (nx != VCO_NX)
        return fail(inst, "fmi2GetNominalsOfContinuousStates", "nx=%u, expected %d",
                    (unsigned)nx, VCO_NX);
    if (nx > 0) memcpy(x_nominal, VCO_X_NOMINAL, sizeof(double) * nx);
    return fmi2OK;
}
