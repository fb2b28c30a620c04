/* Bad calls, life-cycle edges and FMU states of an FMI 2.0 co-simulation FMU, from C.
 *
 * usage: fmi2_calls LIBRARY GUID RESOURCE_URI IN_REF OUT_REF PARAM_REF [CYCLES [DISCARD_INPUT]]
 *   IN_REF: value reference of a Real input ("-" for an FMU without inputs);
 *   OUT_REF: of a Real output; PARAM_REF: of a Real parameter (NaN is out of its range);
 *   CYCLES: instantiate/free cycles of the whole sequence (default 1);
 *   DISCARD_INPUT: a value of the input that drives the model into a numerical failure
 *     (fmi2Discard) within 10000 steps of 1e-4 s; checks the discard and the retry.
 *
 * Every check prints "ok NAME" (first cycle only) or "FAIL NAME: ..." on stdout, the FMU's
 * log messages "log STATUS CATEGORY: MESSAGE" on stdout (first cycle only). The exit status
 * is 0 when every check passed, 1 otherwise. The program returns from main normally, so a
 * leak checker (LeakSanitizer) sees what the FMU left allocated.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int verbose = 1, failures = 0;
static char last_message[4096];

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)instance;
    va_list args;
    va_start(args, message);
    vsnprintf(last_message, sizeof last_message, message, args);
    va_end(args);
    if (verbose) printf("log %d %s: %s\n", (int)status, category ? category : "", last_message);
}

static void check(int good, const char *name, const char *format, ...) {
    if (good) {
        if (verbose) printf("ok %s\n", name);
        return;
    }
    failures++;
    printf("FAIL %s: ", name);
    va_list args;
    va_start(args, format);
    vprintf(format, args);
    va_end(args);
    putchar('\n');
}

#define EXPECT(call, expected, name)                                                              \
    do {                                                                                          \
        last_message[0] = '\0';                                                                   \
        fmi2Status got_ = (call);                                                                 \
        check(got_ == (expected), name, "status %d, expected %d (%s)", (int)got_, (int)(expected), \
              last_message);                                                                      \
    } while (0)

/* The message of the last call contains `text`. */
#define SAID(text, name) check(strstr(last_message, text) != NULL, name, "message \"%s\"", last_message)

