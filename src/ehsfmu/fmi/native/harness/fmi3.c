/* FMI 3.0 co-simulation interface of a native FMU: the FMI calls translated into instance.c.
 *
 * The FMI 3.0 twin of fmi2.c, with the same structure and messages. Knows no model: the
 * model is the ModelDescriptor `ehsfmu_model` linked with it. Every call checks its
 * instance pointer and the life-cycle state it is allowed in, and returns fmi3Error with
 * a message naming what was wrong. Memory is allocated at fmi3InstantiateCoSimulation
 * and for FMU states only, never in fmi3DoStep.
 *
 * What FMI 3.0 adds to the FMI 2.0 side:
 * - the independent variable "time" (FMI 3.0 requires exactly one): its value reference
 *   is the number of model variables (one past the last), it can be got with
 *   fmi3GetFloat64 and never set;
 * - every getter and setter takes nValues, which must equal nValueReferences (all
 *   variables are scalars);
 * - fmi3Boolean is bool: Boolean values pass through a small fixed buffer as ints;
 * - the logger takes no instance name and no format arguments: the core's messages
 *   (escaped for printf-style FMI 2.0 loggers) are unescaped before they are passed on;
 * - fmi3DoStep reports eventHandlingNeeded and earlyReturn (always false), terminateSimulation
 *   (true after a discarded step: the FMU cannot take that step from its state) and
 *   lastSuccessfulTime (the step's start after a discarded step);
 * - every other function of the standard exists (importers such as fmpy resolve them
 *   all) and returns fmi3Error with a "not supported" message.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

/* The importer's logger and environment, kept with the instance. */
typedef struct {
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment environment;
} Host;

typedef struct {
    Instance *core;
    Host host;
} Component;

/* The core writes a literal % as %% (FMI 2.0 loggers may read a message as a format);
 * an FMI 3.0 message is plain text, so the escaping is undone here. */
static void log_to_host(void *environment, const char *instance_name, Status status, const char *category,
                        const char *message)
{
    (void)instance_name;
    const Host *host = environment;
    if (host->logger == NULL) return;
    char text[4 * FAILURE_SIZE];
    size_t j = 0;
    for (size_t i = 0; message[i] != '\0' && j + 1 < sizeof text; i++) {
        if (message[i] == '%' && message[i + 1] == '%') i++;
        text[j++] = message[i];
    }
    text[j] = '\0';
    host->logger(host->environment, (fmi3Status)status, category, text);
}

static Instance *core_of(fmi3Instance c)
{
    return c == NULL ? NULL : ((Component *)c)->core;
}

/* Refuses a call in a phase where FMI 3.0 does not allow it. */
static int allowed(Instance *instance, const char *function, int phases)
{
    if (instance == NULL) return 0;
    if (phases & (1 << instance->progress.phase)) return 1;
    static const char *const NAMES[] = {"instantiated", "initialization mode", "stepping", "terminated"};
    instance_log(instance, STATUS_ERROR, "%s is not allowed when the FMU is %s", function,
                 NAMES[instance->progress.phase]);
    return 0;
}

/* Refuses arrays: every variable is a scalar, so there is one value per value reference. */
static int scalars(Instance *instance, const char *function, size_t nValueReferences, size_t nValues)
{
    if (nValues == nValueReferences) return 1;
    instance_log(instance, STATUS_ERROR,
                 "%s: %lu values for %lu value references (every variable of this FMU is a scalar)", function,
                 (unsigned long)nValues, (unsigned long)nValueReferences);
    return 0;
}

#define IN_INSTANTIATED (1 << PHASE_INSTANTIATED)
#define IN_INITIALIZATION (1 << PHASE_INITIALIZATION)
#define IN_STEPPING (1 << PHASE_STEPPING)
#define IN_TERMINATED (1 << PHASE_TERMINATED)
#define ANY_PHASE (IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING | IN_TERMINATED)
#define SETTABLE (IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING)

/* The value reference of the independent variable "time": one past the model's variables. */
static fmi3ValueReference time_reference(const Instance *instance)
{
    return (fmi3ValueReference)instance->model->n_variables;
}

static Status worse(Status a, Status b)
{
    return a > b ? a : b;
}

