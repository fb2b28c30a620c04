/* What the fuzz targets of the native harness share: the models, one FMI interface over both
 * versions, and readers of the fuzzer's bytes.
 *
 * Each target binary links the harness (instance.c, fmi2.c, fmi3.c), every model file and the
 * variable table of all eight models. The harness reads the model of an FMU binary from the
 * symbol `ehsfmu_model`; run.py compiles fmi2.c and fmi3.c with ehsfmu_model defined as
 * (*fuzz_model) and each table with ehsfmu_model defined as ehsfmu_model_<Model>, so one
 * input picks its model (first byte) and its FMI version (second byte).
 *
 * A check that fails prints what was expected and aborts: libFuzzer keeps the input as a
 * reproducer (crash-*), like a sanitizer report.
 */
#ifndef EHSFMU_FUZZ_COMMON_H
#define EHSFMU_FUZZ_COMMON_H

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "harness.h"

extern const ModelDescriptor ehsfmu_model_EHSPlant, ehsfmu_model_EHSPlantHF, ehsfmu_model_HOSMCController,
    ehsfmu_model_PIOBCController, ehsfmu_model_PIController, ehsfmu_model_ForceReference,
    ehsfmu_model_DisturbanceSource, ehsfmu_model_LoadCell;

/* The model the harness of this run sees (fmi2.c and fmi3.c read it as ehsfmu_model). */
const ModelDescriptor *fuzz_model = &ehsfmu_model_EHSPlant;

static const ModelDescriptor *const MODELS[] = {
    &ehsfmu_model_EHSPlant,     &ehsfmu_model_EHSPlantHF,     &ehsfmu_model_HOSMCController,
    &ehsfmu_model_PIOBCController, &ehsfmu_model_PIController, &ehsfmu_model_ForceReference,
    &ehsfmu_model_DisturbanceSource, &ehsfmu_model_LoadCell};
#define N_MODELS (sizeof MODELS / sizeof MODELS[0])

#define FAIL(...)                                                                      \
    do {                                                                               \
        fprintf(stderr, "check failed (%s, FMI %d.0) at %s:%d: ", fuzz_model->identifier, \
                fuzz_version, __FILE__, __LINE__);                                     \
        fprintf(stderr, __VA_ARGS__);                                                  \
        fputc('\n', stderr);                                                           \
        abort();                                                                       \
    } while (0)

static int fuzz_version = 2;

/* ---- the fuzzer's bytes ---- */

typedef struct {
    const uint8_t *data;
    size_t size;
} Bytes;

static inline uint8_t take_byte(Bytes *b)
{
    if (b->size == 0) return 0;
    b->size--;
    return *b->data++;
}

static inline unsigned take_u32(Bytes *b)
{
    unsigned value = 0;
    for (int i = 0; i < 4; i++) value = value << 8 | take_byte(b);
    return value;
}

/* A double: mostly the values that bite (zero, subnormal, huge, non-finite, the step), else raw bits. */
static inline double take_double(Bytes *b, double start)
{
    static const double SPECIAL[] = {0.0, -0.0, 1.0, -1.0, 1e-4, 1e-3, 1e6, 1e300, DBL_MAX, -DBL_MAX, DBL_MIN,
                                     4.9e-324, INFINITY, -INFINITY, NAN, 10.0, 0.5, 2.0, -1e6, 1e-9};
    const uint8_t selector = take_byte(b);
    if (selector < sizeof SPECIAL / sizeof SPECIAL[0]) return SPECIAL[selector];
    if (selector < 40) return start;
    if (selector < 80) return start * (1.0 + ((int)take_byte(b) - 128) / 64.0);
    uint64_t bits = 0;
    for (int i = 0; i < 8; i++) bits = bits << 8 | take_byte(b);
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

/* ---- loggers: format every message, as a host does (ASan sees a bad format or string) ---- */

static char last_message[4096];

static inline void logger2(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status, fmi2String category,
                    fmi2String message, ...)
{
    (void)environment;
    (void)status;
    va_list args;
    va_start(args, message);
    vsnprintf(last_message, sizeof last_message, message, args);
    va_end(args);
    if (instance == NULL || category == NULL) FAIL("a log message without instance name or category");
}

static inline void logger3(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)environment;
    (void)status;
    if (category == NULL || message == NULL) FAIL("a log message without category or text");
    snprintf(last_message, sizeof last_message, "%s", message);
}