#define LOAD(name)                                                                      \
    name##TYPE *name = (name##TYPE *)dlsym(library, #name);                             \
    if (!name) { fprintf(stderr, "missing symbol %s\n", #name); return 3; }

int main(int argc, char **argv) {
    if (argc < 7 || argc > 9) {
        fprintf(stderr, "usage: %s LIBRARY GUID RESOURCE_URI IN_REF OUT_REF PARAM_REF [CYCLES [DISCARD_INPUT]]\n",
                argv[0]);
        return 2;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 3; }
    LOAD(fmi2GetVersion) LOAD(fmi2GetTypesPlatform) LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance)
    LOAD(fmi2SetDebugLogging) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2Terminate) LOAD(fmi2Reset) LOAD(fmi2GetReal)
    LOAD(fmi2GetInteger) LOAD(fmi2GetBoolean) LOAD(fmi2GetString) LOAD(fmi2SetReal) LOAD(fmi2SetString)
    LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2SerializedFMUstateSize)
    LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate) LOAD(fmi2GetDirectionalDerivative)
    LOAD(fmi2SetRealInputDerivatives) LOAD(fmi2GetRealOutputDerivatives) LOAD(fmi2DoStep)
    LOAD(fmi2CancelStep) LOAD(fmi2GetStatus) LOAD(fmi2GetRealStatus) LOAD(fmi2GetIntegerStatus)
    LOAD(fmi2GetBooleanStatus) LOAD(fmi2GetStringStatus)

    const char *guid = argv[2], *resources = argv[3];
    const int has_input = strcmp(argv[4], "-") != 0;
    fmi2ValueReference in = has_input ? (fmi2ValueReference)strtoul(argv[4], NULL, 10) : 0;
    fmi2ValueReference out = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    fmi2ValueReference param = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    const long cycles = argc > 7 ? strtol(argv[7], NULL, 10) : 1;
    const int discard = argc > 8;
    const double discard_input = discard ? strtod(argv[8], NULL) : 0.0;
    const double h = 1e-4, nan = NAN, inf = INFINITY, zero = 0.0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

    check(strcmp(fmi2GetVersion(), "2.0") == 0, "version", "%s", fmi2GetVersion());
    check(strcmp(fmi2GetTypesPlatform(), "default") == 0, "types platform", "%s", fmi2GetTypesPlatform());

    /* ---- instantiation refused ---- */
    last_message[0] = '\0';
    check(fmi2Instantiate("wrong", fmi2CoSimulation, "{not-the-guid}", resources, &callbacks, 0, 1) == NULL,
          "a wrong GUID is refused", "an instance");
    SAID("GUID", "the wrong GUID is named");
    last_message[0] = '\0';
    check(fmi2Instantiate("me", fmi2ModelExchange, guid, resources, &callbacks, 0, 1) == NULL,
          "model exchange is refused", "an instance");
    SAID("co-simulation only", "model exchange refused with a message");
    check(fmi2Instantiate("noguid", fmi2CoSimulation, NULL, resources, &callbacks, 0, 1) == NULL,
          "a NULL GUID is refused", "an instance");
    last_message[0] = '\0';
    check(fmi2Instantiate(NULL, fmi2CoSimulation, guid, resources, &callbacks, 0, 1) == NULL,
          "a NULL instance name is refused", "an instance");
    SAID("instanceName = NULL is invalid", "the NULL name is named");
    last_message[0] = '\0';
    check(fmi2Instantiate(" \t", fmi2CoSimulation, guid, resources, &callbacks, 0, 1) == NULL,
          "a blank instance name is refused", "an instance");
    SAID("non-empty, non-blank", "the blank name is refused with a message");

    /* ---- no instance: every call is an error, none crashes ---- */
    fmi2Real value = 0.0;
    fmi2Integer integer = 0;
    fmi2Boolean boolean = 0;
    fmi2FMUstate state = NULL;
    size_t size = 0;
    EXPECT(fmi2SetupExperiment(NULL, 0, 0.0, 0.0, 0, 0.0), fmi2Error, "NULL setupExperiment");
    EXPECT(fmi2EnterInitializationMode(NULL), fmi2Error, "NULL enterInitializationMode");
    EXPECT(fmi2ExitInitializationMode(NULL), fmi2Error, "NULL exitInitializationMode");
    EXPECT(fmi2DoStep(NULL, 0.0, h, 1), fmi2Error, "NULL doStep");
    EXPECT(fmi2GetReal(NULL, &out, 1, &value), fmi2Error, "NULL getReal");
    EXPECT(fmi2SetReal(NULL, &param, 1, &value), fmi2Error, "NULL setReal");
    EXPECT(fmi2GetInteger(NULL, &out, 1, &integer), fmi2Error, "NULL getInteger");
    EXPECT(fmi2GetBoolean(NULL, &out, 1, &boolean), fmi2Error, "NULL getBoolean");
    EXPECT(fmi2Terminate(NULL), fmi2Error, "NULL terminate");
    EXPECT(fmi2Reset(NULL), fmi2Error, "NULL reset");
    EXPECT(fmi2SetDebugLogging(NULL, 1, 0, NULL), fmi2Error, "NULL setDebugLogging");
    EXPECT(fmi2GetFMUstate(NULL, &state), fmi2Error, "NULL getFMUstate");
    EXPECT(fmi2SetFMUstate(NULL, state), fmi2Error, "NULL setFMUstate");
    EXPECT(fmi2FreeFMUstate(NULL, &state), fmi2Error, "NULL freeFMUstate");
    EXPECT(fmi2SerializedFMUstateSize(NULL, state, &size), fmi2Error, "NULL serializedFMUstateSize");
    EXPECT(fmi2GetRealStatus(NULL, fmi2LastSuccessfulTime, &value), fmi2Error, "NULL getRealStatus");
    EXPECT(fmi2GetBooleanStatus(NULL, fmi2Terminated, &boolean), fmi2Error, "NULL getBooleanStatus");
    EXPECT(fmi2CancelStep(NULL), fmi2Error, "NULL cancelStep");
    fmi2FreeInstance(NULL);

    /* ---- an instance without callbacks never logs, and still refuses bad calls ---- */
    fmi2Component silent = fmi2Instantiate("silent", fmi2CoSimulation, guid, resources, NULL, 0, 1);
    check(silent != NULL, "an instance without callbacks", "NULL");
    if (silent != NULL) {
        EXPECT(fmi2DoStep(silent, 0.0, h, 1), fmi2Error, "silent doStep before initialization");
        fmi2FreeInstance(silent);
    }

    for (long cycle = 0; cycle < cycles; cycle++) {
        verbose = cycle == 0;
        /* '%' in the name: an instance name is data, never a format */
        fmi2Component c = fmi2Instantiate("calls %s %n %%", fmi2CoSimulation, guid, resources, &callbacks, 0, 1);
        if (c == NULL) { check(0, "instantiate", "NULL (%s)", last_message); break; }
        const fmi2String all[] = {"logAll"};
        EXPECT(fmi2SetDebugLogging(c, 1, 1, all), fmi2OK, "setDebugLogging logAll");

        /* life cycle out of order */
        EXPECT(fmi2Terminate(c), fmi2Error, "terminate right after instantiation");
        SAID("fmi2Terminate is not allowed when the FMU is instantiated", "terminate before initialization says why");
        EXPECT(fmi2DoStep(c, 0.0, h, 1), fmi2Error, "doStep before initialization");
        SAID("cannot step: initialization failed: not initialized", "doStep before initialization says why");
        EXPECT(fmi2ExitInitializationMode(c), fmi2Error, "exitInitializationMode before enter");
        EXPECT(fmi2SetupExperiment(c, 0, 0.0, nan, 0, 0.0), fmi2Error, "a NaN start time");
        SAID("start time = nan is invalid", "the NaN start time is named");
        EXPECT(fmi2SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0), fmi2OK, "setupExperiment");
        EXPECT(fmi2EnterInitializationMode(c), fmi2OK, "enterInitializationMode");
        EXPECT(fmi2EnterInitializationMode(c), fmi2Error, "enterInitializationMode twice");
        SAID("not allowed when the FMU is initialization mode", "entering twice says why");
        EXPECT(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Error, "setupExperiment in initialization");

        /* variables that do not exist or have another type */
        fmi2ValueReference missing = 100000, several[3] = {out, 100000, out};
        fmi2Real values[3];
        EXPECT(fmi2GetReal(c, &missing, 1, &value), fmi2Error, "getReal of a missing reference");
        SAID("no variable has value reference 100000", "the missing reference is named");
        EXPECT(fmi2GetReal(c, several, 3, values), fmi2Error, "getReal with one missing reference");
        EXPECT(fmi2GetInteger(c, &out, 1, &integer), fmi2Error, "getInteger of a Real");
        SAID("is Real, not Integer", "the type is named");
        EXPECT(fmi2GetBoolean(c, &param, 1, &boolean), fmi2Error, "getBoolean of a Real");
        fmi2String text = NULL;
        EXPECT(fmi2GetString(c, &out, 1, &text), fmi2Error, "getString");
        EXPECT(fmi2SetString(c, &out, 1, &text), fmi2Error, "setString");
        EXPECT(fmi2GetReal(c, &out, 0, values), fmi2OK, "getReal of no variables");
        EXPECT(fmi2SetReal(c, &out, 1, &zero), fmi2Error, "setReal of an output");
        SAID("is an output: it cannot be set", "setting an output says why");

        /* a bad parameter: fmi2Error at exitInitializationMode and at every doStep */
        EXPECT(fmi2SetReal(c, &param, 1, &nan), fmi2OK, "a NaN parameter in initialization mode");
        EXPECT(fmi2ExitInitializationMode(c), fmi2Error, "exitInitializationMode with a NaN parameter");
        SAID("= nan is invalid: allowed", "the NaN parameter is named");
        EXPECT(fmi2DoStep(c, 0.0, h, 1), fmi2Error, "doStep after a failed initialization");
        SAID("cannot step: initialization failed:", "the failed initialization is repeated");

        /* reset: a fresh instance, good defaults */
        EXPECT(fmi2Reset(c), fmi2OK, "reset");
        EXPECT(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK, "setupExperiment after reset");
        EXPECT(fmi2EnterInitializationMode(c), fmi2OK, "enterInitializationMode after reset");
        EXPECT(fmi2ExitInitializationMode(c), fmi2OK, "exitInitializationMode after reset");

        /* bad steps */
        EXPECT(fmi2DoStep(c, 0.0, 0.0, 1), fmi2Error, "a zero step");
        SAID("communication step size = 0.0 is invalid: allowed range > 0, finite", "the zero step is named");
        EXPECT(fmi2DoStep(c, 0.0, -h, 1), fmi2Error, "a negative step");
        EXPECT(fmi2DoStep(c, 0.0, nan, 1), fmi2Error, "a NaN step");
        EXPECT(fmi2DoStep(c, 0.0, inf, 1), fmi2Error, "an infinite step");
        EXPECT(fmi2DoStep(c, 0.5, h, 1), fmi2Error, "a step from another time");
        SAID("doStep at t = 0.5 s, but the FMU is at t = 0.0 s", "the times are named");
        if (has_input) {
            EXPECT(fmi2SetReal(c, &in, 1, &nan), fmi2OK, "a NaN input");
            EXPECT(fmi2DoStep(c, 0.0, h, 1), fmi2Error, "a step with a NaN input");
            SAID("= nan is invalid: allowed range finite", "the NaN input is named");
            EXPECT(fmi2SetReal(c, &in, 1, &zero), fmi2OK, "a good input");
        }
        EXPECT(fmi2SetReal(c, &param, 1, &zero), fmi2Error, "a parameter after initialization");
        SAID("is fixed: it cannot change after initialization", "the fixed parameter says why");
        EXPECT(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Error, "setupExperiment while stepping");

        /* steps, FMU state, serialization */
        long k = 0;
        for (; k < 50; k++)
            if (fmi2DoStep(c, k * h, h, 1) != fmi2OK) { check(0, "50 steps", "failed at %ld", k); break; }
        EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &value), fmi2OK, "getRealStatus");
        check(fabs(value - k * h) < 1e-12, "last successful time", "%.17g", value);
        EXPECT(fmi2GetBooleanStatus(c, fmi2Terminated, &boolean), fmi2OK, "getBooleanStatus terminated");
        EXPECT(fmi2GetFMUstate(c, &state), fmi2OK, "getFMUstate");
        EXPECT(fmi2GetFMUstate(c, &state), fmi2OK, "getFMUstate into the same state");
        EXPECT(fmi2SerializedFMUstateSize(c, state, &size), fmi2OK, "serializedFMUstateSize");
        fmi2Byte *bytes = malloc(size + 16), *garbage = malloc(size + 16);
        EXPECT(fmi2SerializeFMUstate(c, state, bytes, size - 1), fmi2Error, "serialize into too few bytes");
        EXPECT(fmi2SerializeFMUstate(c, state, bytes, size), fmi2OK, "serializeFMUstate");
        fmi2FMUstate copy = NULL;
        srand(12345);
        for (size_t i = 0; i < size + 16; i++) garbage[i] = (fmi2Byte)(rand() & 0xff);
        EXPECT(fmi2DeSerializeFMUstate(c, garbage, size, &copy), fmi2Error, "deserialize garbage");
        SAID("is not a state of", "garbage is refused with a message");
        check(copy == NULL, "a refused state is not allocated", "%p", copy);
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size - 1, &copy), fmi2Error, "deserialize a truncated state");
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, 0, &copy), fmi2Error, "deserialize no bytes");
        memcpy(garbage, bytes, size);
        memset(garbage + size, 0, 16);
        EXPECT(fmi2DeSerializeFMUstate(c, garbage, size + 16, &copy), fmi2Error, "deserialize too many bytes");
        if (memcmp(bytes, "ehsfmu-state 1", 15) == 0) {
            /* ehsfmu's layout (harness/instance.c): magic, GUID[64], unsigned long size, then the
             * life cycle, whose first field is the phase: a damaged one behind an intact header */
            const int phase = 1000;
            memcpy(garbage + 15 + 64 + sizeof(unsigned long), &phase, sizeof phase);
            EXPECT(fmi2DeSerializeFMUstate(c, garbage, size, &copy), fmi2Error, "deserialize a damaged life cycle");
            SAID("is damaged", "the damaged state is refused with a message");
        }
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy), fmi2OK, "deserializeFMUstate");
        fmi2Real later[2];
        for (long j = k; j < k + 10; j++) fmi2DoStep(c, j * h, h, 1);
        fmi2GetReal(c, &out, 1, &later[0]);
        EXPECT(fmi2SetFMUstate(c, copy), fmi2OK, "setFMUstate of the deserialized state");
        for (long j = k; j < k + 10; j++) fmi2DoStep(c, j * h, h, 1);
        fmi2GetReal(c, &out, 1, &later[1]);
        check(memcmp(&later[0], &later[1], sizeof later[0]) == 0, "the restored state steps the same",
              "%.17g != %.17g", later[0], later[1]);
        EXPECT(fmi2SetFMUstate(c, NULL), fmi2Error, "setFMUstate of no state");
        EXPECT(fmi2FreeFMUstate(c, &copy), fmi2OK, "freeFMUstate");
        check(copy == NULL, "a freed state is NULL", "%p", copy);
        EXPECT(fmi2FreeFMUstate(c, &copy), fmi2OK, "freeFMUstate of NULL");
        fmi2FreeFMUstate(c, &state);
        free(bytes);
        free(garbage);
        k += 10;

        /* unsupported calls */
        EXPECT(fmi2GetDirectionalDerivative(c, &out, 1, &param, 1, &zero, values), fmi2Error,
               "getDirectionalDerivative");
        SAID("not supported", "unsupported says so");
        fmi2Integer order = 1;
        EXPECT(fmi2SetRealInputDerivatives(c, &in, 1, &order, &zero), fmi2Error, "setRealInputDerivatives");
        EXPECT(fmi2GetRealOutputDerivatives(c, &out, 1, &order, values), fmi2Error, "getRealOutputDerivatives");
        EXPECT(fmi2CancelStep(c), fmi2Error, "cancelStep");
        fmi2Status status_value;
        EXPECT(fmi2GetStatus(c, fmi2DoStepStatus, &status_value), fmi2Error, "getStatus");
        EXPECT(fmi2GetIntegerStatus(c, fmi2DoStepStatus, &integer), fmi2Error, "getIntegerStatus");
        EXPECT(fmi2GetStringStatus(c, fmi2PendingStatus, &text), fmi2Error, "getStringStatus");
        EXPECT(fmi2GetRealStatus(c, fmi2DoStepStatus, &value), fmi2Error, "getRealStatus of another kind");

        /* a numerical failure: discarded, the state kept, the host retries from a saved state */
        if (discard && has_input) {
            fmi2FMUstate saved = NULL;
            fmi2GetFMUstate(c, &saved);
            const long start = k;
            fmi2Status status = fmi2OK;
            fmi2SetReal(c, &in, 1, &discard_input);
            while (k < start + 10000 && (status = fmi2DoStep(c, k * h, h, 1)) == fmi2OK) k++;
            check(status == fmi2Discard, "the failure is discarded", "status %d after %ld steps (%s)", (int)status,
                  k - start, last_message);
            fmi2GetReal(c, &out, 1, &value);
            check(isfinite(value), "the outputs stay finite", "%g", value);
            fmi2Real last = -1.0;
            EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last), fmi2OK, "getRealStatus after a discard");
            check(fabs(last - k * h) < 1e-9, "the last successful time is the discarded step's start", "%.17g",
                  last);
            EXPECT(fmi2GetBooleanStatus(c, fmi2Terminated, &boolean), fmi2OK, "getBooleanStatus after a discard");
            check(boolean == fmi2True, "a discard asks to end the simulation", "fmi2Terminated = %d", boolean);
            EXPECT(fmi2DoStep(c, k * h, h, 1), fmi2Error, "the same step again");
            SAID("repeats a discarded step from the same state", "the retry is refused, not discarded again");
            EXPECT(fmi2SetFMUstate(c, saved), fmi2OK, "back to the saved state");
            EXPECT(fmi2SetReal(c, &in, 1, &zero), fmi2OK, "a good input again");
            EXPECT(fmi2DoStep(c, start * h, h, 1), fmi2OK, "the retry from the saved state");
            fmi2FreeFMUstate(c, &saved);
        }

        /* a state the host never frees: fmi2FreeInstance frees it (LeakSanitizer checks) */
        fmi2FMUstate kept = NULL;
        EXPECT(fmi2GetFMUstate(c, &kept), fmi2OK, "a state left to fmi2FreeInstance");

        /* the end */
        EXPECT(fmi2Terminate(c), fmi2OK, "terminate");
        EXPECT(fmi2Terminate(c), fmi2Error, "terminate twice");
        EXPECT(fmi2DoStep(c, k * h, h, 1), fmi2Error, "doStep after terminate");
        SAID("doStep is not allowed when the FMU is terminated", "doStep after terminate says why");
        EXPECT(fmi2SetReal(c, &param, 1, &zero), fmi2Error, "setReal after terminate");
        SAID("not allowed when the FMU is terminated", "setReal after terminate says why");
        EXPECT(fmi2GetReal(c, &out, 1, &value), fmi2OK, "getReal after terminate");
        EXPECT(fmi2Reset(c), fmi2OK, "reset after terminate");
        EXPECT(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK, "setupExperiment after terminate and reset");
        fmi2FreeInstance(c);
    }
    /* the library stays loaded, so that a leak checker can name the FMU's functions */
    if (failures) printf("%d checks failed\n", failures);
    return failures ? 1 : 0;
}
