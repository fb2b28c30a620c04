/* A small co-simulation master in C for FMI 2.0 and FMI 3.0 FMUs, portable to Windows:
 * loads each FMU's shared library (dlopen/dlsym, or LoadLibrary/GetProcAddress on Windows),
 * runs a closed loop of them with Gauss-Seidel steps, and prints the results bit by bit.
 *
 * The plan comes on standard input, one statement a line, FMUs stepped in their order:
 *   fmu VERSION NAME LIBRARY TOKEN RESOURCE   an FMU (VERSION 2 or 3), instance named NAME
 *   param NAME r|i|b REF VALUE                a Real/Integer/Boolean parameter, set in initialization mode
 *   connect FROM REF TO REF                   a Real output of FROM feeds a Real input of TO
 *   watch NAME REF                            a Real value printed at the end
 *   error NAME REF NAME REF AFTER             track max |first - second| for t >= AFTER
 *   run STEP STOP                             run from 0 to STOP in steps STEP (t = k * STEP)
 *   strict                                    any status but OK ends the run, Warning included (as the
 *                                             FMI project's reference host does); else Error or worse
 *
 * Initialization follows the stepping order: each FMU gets its parameters and the values
 * of its inputs from the FMUs before it, leaves initialization mode and publishes its
 * outputs. Each step from t = k*STEP: every FMU in order gets its inputs (the values its
 * predecessors have just computed for t + STEP, the others' of t), steps, publishes.
 *
 * Output, one line per watched value and for the error: `NAME REF HEXBITS DECIMAL` and
 * `max_error HEXBITS DECIMAL`, HEXBITS the 64 bits of the IEEE double, DECIMAL %.17g.
 * A call that returns Error or worse (with `strict`, Warning or worse) prints
 * `NAME: CALL returned STATUS` on standard error after the FMU's own log messages and ends the
 * program with status 5.
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Any function pointer; cast to the FMI function's type before the call. */
typedef void (*Function)(void);

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static Function find_symbol(Library library, const char *name) { return (Function)GetProcAddress(library, name); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static Function find_symbol(Library library, const char *name) {
    /* dlsym returns an object pointer; POSIX guarantees it holds a function's address */
    void *address = dlsym(library, name);
    Function function;
    memcpy(&function, &address, sizeof function);
    return function;
}
#endif

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#define MAX_FMUS 8
#define MAX_REFS 128
#define MAX_ITEMS 64
#define LINE_SIZE 1024

typedef struct {
    int version;
    char name[64];
    Library library;
    void *instance;
    double values[MAX_REFS]; /* the last published Real values, by value reference */
    int worst_allowed;       /* the worst status a call may return and the run go on: 0 (strict) or 1 */
    /* FMI 2.0 */
    fmi2InstantiateTYPE *instantiate2;
    fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter2;
    fmi2ExitInitializationModeTYPE *exit2;
    fmi2SetRealTYPE *set_real2;
    fmi2GetRealTYPE *get_real2;
    fmi2SetIntegerTYPE *set_integer2;
    fmi2SetBooleanTYPE *set_boolean2;
    fmi2DoStepTYPE *step2;
    fmi2TerminateTYPE *terminate2;
    fmi2FreeInstanceTYPE *free2;
    /* FMI 3.0 */
    fmi3InstantiateCoSimulationTYPE *instantiate3;
    fmi3EnterInitializationModeTYPE *enter3;
    fmi3ExitInitializationModeTYPE *exit3;
    fmi3SetFloat64TYPE *set_real3;
    fmi3GetFloat64TYPE *get_real3;
    fmi3SetInt32TYPE *set_integer3;
    fmi3SetBooleanTYPE *set_boolean3;
    fmi3DoStepTYPE *step3;
    fmi3TerminateTYPE *terminate3;
    fmi3FreeInstanceTYPE *free3;
} Fmu;

typedef struct { int from; unsigned from_ref; int to; unsigned to_ref; } Connection;
typedef struct { int fmu; char kind; unsigned ref; char value[64]; } Parameter;
typedef struct { int fmu; unsigned ref; } Probe;

typedef struct {
    Fmu fmus[MAX_FMUS];
    int n_fmus;
    Connection connections[MAX_ITEMS];
    int n_connections;
    Parameter parameters[MAX_ITEMS];
    int n_parameters;
    Probe watched[MAX_ITEMS];
    int n_watched;
    Probe error_first, error_second;
    double error_after;
    bool has_error;
    double step, stop;
    bool strict;
} Plan;

static void fail(const char *what) {
    fprintf(stderr, "%s\n", what);
    fflush(stdout);
    exit(4);
}

/* Ends the run after a failed call, naming the FMU, the call and its status. */
static void check(const Fmu *fmu, const char *call, int status) {
    if (status <= fmu->worst_allowed) return; /* OK, or also Warning, the same codes in both versions */
    fprintf(stderr, "%s: %s returned %d\n", fmu->name, call, status);
    fflush(stdout);
    fflush(stderr);
    exit(5);
}

static void log_fmi2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", instance, (int)status, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void log_fmi3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    fprintf(stderr, "[%s %d %s] %s\n", (const char *)env, (int)status, category, message);
}

