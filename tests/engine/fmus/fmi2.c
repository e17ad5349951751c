/* FMI 2.0 Co-Simulation entry points of the test FMUs, on framework.h. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "framework.h"

#define M ((Instance *)c)

static void report(Instance *m, const char *message) {
    const fmi2CallbackFunctions *f = m->callbacks;
    f->logger(f->componentEnvironment, m->name, fmi2Error, "error", "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    if (type != fmi2CoSimulation) return NULL;
    char folder[2048] = "";
    if (location) { /* file:///path or file:/path */
        const char *path = strncmp(location, "file://", 7) == 0 ? location + 7
                         : strncmp(location, "file:", 5) == 0 ? location + 5 : location;
        snprintf(folder, sizeof folder, "%s%s", path, path[0] && path[strlen(path) - 1] == '/' ? "" : "/");
    }
    Instance *m = framework_new(name, folder);
    m->report = report;
    m->callbacks = functions;
    if (model_instantiate(m) != OK) { framework_free(m); return NULL; }
    return m;
}

void fmi2FreeInstance(fmi2Component c) { if (c) framework_free(M); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    M->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return (fmi2Status)framework_initialize(M); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { framework_check_alive(M); return fmi2OK; }

#define ACCESS(Name, ctype, type, type2, c_type, set, constness) \
fmi2Status fmi2##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, constness ctype value[]) { \
    return (fmi2Status)framework_access(M, vr, nvr, type, type2, c_type, (void *)value, set); }
ACCESS(GetReal, fmi2Real, T_F64, T_F64, T_F64, 0, )
ACCESS(SetReal, fmi2Real, T_F64, T_F64, T_F64, 1, const)
ACCESS(GetInteger, fmi2Integer, T_I32, T_ENUM, T_I32, 0, )
ACCESS(SetInteger, fmi2Integer, T_I32, T_ENUM, T_I32, 1, const)
ACCESS(GetBoolean, fmi2Boolean, T_BOOL, T_BOOL, T_I32, 0, )
ACCESS(SetBoolean, fmi2Boolean, T_BOOL, T_BOOL, T_I32, 1, const)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return (fmi2Status)framework_strings(M, vr, nvr, T_STR, value, NULL, 0);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return (fmi2Status)framework_strings(M, vr, nvr, T_STR, (const char **)value, NULL, 1);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    if (M->terminated) return fmi2Error;
    if (model_step(M, t, h) == STEP_TERMINATE) {
        M->terminated = 1; /* the step is not taken: time stays t */
        return fmi2Discard;
    }
    M->time = t + h;
    M->steps++;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return fmi2Discard;
    *value = M->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = M->time;
    return fmi2OK;
}