/* Logs before there is an instance (instantiation refused). */
static void host_log(fmi3LogMessageCallback logger, fmi3InstanceEnvironment environment, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static void host_log(fmi3LogMessageCallback logger, fmi3InstanceEnvironment environment, const char *format, ...)
{
    if (logger == NULL) return;
    char text[2 * FAILURE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    logger(environment, fmi3Error, "logStatusError", text);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* doStep never returns early, so it may be allowed or not */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate = false: never called */
    /* FMI 3.0: instanceName must be a non-empty string (at least one character that is not white space) */
    if (!instance_name_valid(instanceName)) {
        host_log(logMessage, instanceEnvironment,
                 "fmi3InstantiateCoSimulation: instanceName = %s is invalid: allowed a non-empty, non-blank string",
                 instanceName == NULL ? "NULL" : "\"\" (blank)");
        return NULL;
    }
    const char *name = instanceName;
    if (instantiationToken == NULL || strcmp(instantiationToken, ehsfmu_model.guid) != 0) {
        host_log(logMessage, instanceEnvironment,
                 "fmi3InstantiateCoSimulation: the instantiation token is not this FMU's (%s)", ehsfmu_model.guid);
        return NULL;
    }
    if (eventModeUsed) {
        host_log(logMessage, instanceEnvironment,
                 "fmi3InstantiateCoSimulation: eventModeUsed = true, but %s has no event mode (hasEventMode = false)",
                 ehsfmu_model.identifier);
        return NULL;
    }
    Component *component = calloc(1, sizeof *component);
    if (component == NULL) return NULL;
    component->host.logger = logMessage;
    component->host.environment = instanceEnvironment;
    component->core = instance_new(&ehsfmu_model, name, log_to_host, &component->host, loggingOn);
    if (component->core == NULL) {
        free(component);
        host_log(logMessage, instanceEnvironment, "out of memory");
        return NULL;
    }
    return component;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    host_log(logMessage, instanceEnvironment, "%s supports co-simulation only", ehsfmu_model.identifier);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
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
    host_log(logMessage, instanceEnvironment, "%s supports co-simulation only", ehsfmu_model.identifier);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance == NULL) return;
    instance_free(core_of(instance));
    free(instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    /* categories name statuses; warnings and worse are always logged, so only logAll matters */
    int debug = loggingOn;
    if (loggingOn && nCategories > 0 && categories != NULL) {
        debug = 0;
        for (size_t i = 0; i < nCategories; i++)
            if (categories[i] != NULL && strcmp(categories[i], "logAll") == 0) debug = 1;
    }
    instance->debug_logging = debug;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3EnterInitializationMode", IN_INSTANTIATED)) return fmi3Error;
    const Status status = instance_setup(instance, startTime, stopTimeDefined, stopTime);
    if (status > STATUS_WARNING) return (fmi3Status)status;
    return (fmi3Status)worse(status, instance_enter_initialization(instance));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3ExitInitializationMode", IN_INITIALIZATION)) return fmi3Error;
    return (fmi3Status)instance_exit_initialization(instance);
}

/* Without event mode the FMU is in step mode as soon as initialization ends. */
fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3EnterStepMode", IN_STEPPING)) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    Instance *instance = core_of(c);
    /* from step mode (after initialization), once */
    if (!allowed(instance, "fmi3Terminate", IN_STEPPING)) return fmi3Error;
    return (fmi3Status)instance_terminate(instance);
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    instance_reset(instance);
    return fmi3OK;
}

/* ---- Float64, Int32 and Boolean: the types of the FMUs' variables ---- */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3GetFloat64", ANY_PHASE)) return fmi3Error;
    if (!scalars(instance, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    /* runs of model variables go to the core; "time" is the FMU's time */
    const fmi3ValueReference time = time_reference(instance);
    size_t start = 0;
    for (size_t i = 0; i <= nValueReferences; i++) {
        if (i < nValueReferences && valueReferences[i] != time) continue;
        if (i > start) {
            const Status status = instance_get_real(instance, valueReferences + start, i - start, values + start);
            if (status != STATUS_OK) return (fmi3Status)status;
        }
        if (i < nValueReferences) values[i] = instance->progress.time;
        start = i + 1;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3SetFloat64", SETTABLE)) return fmi3Error;
    if (!scalars(instance, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    const fmi3ValueReference time = time_reference(instance);
    Status status = STATUS_OK;
    size_t start = 0;
    for (size_t i = 0; i <= nValueReferences; i++) {
        if (i < nValueReferences && valueReferences[i] != time) continue;
        if (i > start) status = worse(status, instance_set_real(instance, valueReferences + start, i - start,
                                                                 values + start));
        if (i < nValueReferences) {
            instance_log(instance, STATUS_ERROR,
                         "variable time (value reference %u) is the independent variable: it cannot be set",
                         (unsigned)time);
            status = STATUS_ERROR;
        }
        start = i + 1;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3GetInt32", ANY_PHASE)) return fmi3Error;
    if (!scalars(instance, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_get_int(instance, TYPE_INTEGER, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3SetInt32", SETTABLE)) return fmi3Error;
    if (!scalars(instance, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_set_int(instance, TYPE_INTEGER, valueReferences, nValueReferences, values);
}

/* Booleans pass to and from the core's ints through this many at a time. */
#define BOOLEAN_CHUNK 32

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3GetBoolean", ANY_PHASE)) return fmi3Error;
    if (!scalars(instance, "fmi3GetBoolean", nValueReferences, nValues)) return fmi3Error;
    int buffer[BOOLEAN_CHUNK];
    for (size_t start = 0; start < nValueReferences; start += BOOLEAN_CHUNK) {
        const size_t n = nValueReferences - start < BOOLEAN_CHUNK ? nValueReferences - start : BOOLEAN_CHUNK;
        const Status status = instance_get_int(instance, TYPE_BOOLEAN, valueReferences + start, n, buffer);
        if (status != STATUS_OK) return (fmi3Status)status;
        for (size_t i = 0; i < n; i++) values[start + i] = buffer[i] != 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi3SetBoolean", SETTABLE)) return fmi3Error;
    if (!scalars(instance, "fmi3SetBoolean", nValueReferences, nValues)) return fmi3Error;
    int buffer[BOOLEAN_CHUNK];
    Status status = STATUS_OK;
    for (size_t start = 0; start < nValueReferences; start += BOOLEAN_CHUNK) {
        const size_t n = nValueReferences - start < BOOLEAN_CHUNK ? nValueReferences - start : BOOLEAN_CHUNK;
        for (size_t i = 0; i < n; i++) buffer[i] = values[start + i] ? 1 : 0;
        status = worse(status, instance_set_int(instance, TYPE_BOOLEAN, valueReferences + start, n, buffer));
    }
    return (fmi3Status)status;
}

/* ---- the types no variable of these FMUs has ---- */

static fmi3Status no_variable(fmi3Instance c, const char *type, const fmi3ValueReference valueReferences[],
                              size_t nValueReferences)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    instance_log(instance, STATUS_ERROR, "no %s variable has value reference %u", type,
                 (unsigned)valueReferences[0]);
    return fmi3Error;
}

#define NO_VARIABLE_ACCESS(function, type, ctype, qualifier)                                                \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        qualifier ctype values[], size_t nValues)                                           \
    {                                                                                                       \
        (void)values;                                                                                       \
        (void)nValues;                                                                                      \
        return no_variable(c, type, valueReferences, nValueReferences);                                     \
    }

NO_VARIABLE_ACCESS(fmi3GetFloat32, "Float32", fmi3Float32, )
NO_VARIABLE_ACCESS(fmi3GetInt8, "Int8", fmi3Int8, )
NO_VARIABLE_ACCESS(fmi3GetUInt8, "UInt8", fmi3UInt8, )
NO_VARIABLE_ACCESS(fmi3GetInt16, "Int16", fmi3Int16, )
NO_VARIABLE_ACCESS(fmi3GetUInt16, "UInt16", fmi3UInt16, )
NO_VARIABLE_ACCESS(fmi3GetUInt32, "UInt32", fmi3UInt32, )
NO_VARIABLE_ACCESS(fmi3GetInt64, "Int64", fmi3Int64, )
NO_VARIABLE_ACCESS(fmi3GetUInt64, "UInt64", fmi3UInt64, )
NO_VARIABLE_ACCESS(fmi3GetString, "String", fmi3String, )
NO_VARIABLE_ACCESS(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_VARIABLE_ACCESS(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_VARIABLE_ACCESS(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_VARIABLE_ACCESS(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_VARIABLE_ACCESS(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_VARIABLE_ACCESS(fmi3SetUInt32, "UInt32", fmi3UInt32, const)
NO_VARIABLE_ACCESS(fmi3SetInt64, "Int64", fmi3Int64, const)
NO_VARIABLE_ACCESS(fmi3SetUInt64, "UInt64", fmi3UInt64, const)
NO_VARIABLE_ACCESS(fmi3SetString, "String", fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variable(c, "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variable(c, "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)values;
    return no_variable(c, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)values;
    return no_variable(c, "Clock", valueReferences, nValueReferences);
}

/* ---- FMU states (instance.c) ---- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUState == NULL) return fmi3Error;
    return (fmi3Status)instance_get_state(instance, FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    return (fmi3Status)instance_set_state(instance, FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUState == NULL) return fmi3Error;
    return (fmi3Status)instance_free_state(instance, FMUState, "fmi3FreeFMUState");
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    Instance *instance = core_of(c);
    if (instance == NULL || size == NULL) return fmi3Error;
    *size = instance_serialized_size(instance);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    return (fmi3Status)instance_serialize(instance, FMUState, serializedState, size, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUState == NULL) return fmi3Error;
    return (fmi3Status)instance_deserialize(instance, serializedState, size, FMUState);
}

/* ---- stepping ---- */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = false;
    if (terminateSimulation != NULL) *terminateSimulation = false;
    if (earlyReturn != NULL) *earlyReturn = false;
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi3Error;
    const Status status = instance_do_step(instance, currentCommunicationPoint, communicationStepSize);
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = instance->progress.last_successful_time;
    /* after a discarded step: the step cannot be taken from this state, the FMU asks to end */
    if (terminateSimulation != NULL) *terminateSimulation = instance->terminate_requested ? true : false;
    return (fmi3Status)status;
}

/* ---- not supported (the model description declares so) ---- */

static fmi3Status unsupported(fmi3Instance c, const char *function)
{
    Instance *instance = core_of(c);
    if (instance != NULL) instance_log(instance, STATUS_ERROR, "%s is not supported by this FMU", function);
    return fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterEventMode (hasEventMode = false)");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies");
}

#define UNUSED_DERIVATIVE_ARGUMENTS \
    (void)unknowns;                 \
    (void)nUnknowns;                \
    (void)knowns;                   \
    (void)nKnowns;                  \
    (void)seed;                     \
    (void)nSeed;                    \
    (void)sensitivity;              \
    (void)nSensitivity

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    UNUSED_DERIVATIVE_ARGUMENTS;
    return unsupported(c, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    UNUSED_DERIVATIVE_ARGUMENTS;
    return unsupported(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterConfigurationMode (the FMUs have no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3ExitConfigurationMode (the FMUs have no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal (the FMUs have no clocks)");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction (the FMUs have no clocks)");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal (the FMUs have no clocks)");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction (the FMUs have no clocks)");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal (the FMUs have no clocks)");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction (the FMUs have no clocks)");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal (the FMUs have no clocks)");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction (the FMUs have no clocks)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return unsupported(c, "fmi3EvaluateDiscreteStates (hasEventMode = false)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return unsupported(c, "fmi3UpdateDiscreteStates (hasEventMode = false)");
}

/* Model Exchange: never instantiated (fmi3InstantiateModelExchange returns NULL). */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterContinuousTimeMode (co-simulation only)");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(c, "fmi3CompletedIntegratorStep (co-simulation only)");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return unsupported(c, "fmi3SetTime (co-simulation only)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(c, "fmi3SetContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    return unsupported(c, "fmi3GetContinuousStateDerivatives (co-simulation only)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    return unsupported(c, "fmi3GetEventIndicators (co-simulation only)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(c, "fmi3GetContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    return unsupported(c, "fmi3GetNominalsOfContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(c, "fmi3GetNumberOfEventIndicators (co-simulation only)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(c, "fmi3GetNumberOfContinuousStates (co-simulation only)");
}

/* Co-simulation functions the FMUs do not offer. */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder = 0)");
}

/* Scheduled Execution: never instantiated. */

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition (co-simulation only)");
}
