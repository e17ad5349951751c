/* fmi3Functions.c: the FMI 3.0 Co-Simulation interface over the generic instance (instance.h).
 *
 * An fmi3Instance is an Fmu: the Instance plus what only FMI 3 knows (the logMessage callback
 * and its environment) and the FMU states handed out, which fmi3FreeInstance frees if the
 * environment has not. Every function checks its instance and the phase it is called in;
 * a refused call logs why and returns fmi3Error without changing the instance.
 * FMI 3 requires every function to be exported: those for Model Exchange, Scheduled
 * Execution, event mode, clocks and derivatives log "not supported" and return fmi3Error.
 * Without event mode, exiting initialisation enters Step Mode directly.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

typedef struct {
    Instance *inst;
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
} Fmu;

/* Phases a function may be called in, as bit masks. */
#define IN(phase) (1u << (phase))
#define ANY (IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEPPING) | IN(PHASE_TERMINATED) | IN(PHASE_FAILED))
#define ALIVE (ANY & ~IN(PHASE_FAILED))
#define SETTABLE (IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEPPING))

static fmi3Status to_fmi3(Status status)
{
    switch (status) {
    case STATUS_OK: return fmi3OK;
    case STATUS_WARNING: return fmi3Warning;
    case STATUS_DISCARD: return fmi3Discard;
    case STATUS_ERROR: return fmi3Error;
    default: return fmi3Fatal;
    }
}

/* LogFn of the instance. FMI 3 messages carry no instance name. */
static void log_adapter(void *env, const char *instance_name, Status status, const char *category, const char *message)
{
    const Fmu *fmu = env;
    (void)instance_name;
    if (fmu->log_message) fmu->log_message(fmu->env, to_fmi3(status), category, message);
}

/* Logs "fn: message" as an error and returns fmi3Error. */
static fmi3Status error(const Fmu *fmu, const char *fn, const char *fmt, ...)
{
    char message[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    instance_log(fmu->inst, STATUS_ERROR, "logStatusError", "%s: %s", fn, message);
    return fmi3Error;
}

/* The instance as an Fmu if it is one (not NULL) and fn may be called in its phase, else NULL. */
static Fmu *checked(fmi3Instance instance, const char *fn, unsigned phases)
{
    Fmu *fmu = instance;
    if (!fmu) return NULL;
    if (!(phases & IN(fmu->inst->state.phase))) {
        error(fmu, fn, "called in phase %s", instance_phase_name(fmu->inst->state.phase));
        return NULL;
    }
    return fmu;
}

static fmi3Status not_supported(fmi3Instance instance, const char *fn)
{
    return instance ? error(instance, fn, "not supported by this FMU") : fmi3Error;
}

/* Get/set of a type the model has none of: fine for no variables, an error for any. */
static fmi3Status no_variables(fmi3Instance instance, const char *fn, unsigned phases, const char *type, size_t nvr)
{
    Fmu *fmu = checked(instance, fn, phases);
    if (!fmu) return fmi3Error;
    return nvr == 0 ? fmi3OK : error(fmu, fn, "the model has no %s variables", type);
}

/* ---- bookkeeping of the FMU states handed out ---- */

/* The state, checked to be one of this instance's, or NULL after logging why not. */
static InstanceState *own_state(const Fmu *fmu, const char *fn, fmi3FMUState state)
{
    if (!state)
        error(fmu, fn, "FMUState is NULL");
    else if (!instance_owns_state(fmu->inst, state))
        error(fmu, fn, "FMUState %p was not created by this instance", state);
    else
        return state;
    return NULL;
}

/* Tracks a new state and hands it to the environment, or frees it if that fails. */
static fmi3Status hand_out(Fmu *fmu, const char *fn, InstanceState *s, fmi3FMUState *FMUState)
{
    if (!s) return error(fmu, fn, "could not create the FMU state");
    if (!instance_track_state(fmu->inst, s)) {
        instance_free_state(s);
        return error(fmu, fn, "out of memory");
    }
    *FMUState = s;
    return fmi3OK;
}

/* ---- inquiry, logging, creation and destruction ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* The instance has one logging switch: the categories are not filtered individually. */
fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    Fmu *fmu = checked(instance, __func__, ANY);
    (void)nCategories;
    (void)categories;
    if (!fmu) return fmi3Error;
    fmu->inst->logging_on = loggingOn;
    return fmi3OK;
}

