/* FMI 2.0 co-simulation interface of a native FMU: the FMI calls translated into instance.c.
 *
 * Knows no model: the model is the ModelDescriptor `ehsfmu_model` linked with it. Every
 * call checks its instance pointer and the life-cycle state it is allowed in, and
 * returns fmi2Error with a message naming what was wrong. Memory is allocated at
 * fmi2Instantiate and for FMU states only, never in fmi2DoStep.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

/* The importer's logger and environment, kept with the instance. */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
} Host;

typedef struct {
    Instance *core;
    Host host;
} Component;

static void log_to_host(void *environment, const char *instance_name, Status status, const char *category,
                        const char *message)
{
    const Host *host = environment;
    if (host->logger != NULL) host->logger(host->environment, instance_name, (fmi2Status)status, category, message);
}

static Instance *core_of(fmi2Component c)
{
    return c == NULL ? NULL : ((Component *)c)->core;
}

/* Refuses a call in a phase where FMI 2.0 does not allow it. */
static int allowed(Instance *instance, const char *function, int phases)
{
    if (instance == NULL) return 0;
    if (phases & (1 << instance->progress.phase)) return 1;
    static const char *const NAMES[] = {"instantiated", "initialization mode", "stepping", "terminated"};
    instance_log(instance, STATUS_ERROR, "%s is not allowed when the FMU is %s", function,
                 NAMES[instance->progress.phase]);
    return 0;
}

#define IN_INSTANTIATED (1 << PHASE_INSTANTIATED)
#define IN_INITIALIZATION (1 << PHASE_INITIALIZATION)
#define IN_STEPPING (1 << PHASE_STEPPING)
#define IN_TERMINATED (1 << PHASE_TERMINATED)
#define ANY_PHASE (IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING | IN_TERMINATED)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    const fmi2CallbackLogger logger = functions != NULL ? functions->logger : NULL;
    void *environment = functions != NULL ? functions->componentEnvironment : NULL;
    const char *name = instanceName != NULL ? instanceName : "";
    /* FMI 2.0 (fmi2Instantiate): instanceName is a non-empty string that names the instance in
     * messages; a NULL or blank name is refused, as the standard leaves its meaning undefined */
    if (!instance_name_valid(instanceName)) {
        if (logger != NULL)
            logger(environment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: instanceName = %s is invalid: allowed a non-empty, non-blank string",
                   instanceName == NULL ? "NULL" : "\"\" (blank)");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, ehsfmu_model.guid) != 0) {
        if (logger != NULL)
            logger(environment, name, fmi2Error, "logStatusError",
                   fmuType != fmi2CoSimulation ? "%s supports co-simulation only"
                                               : "fmi2Instantiate: the GUID is not this FMU's (%s)",
                   fmuType != fmi2CoSimulation ? ehsfmu_model.identifier : ehsfmu_model.guid);
        return NULL;
    }
    Component *component = calloc(1, sizeof *component);
    if (component == NULL) return NULL;
    component->host.logger = logger;
    component->host.environment = environment;
    component->core = instance_new(&ehsfmu_model, name, log_to_host, &component->host, loggingOn);
    if (component->core == NULL) {
        free(component);
        if (logger != NULL) logger(environment, name, fmi2Error, "logStatusError", "out of memory");
        return NULL;
    }
    return component;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL) return;
    instance_free(core_of(c));
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    /* categories name statuses; warnings and worse are always logged, so only logAll matters */
    int debug = loggingOn;
    if (loggingOn && nCategories > 0 && categories != NULL) {
        debug = 0;
        for (size_t i = 0; i < nCategories; i++)
            if (categories[i] != NULL && strcmp(categories[i], "logAll") == 0) debug = 1;
    }
    instance->debug_logging = debug;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2SetupExperiment", IN_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)instance_setup(instance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2EnterInitializationMode", IN_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)instance_enter_initialization(instance);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2ExitInitializationMode", IN_INITIALIZATION)) return fmi2Error;
    return (fmi2Status)instance_exit_initialization(instance);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *instance = core_of(c);
    /* FMI 2.0: from stepComplete or stepFailed (after initialization), once */
    if (!allowed(instance, "fmi2Terminate", IN_STEPPING)) return fmi2Error;
    return (fmi2Status)instance_terminate(instance);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    instance_reset(instance);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2GetReal", ANY_PHASE)) return fmi2Error;
    return (fmi2Status)instance_get_real(instance, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2GetInteger", ANY_PHASE)) return fmi2Error;
    return (fmi2Status)instance_get_int(instance, TYPE_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2GetBoolean", ANY_PHASE)) return fmi2Error;
    return (fmi2Status)instance_get_int(instance, TYPE_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    instance_log(instance, STATUS_ERROR, "no String variable has value reference %u", (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2SetReal", IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING)) return fmi2Error;
    return (fmi2Status)instance_set_real(instance, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2SetInteger", IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING)) return fmi2Error;
    return (fmi2Status)instance_set_int(instance, TYPE_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *instance = core_of(c);
    if (!allowed(instance, "fmi2SetBoolean", IN_INSTANTIATED | IN_INITIALIZATION | IN_STEPPING)) return fmi2Error;
    return (fmi2Status)instance_set_int(instance, TYPE_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return fmi2GetString(c, vr, nvr, NULL);
}

/* ---- FMU states (instance.c) ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUstate == NULL) return fmi2Error;
    return (fmi2Status)instance_get_state(instance, FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    return (fmi2Status)instance_set_state(instance, FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUstate == NULL) return fmi2Error;
    return (fmi2Status)instance_free_state(instance, FMUstate, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    Instance *instance = core_of(c);
    if (instance == NULL || size == NULL) return fmi2Error;
    *size = instance_serialized_size(instance);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    return (fmi2Status)instance_serialize(instance, FMUstate, (unsigned char *)serializedState, size,
                                          "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *instance = core_of(c);
    if (instance == NULL || FMUstate == NULL) return fmi2Error;
    return (fmi2Status)instance_deserialize(instance, (const unsigned char *)serializedState, size, FMUstate);
}

/* ---- not supported (the model description declares so) ---- */

static fmi2Status unsupported(fmi2Component c, const char *function)
{
    Instance *instance = core_of(c);
    if (instance != NULL) instance_log(instance, STATUS_ERROR, "%s is not supported by this FMU", function);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep (doStep never returns fmi2Pending)");
}

/* ---- stepping ---- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *instance = core_of(c);
    if (instance == NULL) return fmi2Error;
    return (fmi2Status)instance_do_step(instance, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus (doStep is synchronous)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *instance = core_of(c);
    if (instance == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus of this kind");
    *value = instance->progress.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *instance = core_of(c);
    if (instance == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return unsupported(c, "fmi2GetBooleanStatus of this kind");
    /* after a discarded step: the step cannot be taken from this state, the FMU asks to end */
    *value = instance->terminate_requested ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
