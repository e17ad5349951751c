/* FMI 3.0 Co-Simulation entry points of the test FMUs, on framework.h. */
#include <stdio.h>

#include "fmi3Functions.h"
#include "framework.h"

#define M ((Instance *)instance)

static void report(Instance *m, const char *message) {
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)m->callbacks;
    if (log) log(m->environment, fmi3Error, "error", message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resourcePath,
        fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
        fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[], size_t nRequired,
        fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
        fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *m = framework_new(name, resourcePath);
    m->report = report;
    m->environment = environment;
    m->callbacks = (const void *)log;
    if (model_instantiate(m) != OK) { framework_free(m); return NULL; }
    return m;
}

void fmi3FreeInstance(fmi3Instance instance) { if (instance) framework_free(M); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
        fmi3Float64 tolerance, fmi3Float64 start, fmi3Boolean stopDefined, fmi3Float64 stop) {
    M->time = start;
    return (fmi3Status)framework_initialize(M);
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance instance) { framework_check_alive(M); return fmi3OK; }

#define ACCESS(Name, type, type2) \
fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                         fmi3##Name values[], size_t nValues) { \
    return (fmi3Status)framework_access(M, vr, nvr, type, type2, type, values, 0); } \
fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                         const fmi3##Name values[], size_t nValues) { \
    return (fmi3Status)framework_access(M, vr, nvr, type, type2, type, (void *)values, 1); }
ACCESS(Float64, T_F64, T_F64)
ACCESS(Float32, T_F32, T_F32)
ACCESS(Int8, T_I8, T_I8)
ACCESS(UInt8, T_U8, T_U8)
ACCESS(Int16, T_I16, T_I16)
ACCESS(UInt16, T_U16, T_U16)
ACCESS(Int32, T_I32, T_I32)
ACCESS(UInt32, T_U32, T_U32)
ACCESS(Int64, T_I64, T_ENUM)
ACCESS(UInt64, T_U64, T_U64)
ACCESS(Boolean, T_BOOL, T_BOOL)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    return (fmi3Status)framework_strings(M, vr, nvr, T_STR, values, NULL, 0);
}
fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    return (fmi3Status)framework_strings(M, vr, nvr, T_STR, (const char **)values, NULL, 1);
}
fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary values[], size_t nValues) {
    return (fmi3Status)framework_strings(M, vr, nvr, T_BIN, (const char **)values, sizes, 0);
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary values[], size_t nValues) {
    return (fmi3Status)framework_strings(M, vr, nvr, T_BIN, (const char **)values, (size_t *)sizes, 1);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    if (M->terminated) return fmi3Error;
    if (model_step(M, t, h) == STEP_TERMINATE) {
        M->terminated = 1; /* the step is not taken: time stays t */
        *terminateSimulation = fmi3True;
    } else {
        M->time = t + h;
        M->steps++;
    }
    *lastSuccessfulTime = M->time;
    return fmi3OK;
}