static Function symbol(Fmu *fmu, const char *name) {
    Function found = find_symbol(fmu->library, name);
    if (!found) {
        fprintf(stderr, "%s: the library has no %s\n", fmu->name, name);
        exit(3);
    }
    return found;
}

static void load(Fmu *fmu, const char *path) {
    fmu->library = open_library(path);
    if (!fmu->library) {
        fprintf(stderr, "%s: cannot load %s\n", fmu->name, path);
        exit(3);
    }
    if (fmu->version == 2) {
        fmu->instantiate2 = (fmi2InstantiateTYPE *)symbol(fmu, "fmi2Instantiate");
        fmu->setup2 = (fmi2SetupExperimentTYPE *)symbol(fmu, "fmi2SetupExperiment");
        fmu->enter2 = (fmi2EnterInitializationModeTYPE *)symbol(fmu, "fmi2EnterInitializationMode");
        fmu->exit2 = (fmi2ExitInitializationModeTYPE *)symbol(fmu, "fmi2ExitInitializationMode");
        fmu->set_real2 = (fmi2SetRealTYPE *)symbol(fmu, "fmi2SetReal");
        fmu->get_real2 = (fmi2GetRealTYPE *)symbol(fmu, "fmi2GetReal");
        fmu->set_integer2 = (fmi2SetIntegerTYPE *)symbol(fmu, "fmi2SetInteger");
        fmu->set_boolean2 = (fmi2SetBooleanTYPE *)symbol(fmu, "fmi2SetBoolean");
        fmu->step2 = (fmi2DoStepTYPE *)symbol(fmu, "fmi2DoStep");
        fmu->terminate2 = (fmi2TerminateTYPE *)symbol(fmu, "fmi2Terminate");
        fmu->free2 = (fmi2FreeInstanceTYPE *)symbol(fmu, "fmi2FreeInstance");
    } else {
        fmu->instantiate3 = (fmi3InstantiateCoSimulationTYPE *)symbol(fmu, "fmi3InstantiateCoSimulation");
        fmu->enter3 = (fmi3EnterInitializationModeTYPE *)symbol(fmu, "fmi3EnterInitializationMode");
        fmu->exit3 = (fmi3ExitInitializationModeTYPE *)symbol(fmu, "fmi3ExitInitializationMode");
        fmu->set_real3 = (fmi3SetFloat64TYPE *)symbol(fmu, "fmi3SetFloat64");
        fmu->get_real3 = (fmi3GetFloat64TYPE *)symbol(fmu, "fmi3GetFloat64");
        fmu->set_integer3 = (fmi3SetInt32TYPE *)symbol(fmu, "fmi3SetInt32");
        fmu->set_boolean3 = (fmi3SetBooleanTYPE *)symbol(fmu, "fmi3SetBoolean");
        fmu->step3 = (fmi3DoStepTYPE *)symbol(fmu, "fmi3DoStep");
        fmu->terminate3 = (fmi3TerminateTYPE *)symbol(fmu, "fmi3Terminate");
        fmu->free3 = (fmi3FreeInstanceTYPE *)symbol(fmu, "fmi3FreeInstance");
    }
}

static const fmi2CallbackFunctions callbacks2 = {log_fmi2, calloc, free, NULL, NULL};

static void instantiate(Fmu *fmu, const char *token, const char *resource) {
    if (fmu->version == 2)
        fmu->instance = fmu->instantiate2(fmu->name, fmi2CoSimulation, token, resource, &callbacks2, fmi2False,
                                          fmi2True);
    else
        fmu->instance = fmu->instantiate3(fmu->name, token, resource, fmi3False, fmi3True, fmi3False, fmi3False,
                                          NULL, 0, fmu->name, log_fmi3, NULL);
    if (!fmu->instance) {
        fprintf(stderr, "%s: instantiation failed\n", fmu->name);
        exit(5);
    }
}

static void set_real(Fmu *fmu, unsigned ref, double value) {
    if (fmu->version == 2) {
        fmi2ValueReference r = ref;
        check(fmu, "fmi2SetReal", fmu->set_real2(fmu->instance, &r, 1, &value));
    } else {
        fmi3ValueReference r = ref;
        check(fmu, "fmi3SetFloat64", fmu->set_real3(fmu->instance, &r, 1, &value, 1));
    }
}