static const fmi2CallbackFunctions CALLBACKS2 = {logger2, calloc, free, NULL, NULL};

/* ---- one FMI interface over both versions (the host's view of an instance) ---- */

typedef struct {
    void *c;                 /* fmi2Component or fmi3Instance */
    double start, stop;      /* FMI 3.0 takes them at fmi3EnterInitializationMode */
    int stop_defined;
} Fmu;

static inline int fmu_instantiate(Fmu *fmu, const char *name, int logging)
{
    memset(fmu, 0, sizeof *fmu);
    if (fuzz_version == 2)
        fmu->c = fmi2Instantiate(name, fmi2CoSimulation, fuzz_model->guid, "file:///tmp", &CALLBACKS2, fmi2False,
                                 logging ? fmi2True : fmi2False);
    else
        fmu->c = fmi3InstantiateCoSimulation(name, fuzz_model->guid, NULL, false, logging != 0, false, false, NULL, 0,
                                             NULL, logger3, NULL);
    return fmu->c != NULL;
}

static inline void fmu_free(Fmu *fmu)
{
    if (fuzz_version == 2)
        fmi2FreeInstance(fmu->c);
    else
        fmi3FreeInstance(fmu->c);
    fmu->c = NULL;
}

/* FMI 2.0: fmi2SetupExperiment; FMI 3.0: remembered for fmi3EnterInitializationMode (always OK). */
static inline int fmu_setup(Fmu *fmu, double start, int stop_defined, double stop)
{
    fmu->start = start;
    fmu->stop_defined = stop_defined;
    fmu->stop = stop;
    if (fuzz_version == 2) return fmi2SetupExperiment(fmu->c, fmi2False, 0.0, start, stop_defined, stop);
    return 0;
}

static inline int fmu_enter(Fmu *fmu)
{
    if (fuzz_version == 2) return fmi2EnterInitializationMode(fmu->c);
    return fmi3EnterInitializationMode(fmu->c, false, 0.0, fmu->start, fmu->stop_defined != 0, fmu->stop);
}

static inline int fmu_exit(Fmu *fmu)
{
    return fuzz_version == 2 ? (int)fmi2ExitInitializationMode(fmu->c) : (int)fmi3ExitInitializationMode(fmu->c);
}

static inline int fmu_terminate(Fmu *fmu)
{
    return fuzz_version == 2 ? (int)fmi2Terminate(fmu->c) : (int)fmi3Terminate(fmu->c);
}

static inline int fmu_reset(Fmu *fmu)
{
    fmu->start = 0.0;
    fmu->stop_defined = 0;
    return fuzz_version == 2 ? (int)fmi2Reset(fmu->c) : (int)fmi3Reset(fmu->c);
}

static inline int fmu_get_real(Fmu *fmu, unsigned vr, double *value)
{
    if (fuzz_version == 2) return fmi2GetReal(fmu->c, &vr, 1, value);
    return fmi3GetFloat64(fmu->c, &vr, 1, value, 1);
}

static inline int fmu_set_real(Fmu *fmu, unsigned vr, double value)
{
    if (fuzz_version == 2) return fmi2SetReal(fmu->c, &vr, 1, &value);
    return fmi3SetFloat64(fmu->c, &vr, 1, &value, 1);
}

static inline int fmu_get_int(Fmu *fmu, VariableType type, unsigned vr, int *value)
{
    if (fuzz_version == 2)
        return type == TYPE_BOOLEAN ? fmi2GetBoolean(fmu->c, &vr, 1, value) : fmi2GetInteger(fmu->c, &vr, 1, value);
    if (type == TYPE_INTEGER) return fmi3GetInt32(fmu->c, &vr, 1, value, 1);
    fmi3Boolean flag = false;
    const int status = fmi3GetBoolean(fmu->c, &vr, 1, &flag, 1);
    *value = flag;
    return status;
}

static inline int fmu_set_int(Fmu *fmu, VariableType type, unsigned vr, int value)
{
    if (fuzz_version == 2)
        return type == TYPE_BOOLEAN ? fmi2SetBoolean(fmu->c, &vr, 1, &value) : fmi2SetInteger(fmu->c, &vr, 1, &value);
    if (type == TYPE_INTEGER) return fmi3SetInt32(fmu->c, &vr, 1, &value, 1);
    const fmi3Boolean flag = value != 0;
    return fmi3SetBoolean(fmu->c, &vr, 1, &flag, 1);
}

