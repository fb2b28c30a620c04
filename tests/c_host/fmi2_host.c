/* A minimal FMI 2.0 co-simulation host: loads an FMU's shared library with dlopen and
 * drives it through the standard fmi2 functions only.
 *
 * usage: fmi2_host LIBRARY GUID RESOURCE_URI STEP IN_REFS OUT_REFS [PARAMETERS] < inputs > outputs
 *   IN_REFS, OUT_REFS: comma-separated value references of the real inputs and outputs.
 *   PARAMETERS: comma-separated REF=VALUE parameters, set in initialization mode: Real,
 *     or Integer as i:REF=VALUE, or Boolean as b:REF=0|1.
 *   inputs: one line per communication point k = 0..n, the input values at that point
 *     (for an FMU without inputs, IN_REFS empty: one line of any text per point).
 *   outputs: one line per communication point, the output values (%.17g).
 * At k = 0 the inputs are set in initialization mode; for k >= 1 they are set before the
 * step from t = (k-1)*STEP, as a Gauss-Seidel master that runs the plant first does.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 64

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", instance, (int)status, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static size_t parse_refs(const char *text, fmi2ValueReference *refs) {
    size_t n = 0;
    char *copy = strdup(text), *token = strtok(copy, ",");
    while (token && n < MAX_VARS) {
        refs[n++] = (fmi2ValueReference)strtoul(token, NULL, 10);
        token = strtok(NULL, ",");
    }
    free(copy);
    return n;
}

static int read_line(size_t n, fmi2Real *values) {
    if (n == 0) { /* no inputs: a line of any text marks the communication point */
        int c;
        while ((c = getchar()) != EOF && c != '\n') {}
        return c != EOF;
    }
    for (size_t i = 0; i < n; i++)
        if (scanf("%lf", &values[i]) != 1) return 0;
    return 1;
}

static void write_line(size_t n, const fmi2Real *values) {
    for (size_t i = 0; i < n; i++) printf(i ? ",%.17g" : "%.17g", values[i]);
    putchar('\n');
}

/* Sets REF=VALUE (Real), i:REF=VALUE (Integer), b:REF=VALUE (Boolean),... ; returns the worst status. */
static fmi2Status set_parameters(fmi2SetRealTYPE *set_real, fmi2SetIntegerTYPE *set_integer,
                                 fmi2SetBooleanTYPE *set_boolean, fmi2Component c, const char *text) {
    fmi2Status worst = fmi2OK;
    char *copy = strdup(text), *token = strtok(copy, ",");
    while (token) {
        char kind = 'r';
        if ((token[0] == 'i' || token[0] == 'b') && token[1] == ':') {
            kind = token[0];
            token += 2;
        }
        char *equals = strchr(token, '=');
        if (equals) {
            fmi2ValueReference ref = (fmi2ValueReference)strtoul(token, NULL, 10);
            fmi2Status status;
            if (kind == 'i') {
                fmi2Integer value = (fmi2Integer)strtol(equals + 1, NULL, 10);
                status = set_integer(c, &ref, 1, &value);
            } else if (kind == 'b') {
                fmi2Boolean value = strtol(equals + 1, NULL, 10) != 0;
                status = set_boolean(c, &ref, 1, &value);
            } else {
                fmi2Real value = strtod(equals + 1, NULL);
                status = set_real(c, &ref, 1, &value);
            }
            if (status > worst) worst = status;
        }
        token = strtok(NULL, ",");
    }
    free(copy);
    return worst;
}

/* Ends the process as main's return does: exit() flushes the streams and runs every exit handler. */
static void stop(int code) {
    exit(code);
}

#define LOAD(name)                                                                      \
    name##TYPE *name = (name##TYPE *)dlsym(library, #name);                             \
    if (!name) { fprintf(stderr, "missing symbol %s\n", #name); return 3; }

int main(int argc, char **argv) {
    if (argc != 7 && argc != 8) {
        fprintf(stderr, "usage: %s LIBRARY GUID RESOURCE_URI STEP IN_REFS OUT_REFS [PARAMETERS]\n", argv[0]);
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance) LOAD(fmi2SetInteger) LOAD(fmi2SetBoolean)

    const double step = atof(argv[4]);
    fmi2ValueReference in_refs[MAX_VARS], out_refs[MAX_VARS];
    size_t n_in = parse_refs(argv[5], in_refs), n_out = parse_refs(argv[6], out_refs);
    fmi2Real in[MAX_VARS], out[MAX_VARS];

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                      fmi2False, fmi2True);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); stop(4); }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning) stop(5);
    if (argc == 8 && set_parameters(fmi2SetReal, fmi2SetInteger, fmi2SetBoolean, c, argv[7]) > fmi2Warning) stop(5);
    if (!read_line(n_in, in)) { fprintf(stderr, "no inputs\n"); stop(6); }
    if (n_in && fmi2SetReal(c, in_refs, n_in, in) > fmi2Warning) stop(7);
    fmi2Status initialized = fmi2ExitInitializationMode(c);
    if (initialized > fmi2Warning) {
        fprintf(stderr, "fmi2ExitInitializationMode returned %d\n", (int)initialized);
        stop(7);
    }
    if (fmi2GetReal(c, out_refs, n_out, out) > fmi2Warning) stop(7);
    write_line(n_out, out);
    for (long k = 1; read_line(n_in, in); k++) {
        if (n_in && fmi2SetReal(c, in_refs, n_in, in) > fmi2Warning) stop(8);
        fmi2Status status = fmi2DoStep(c, (k - 1) * step, step, fmi2True);
        if (status > fmi2Warning) { fprintf(stderr, "fmi2DoStep failed at step %ld: %d\n", k, (int)status); stop(9); }
        if (fmi2GetReal(c, out_refs, n_out, out) > fmi2Warning) stop(10);
        write_line(n_out, out);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