static double get_real(Fmu *fmu, unsigned ref) {
    double value = 0.0;
    if (fmu->version == 2) {
        fmi2ValueReference r = ref;
        check(fmu, "fmi2GetReal", fmu->get_real2(fmu->instance, &r, 1, &value));
    } else {
        fmi3ValueReference r = ref;
        check(fmu, "fmi3GetFloat64", fmu->get_real3(fmu->instance, &r, 1, &value, 1));
    }
    return value;
}

static void set_parameter(Fmu *fmu, const Parameter *parameter) {
    const char *text = parameter->value;
    if (parameter->kind == 'r') {
        set_real(fmu, parameter->ref, strtod(text, NULL));
    } else if (fmu->version == 2) {
        fmi2ValueReference r = parameter->ref;
        fmi2Integer integer = (fmi2Integer)strtol(text, NULL, 10);
        fmi2Boolean boolean = integer != 0;
        if (parameter->kind == 'i') check(fmu, "fmi2SetInteger", fmu->set_integer2(fmu->instance, &r, 1, &integer));
        else check(fmu, "fmi2SetBoolean", fmu->set_boolean2(fmu->instance, &r, 1, &boolean));
    } else {
        fmi3ValueReference r = parameter->ref;
        fmi3Int32 integer = (fmi3Int32)strtol(text, NULL, 10);
        fmi3Boolean boolean = integer != 0;
        if (parameter->kind == 'i') check(fmu, "fmi3SetInt32", fmu->set_integer3(fmu->instance, &r, 1, &integer, 1));
        else check(fmu, "fmi3SetBoolean", fmu->set_boolean3(fmu->instance, &r, 1, &boolean, 1));
    }
}

/* Every Real value of `index` that a connection, a watch or the error reads, fetched into `values`. */
static void publish(Plan *plan, int index) {
    Fmu *fmu = &plan->fmus[index];
    for (int i = 0; i < plan->n_connections; i++)
        if (plan->connections[i].from == index)
            fmu->values[plan->connections[i].from_ref] = get_real(fmu, plan->connections[i].from_ref);
    for (int i = 0; i < plan->n_watched; i++)
        if (plan->watched[i].fmu == index) fmu->values[plan->watched[i].ref] = get_real(fmu, plan->watched[i].ref);
    if (plan->has_error) {
        if (plan->error_first.fmu == index) fmu->values[plan->error_first.ref] = get_real(fmu, plan->error_first.ref);
        if (plan->error_second.fmu == index)
            fmu->values[plan->error_second.ref] = get_real(fmu, plan->error_second.ref);
    }
}

static void feed(Plan *plan, int index) {
    for (int i = 0; i < plan->n_connections; i++) {
        const Connection *c = &plan->connections[i];
        if (c->to == index) set_real(&plan->fmus[index], c->to_ref, plan->fmus[c->from].values[c->from_ref]);
    }
}

