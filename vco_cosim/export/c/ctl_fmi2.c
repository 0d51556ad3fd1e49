/*
 * ctl_fmi2.c - FMI 2.0 Co-Simulation wrapper of a vco-cosim controller (vco_ctl.h).
 *
 * Variables (value references): 0 = acceleration (input, m/s2), 1 = u (output, N).
 * The controller is sampled at VCO_CTL_TS (set by the exporter, -D or ctl_config.h):
 *   fmi2GetReal(u)  -> u_k = vco_ctl_output(state_k, y_k), y_k the acceleration last set;
 *   fmi2DoStep(h)   -> h = k * Ts (relative tolerance VCO_CTL_RTOL) advances k samples,
 *                      the input held over the step; any other h is fmi2Error (logged).
 * The law's parameters are the exporter's vco_ctl_params[] (vco_ctl_params.c).
 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctl_config.h"
#include "fmi2Functions.h"
#include "vco_ctl.h"

extern const double vco_ctl_params[];
extern const long vco_ctl_n_params;

#define VR_Y 0
#define VR_U 1

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    vco_ctl ctl;
    double y;
    double time;
    int terminated;
} Instance;

static void log_msg(Instance *inst, fmi2Status status, const char *category, const char *msg) {
    if (inst->cb.logger)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", msg);
}

static fmi2Status error(Instance *inst, const char *msg) {
    log_msg(inst, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

/* The number of samples in h, or -1 if h is not a whole multiple of Ts. */
static long samples_in(double h) {
    double k = floor(h / VCO_CTL_TS + 0.5);
    if (!(k >= 1.0) || k > 1e15 || fabs(h - k * VCO_CTL_TS) > VCO_CTL_RTOL * h) return -1;
    return (long)k;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)location; (void)visible; (void)logging;
    if (!cb || !cb->allocateMemory) return NULL;
    Instance *inst = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *cb;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "controller");
    if (type != fmi2CoSimulation) {
        error(inst, "this FMU supports Co-Simulation only");
    } else if (!guid || strcmp(guid, VCO_CTL_GUID) != 0) {
        error(inst, "GUID does not match the modelDescription.xml of this binary");
    } else if (vco_ctl_init(&inst->ctl, vco_ctl_params, vco_ctl_n_params) != 0) {
        error(inst, "the controller parameters are invalid (vco_ctl_init failed)");
    } else {
        return inst;
    }
    cb->freeMemory(inst);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst) inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_on, fmi2Real stop) {
    (void)tol_on; (void)tol; (void)stop_on; (void)stop;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Instance *)c)->terminated = 1;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    vco_ctl_reset(&inst->ctl);
    inst->y = 0.0;
    inst->time = 0.0;
    inst->terminated = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_Y) v[i] = inst->y;
        else if (vr[i] == VR_U) v[i] = (double)vco_ctl_output(&inst->ctl, (vco_real)inst->y);
        else return error(inst, "fmi2GetReal: unknown value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_Y) return error(inst, "fmi2SetReal: only acceleration (0) is an input");
        if (!isfinite(v[i])) return error(inst, "fmi2SetReal: acceleration is not finite");
        inst->y = v[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *inst = (Instance *)c;
    (void)no_prior;
    long k = samples_in(h);
    if (k < 0) {
        char msg[200];
        snprintf(msg, sizeof msg, "fmi2DoStep: step %.17g s is not a whole multiple of the "
                 "controller's sample time %.17g s", h, (double)VCO_CTL_TS);
        return error(inst, msg);
    }
    for (long j = 0; j < k; j++) vco_ctl_advance(&inst->ctl, (vco_real)inst->y);
    inst->time = t + h;
    return fmi2OK;
}

/* --- not supported (no Integer/Boolean/String variables, no state, no derivatives) --- */

#include "fmi2_unsupported.h"