/* doStep; *terminate is the FMU's request to end (fmi2Terminated / terminateSimulation). */
static inline int fmu_do_step(Fmu *fmu, double t, double h, int *terminate)
{
    if (fuzz_version == 2) {
        const int status = fmi2DoStep(fmu->c, t, h, fmi2True);
        fmi2Boolean flag = fmi2False;
        if (status == fmi2Discard && fmi2GetBooleanStatus(fmu->c, fmi2Terminated, &flag) != fmi2OK)
            FAIL("fmi2GetBooleanStatus(fmi2Terminated) after a discard");
        *terminate = flag;
        return status;
    }
    fmi3Boolean event = true, end = false, early = true;
    double last = NAN;
    const int status = fmi3DoStep(fmu->c, t, h, true, &event, &end, &early, &last);
    if (event || early || isnan(last)) FAIL("fmi3DoStep: event %d, early return %d, last time %g", event, early, last);
    *terminate = end;
    return status;
}

static inline int fmu_get_state(Fmu *fmu, void **state)
{
    return fuzz_version == 2 ? (int)fmi2GetFMUstate(fmu->c, state) : (int)fmi3GetFMUState(fmu->c, state);
}

static inline int fmu_set_state(Fmu *fmu, void *state)
{
    return fuzz_version == 2 ? (int)fmi2SetFMUstate(fmu->c, state) : (int)fmi3SetFMUState(fmu->c, state);
}

static inline int fmu_free_state(Fmu *fmu, void **state)
{
    return fuzz_version == 2 ? (int)fmi2FreeFMUstate(fmu->c, state) : (int)fmi3FreeFMUState(fmu->c, state);
}

static inline int fmu_serialized_size(Fmu *fmu, void *state, size_t *size)
{
    return fuzz_version == 2 ? (int)fmi2SerializedFMUstateSize(fmu->c, state, size)
                             : (int)fmi3SerializedFMUStateSize(fmu->c, state, size);
}

static inline int fmu_serialize(Fmu *fmu, void *state, uint8_t *bytes, size_t size)
{
    return fuzz_version == 2 ? (int)fmi2SerializeFMUstate(fmu->c, state, (fmi2Byte *)bytes, size)
                             : (int)fmi3SerializeFMUState(fmu->c, state, bytes, size);
}

static inline int fmu_deserialize(Fmu *fmu, const uint8_t *bytes, size_t size, void **state)
{
    return fuzz_version == 2 ? (int)fmi2DeSerializeFMUstate(fmu->c, (const fmi2Byte *)bytes, size, state)
                             : (int)fmi3DeserializeFMUState(fmu->c, bytes, size, state);
}

/* Statuses, the same numbers in both versions. */
enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3 };

/* Picks the model and the FMI version from the first two bytes. */
static inline void choose_model(Bytes *b)
{
    fuzz_model = MODELS[take_byte(b) % N_MODELS];
    fuzz_version = take_byte(b) % 2 ? 3 : 2;
}

/* Every Real output is finite (an FMU returns none other with OK). */
static inline void check_outputs_finite(Fmu *fmu, const char *after)
{
    for (size_t i = 0; i < fuzz_model->n_variables; i++) {
        const Variable *v = &fuzz_model->variables[i];
        if (v->causality != CAUSALITY_OUTPUT || v->type != TYPE_REAL) continue;
        double value = NAN;
        if (fmu_get_real(fmu, v->value_reference, &value) != OK) FAIL("get %s after %s", v->name, after);
        if (!isfinite(value)) FAIL("output %s = %g after %s returned OK", v->name, value, after);
    }
}

/* Every variable reads its start value (after instantiation and after reset). */
static inline void check_start_values(Fmu *fmu, const char *after)
{
    for (size_t i = 0; i < fuzz_model->n_variables; i++) {
        const Variable *v = &fuzz_model->variables[i];
        if (v->type == TYPE_REAL) {
            double value = NAN;
            if (fmu_get_real(fmu, v->value_reference, &value) != OK || memcmp(&value, &v->start, sizeof value) != 0)
                FAIL("%s = %.17g after %s, start %.17g", v->name, value, after, v->start);
        } else {
            int value = -1;
            if (fmu_get_int(fmu, v->type, v->value_reference, &value) != OK || value != (int)v->start)
                FAIL("%s = %d after %s, start %d", v->name, value, after, (int)v->start);
        }
    }
}

#endif