static void initialize(Plan *plan) {
    for (int index = 0; index < plan->n_fmus; index++) {
        Fmu *fmu = &plan->fmus[index];
        if (fmu->version == 2) {
            check(fmu, "fmi2SetupExperiment", fmu->setup2(fmu->instance, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            check(fmu, "fmi2EnterInitializationMode", fmu->enter2(fmu->instance));
        } else {
            check(fmu, "fmi3EnterInitializationMode",
                  fmu->enter3(fmu->instance, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        }
        for (int i = 0; i < plan->n_parameters; i++)
            if (plan->parameters[i].fmu == index) set_parameter(fmu, &plan->parameters[i]);
        feed(plan, index);
        if (fmu->version == 2) check(fmu, "fmi2ExitInitializationMode", fmu->exit2(fmu->instance));
        else check(fmu, "fmi3ExitInitializationMode", fmu->exit3(fmu->instance));
        publish(plan, index);
    }
}

static void step(Plan *plan, double time) {
    for (int index = 0; index < plan->n_fmus; index++) {
        Fmu *fmu = &plan->fmus[index];
        feed(plan, index);
        if (fmu->version == 2) {
            check(fmu, "fmi2DoStep", fmu->step2(fmu->instance, time, plan->step, fmi2True));
        } else {
            fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
            fmi3Float64 reached = time;
            check(fmu, "fmi3DoStep", fmu->step3(fmu->instance, time, plan->step, fmi3True, &event, &terminate,
                                                &early, &reached));
        }
        publish(plan, index);
    }
}

static void print_value(const char *label, double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    printf("%s %016" PRIx64 " %.17g\n", label, bits, value);
}

static int fmu_named(const Plan *plan, const char *name) {
    for (int i = 0; i < plan->n_fmus; i++)
        if (strcmp(plan->fmus[i].name, name) == 0) return i;
    fprintf(stderr, "no FMU named %s in the plan\n", name);
    exit(2);
}

static unsigned reference(const char *text) {
    unsigned long ref = strtoul(text, NULL, 10);
    if (ref >= MAX_REFS) fail("value reference too large for this host");
    return (unsigned)ref;
}

int main(void) {
    static Plan plan;
    char line[LINE_SIZE], word[5][LINE_SIZE];
    char tokens[MAX_FMUS][LINE_SIZE], resources[MAX_FMUS][LINE_SIZE];
    while (fgets(line, sizeof line, stdin)) {
        int n = sscanf(line, "%1023s %1023s %1023s %1023s %1023s", word[0], word[1], word[2], word[3], word[4]);
        if (n <= 0) continue;
        if (strcmp(word[0], "fmu") == 0) {
            char version[8], name[64], library[LINE_SIZE];
            if (plan.n_fmus == MAX_FMUS) fail("too many FMUs");
            if (sscanf(line, "fmu %7s %63s %1023s %1023s %1023s", version, name, library, tokens[plan.n_fmus],
                       resources[plan.n_fmus]) != 5) fail("fmu VERSION NAME LIBRARY TOKEN RESOURCE");
            Fmu *fmu = &plan.fmus[plan.n_fmus];
            fmu->version = atoi(version);
            strcpy(fmu->name, name);
            load(fmu, library);
            plan.n_fmus++;
        } else if (strcmp(word[0], "param") == 0 && n == 5 && plan.n_parameters < MAX_ITEMS) {
            Parameter *p = &plan.parameters[plan.n_parameters++];
            p->fmu = fmu_named(&plan, word[1]);
            p->kind = word[2][0];
            p->ref = reference(word[3]);
            snprintf(p->value, sizeof p->value, "%.63s", word[4]);
        } else if (strcmp(word[0], "connect") == 0 && n == 5 && plan.n_connections < MAX_ITEMS) {
            Connection *c = &plan.connections[plan.n_connections++];
            c->from = fmu_named(&plan, word[1]);
            c->from_ref = reference(word[2]);
            c->to = fmu_named(&plan, word[3]);
            c->to_ref = reference(word[4]);
        } else if (strcmp(word[0], "watch") == 0 && n == 3 && plan.n_watched < MAX_ITEMS) {
            plan.watched[plan.n_watched].fmu = fmu_named(&plan, word[1]);
            plan.watched[plan.n_watched++].ref = reference(word[2]);
        } else if (strcmp(word[0], "error") == 0 && n == 5) {
            char after[64];
            if (sscanf(line, "error %*s %*s %*s %*s %63s", after) != 1) fail("error NAME REF NAME REF AFTER");
            plan.error_first = (Probe){fmu_named(&plan, word[1]), reference(word[2])};
            plan.error_second = (Probe){fmu_named(&plan, word[3]), reference(word[4])};
            plan.error_after = strtod(after, NULL);
            plan.has_error = true;
        } else if (strcmp(word[0], "run") == 0 && n == 3) {
            plan.step = strtod(word[1], NULL);
            plan.stop = strtod(word[2], NULL);
        } else if (strcmp(word[0], "strict") == 0 && n == 1) {
            plan.strict = true;
        } else {
            fprintf(stderr, "cannot read the plan line: %s", line);
            return 2;
        }
    }
    if (plan.n_fmus == 0 || !(plan.step > 0.0)) fail("the plan needs an fmu and a run line");

    for (int i = 0; i < plan.n_fmus; i++) {
        plan.fmus[i].worst_allowed = plan.strict ? 0 : 1;
        instantiate(&plan.fmus[i], tokens[i], resources[i]);
    }
    initialize(&plan);
    const long steps = (long)(plan.stop / plan.step + 0.5);
    double max_error = 0.0;
    for (long k = 0; k < steps; k++) {
        step(&plan, k * plan.step);
        const double reached = (k + 1) * plan.step;
        if (plan.has_error && reached >= plan.error_after) {
            double e = plan.fmus[plan.error_first.fmu].values[plan.error_first.ref] -
                       plan.fmus[plan.error_second.fmu].values[plan.error_second.ref];
            if (e < 0.0) e = -e;
            if (e > max_error) max_error = e;
        }
    }
    for (int i = 0; i < plan.n_watched; i++) {
        char label[96];
        snprintf(label, sizeof label, "%s %u", plan.fmus[plan.watched[i].fmu].name, plan.watched[i].ref);
        print_value(label, plan.fmus[plan.watched[i].fmu].values[plan.watched[i].ref]);
    }
    if (plan.has_error) print_value("max_error", max_error);
    for (int i = 0; i < plan.n_fmus; i++) {
        Fmu *fmu = &plan.fmus[i];
        if (fmu->version == 2) {
            fmu->terminate2(fmu->instance);
            fmu->free2(fmu->instance);
        } else {
            fmu->terminate3(fmu->instance);
            fmu->free3(fmu->instance);
        }
    }
    return 0;
}