/* Logs why instantiation is refused, through the environment's logMessage; returns NULL. */
static fmi3Instance refuse(fmi3LogMessageCallback log_message, fmi3InstanceEnvironment env, const char *fmt, ...)
{
    char message[512];
    va_list args;
    if (!log_message) return NULL;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    log_message(env, fmi3Error, "logStatusError", message);
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Fmu *fmu;
    (void)resourcePath; /* the FMU has no resources */
    (void)visible;
    (void)requiredIntermediateVariables; /* no intermediate updates: */
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate; /* never called */
    if (!instanceName) return refuse(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: instanceName is NULL");
    if (!instantiationToken || strcmp(instantiationToken, MODEL.instantiation_token) != 0)
        return refuse(logMessage, instanceEnvironment,
                      "fmi3InstantiateCoSimulation: instantiationToken %s does not match this FMU's %s",
                      instantiationToken ? instantiationToken : "(NULL)", MODEL.instantiation_token);
    fmu = calloc(1, sizeof *fmu);
    if (!fmu) return refuse(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: out of memory");
    fmu->log_message = logMessage;
    fmu->env = instanceEnvironment;
    fmu->inst = instance_new(instanceName, log_adapter, fmu, loggingOn);
    if (!fmu->inst) {
        free(fmu);
        return refuse(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: could not create the instance");
    }
    if (eventModeUsed)
        instance_log(fmu->inst, STATUS_OK, "logAll", "fmi3InstantiateCoSimulation: eventModeUsed ignored: the FMU has no events");
    if (earlyReturnAllowed)
        instance_log(fmu->inst, STATUS_OK, "logAll", "fmi3InstantiateCoSimulation: earlyReturnAllowed ignored: steps never return early");
    return fmu;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    return refuse(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: not supported by this FMU (Co-Simulation only)");
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    return refuse(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: not supported by this FMU (Co-Simulation only)");
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Fmu *fmu = instance;
    if (!fmu) return;
    instance_free(fmu->inst);
    free(fmu);
}

/* ---- initialisation, termination, reset ---- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Fmu *fmu = checked(instance, __func__, IN(PHASE_INSTANTIATED));
    Status status, entered;
    if (!fmu) return fmi3Error;
    if (toleranceDefined)
        instance_log(fmu->inst, STATUS_OK, "logAll",
                     "fmi3EnterInitializationMode: tolerance %g ignored; the solver's tolerances are its parameters", tolerance);
    status = instance_setup(fmu->inst, startTime, stopTimeDefined ? stopTime : 0.0);
    if (status >= STATUS_ERROR) return to_fmi3(status);
    entered = instance_enter_initialization(fmu->inst);
    return to_fmi3(entered > status ? entered : status);
}

/* Without event mode this leads straight to Step Mode. */
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Fmu *fmu = checked(instance, __func__, IN(PHASE_INITIALIZATION));
    return fmu ? to_fmi3(instance_exit_initialization(fmu->inst)) : fmi3Error;
}

/* The FMU is in Step Mode whenever it steps: entering it is a no-op there. */
fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return checked(instance, __func__, IN(PHASE_STEPPING)) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return not_supported(instance, __func__);
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Fmu *fmu = checked(instance, __func__, IN(PHASE_STEPPING));
    return fmu ? to_fmi3(instance_terminate(fmu->inst)) : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    return fmu ? to_fmi3(instance_reset(fmu->inst)) : fmi3Error;
}

/* ---- variable values: all of the model's variables are scalar Float64 ---- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    if (!fmu) return fmi3Error;
    if (nValues != nValueReferences)
        return error(fmu, __func__, "nValues %zu differs from nValueReferences %zu (the model has no arrays)", nValues,
                     nValueReferences);
    if (nValues > 0 && (!valueReferences || !values)) return error(fmu, __func__, "valueReferences or values is NULL");
    return to_fmi3(instance_get(fmu->inst, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    Fmu *fmu = checked(instance, __func__, SETTABLE);
    if (!fmu) return fmi3Error;
    if (nValues != nValueReferences)
        return error(fmu, __func__, "nValues %zu differs from nValueReferences %zu (the model has no arrays)", nValues,
                     nValueReferences);
    if (nValues > 0 && (!valueReferences || !values)) return error(fmu, __func__, "valueReferences or values is NULL");
    return to_fmi3(instance_set(fmu->inst, valueReferences, nValueReferences, values));
}

/* Getters and setters of the types the model has no variables of, one per type. */
#define NO_VARIABLES_GET(Type, T)                                                                                        \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                             T values[], size_t nValues)                                                                \
    {                                                                                                                   \
        (void)valueReferences;                                                                                          \
        (void)values;                                                                                                   \
        (void)nValues;                                                                                                  \
        return no_variables(instance, "fmi3Get" #Type, ANY, #Type, nValueReferences);                                   \
    }
#define NO_VARIABLES_SET(Type, T)                                                                                        \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                             const T values[], size_t nValues)                                                          \
    {                                                                                                                   \
        (void)valueReferences;                                                                                          \
        (void)values;                                                                                                   \
        (void)nValues;                                                                                                  \
        return no_variables(instance, "fmi3Set" #Type, SETTABLE, #Type, nValueReferences);                              \
    }
#define NO_VARIABLES(Type, T) NO_VARIABLES_GET(Type, T) NO_VARIABLES_SET(Type, T)

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(Int32, fmi3Int32)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, __func__, ANY, "Binary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, __func__, SETTABLE, "Binary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return no_variables(instance, __func__, ANY, "Clock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return no_variables(instance, __func__, SETTABLE, "Clock", nValueReferences);
}

/* ---- variable dependencies: the modelDescription's ModelStructure gives them ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return not_supported(instance, __func__);
}

/* ---- FMU state ---- */

/* A non-NULL *FMUState (one of this instance's) is overwritten in place. */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    if (!fmu) return fmi3Error;
    if (!FMUState) return error(fmu, __func__, "FMUState is NULL");
    if (*FMUState) {
        InstanceState *reuse = own_state(fmu, __func__, *FMUState);
        return reuse && instance_get_state(fmu->inst, reuse) ? fmi3OK : fmi3Error;
    }
    return hand_out(fmu, __func__, instance_get_state(fmu->inst, NULL), FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Fmu *fmu = checked(instance, __func__, ALIVE);
    InstanceState *s;
    if (!fmu) return fmi3Error;
    s = own_state(fmu, __func__, FMUState);
    return s ? to_fmi3(instance_set_state(fmu->inst, s)) : fmi3Error;
}

/* A NULL state is ignored, as the standard says. */
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    InstanceState *s;
    if (!fmu) return fmi3Error;
    if (!FMUState || !*FMUState) return fmi3OK;
    s = own_state(fmu, __func__, *FMUState);
    if (!s) return fmi3Error;
    instance_untrack_state(fmu->inst, s);
    instance_free_state(s);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    if (!fmu) return fmi3Error;
    if (!size) return error(fmu, __func__, "size is NULL");
    if (!own_state(fmu, __func__, FMUState)) return fmi3Error;
    *size = instance_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    Fmu *fmu = checked(instance, __func__, ANY);
    InstanceState *s;
    if (!fmu) return fmi3Error;
    s = own_state(fmu, __func__, FMUState);
    if (!s) return fmi3Error;
    if (!serializedState || size < instance_serialized_size())
        return error(fmu, __func__, "the buffer holds %zu bytes, the state needs %zu", serializedState ? size : 0,
                     instance_serialized_size());
    return to_fmi3(instance_serialize(s, (char *)serializedState, size));
}

/* Always creates a new state: a non-NULL *FMUState is not overwritten (it stays valid). */
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState)
{
    Fmu *fmu = checked(instance, __func__, ALIVE);
    if (!fmu) return fmi3Error;
    if (!FMUState) return error(fmu, __func__, "FMUState is NULL");
    if (!serializedState || size != instance_serialized_size())
        return error(fmu, __func__, "the serialized state has %zu bytes, expected %zu", serializedState ? size : 0,
                     instance_serialized_size());
    return hand_out(fmu, __func__, instance_deserialize((const char *)serializedState, size), FMUState);
}

/* ---- derivatives: providesDirectionalDerivative, providesAdjointDerivatives and
 * maxOutputDerivativeOrder say they are not provided ---- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return not_supported(instance, __func__);
}

/* ---- configuration mode: the model has no structural parameters ---- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return not_supported(instance, __func__);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return not_supported(instance, __func__);
}

/* ---- clocks and discrete states: the model has neither ---- */

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance, __func__);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return not_supported(instance, __func__);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return not_supported(instance, __func__);
}

/* ---- Model Exchange: not provided ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return not_supported(instance, __func__);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return not_supported(instance, __func__);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return not_supported(instance, __func__);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return not_supported(instance, __func__);
}

/* ---- Co-Simulation stepping: no events, no early return ---- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Fmu *fmu = checked(instance, __func__, IN(PHASE_STEPPING));
    Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!fmu) return fmi3Error;
    status = instance_do_step(fmu->inst, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = fmu->inst->state.time;
    return to_fmi3(status);
}

/* ---- Scheduled Execution: not provided ---- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return not_supported(instance, __func__);
}
