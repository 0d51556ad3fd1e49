/*
 * dist_fmi2.c - FMI 2.0 Co-Simulation source that plays a disturbance record.
 *
 * The samples d_0 .. d_N are the rows of resources/disturbance.csv (a header line, then one
 * number per line, written with 17 significant digits and read back by strtod: exact).
 * Variable 0 = d (output, N). At the communication point t_k = k h the output is d_k (the
 * last row held beyond the record); doStep(h') with h' = m h advances k by m. That is the
 * master's zero-order hold of the disturbance at its sample points.
 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dist_config.h"
#include "fmi2Functions.h"

#define VR_D 0

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    double *samples;
    long n;
    long k;
} Instance;

static fmi2Status error(Instance *inst, const char *msg) {
    if (inst->cb.logger)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, fmi2Error, "logStatusError",
                        "%s", msg);
    return fmi2Error;
}

/* A local path from the resource location URI (file:///a/b, file:/a/b or a plain path),
 * %XX escapes decoded, with "/disturbance.csv" appended. */
static void resource_path(const char *location, char *out, size_t size) {
    const char *p = location ? location : "";
    if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        unsigned int byte;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &byte) == 1) {
            out[n++] = (char)byte;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    if (n > 0 && out[n - 1] == '/') n--;
    out[n] = 0;
    strncat(out, "/disturbance.csv", size - n - 1);
}

static int read_samples(Instance *inst, const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) return error(inst, "cannot open resources/disturbance.csv"), 1;
    char line[128];
    long cap = VCO_DIST_ROWS > 0 ? VCO_DIST_ROWS : 1;
    inst->samples = (double *)inst->cb.allocateMemory((size_t)cap, sizeof(double));
    if (!inst->samples) return fclose(f), error(inst, "out of memory"), 1;
    if (!fgets(line, sizeof line, f)) return fclose(f), error(inst, "empty disturbance.csv"), 1;
    while (inst->n < cap && fgets(line, sizeof line, f)) {
        char *end;
        double v = strtod(line, &end);
        if (end == line || !isfinite(v)) return fclose(f), error(inst, "bad row in disturbance.csv"), 1;
        inst->samples[inst->n++] = v;
    }
    fclose(f);
    if (inst->n != VCO_DIST_ROWS) return error(inst, "disturbance.csv: wrong number of rows"), 1;
    return 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    if (inst->samples) inst->cb.freeMemory(inst->samples);
    inst->cb.freeMemory(inst);
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)visible; (void)logging;
    if (!cb || !cb->allocateMemory) return NULL;
    Instance *inst = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *cb;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "disturbance");
    char path[4096];
    resource_path(location, path, sizeof path);
    if (type != fmi2CoSimulation) {
        error(inst, "this FMU supports Co-Simulation only");
    } else if (!guid || strcmp(guid, VCO_DIST_GUID) != 0) {
        error(inst, "GUID does not match the modelDescription.xml of this binary");
    } else if (read_samples(inst, path) == 0) {
        return inst;
    }
    fmi2FreeInstance(inst);
    return NULL;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_on, fmi2Real stop) {
    (void)tol_on; (void)tol; (void)stop_on; (void)stop;
    Instance *inst = (Instance *)c;
    inst->k = (long)floor(start / VCO_DIST_H + 0.5);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    ((Instance *)c)->k = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_D) return error(inst, "fmi2GetReal: unknown value reference");
        long k = inst->k < inst->n ? inst->k : inst->n - 1;
        v[i] = inst->samples[k < 0 ? 0 : k];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *inst = (Instance *)c;
    (void)t; (void)no_prior;
    double m = floor(h / VCO_DIST_H + 0.5);
    if (!(m >= 1.0) || fabs(h - m * VCO_DIST_H) > VCO_DIST_RTOL * h)
        return error(inst, "fmi2DoStep: step is not a whole multiple of the record's step");
    inst->k += (long)m;
    return fmi2OK;
}

#define UNSUPPORTED(what) return error((Instance *)c, what ": not supported by this FMU")
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) { (void)vr; (void)v; if (!n) return fmi2OK; UNSUPPORTED("fmi2SetReal"); }
#undef UNSUPPORTED
#include "fmi2_unsupported.h"
