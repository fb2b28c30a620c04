/* Fuzz target: arbitrary sequences of FMI calls with arbitrary values and value references.
 *
 * Bytes: model, FMI version, then one call per opcode byte with its arguments. The target
 * keeps the life cycle the standard defines and checks the FMU against it:
 * - a call returns OK only in a phase where it is allowed (set a parameter before the end of
 *   initialization, an input until terminate, terminate once after initialization, ...);
 * - a value set with OK reads back the same (bit for bit; Booleans as 0/1);
 * - an unknown value reference or a wrong type is an Error, never a crash;
 * - after a doStep with OK every output is finite and the FMU is at the step's end; a discarded
 *   step comes with the FMU's request to end, and its retry from the same state is an Error;
 * - reset restores every start value; FMU states restore what they saved, also through their
 *   serialized form;
 * - in initialization mode a get of an output computes it from the inputs and parameters set:
 *   an Error where they are invalid (a parameter out of range), else a finite value.
 */
#include "fuzz_common.h"

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED } Phase_;

typedef struct {
    Phase_ phase;
    int failed;        /* initialization failed */
    double time;
    int stop_defined;  /* no step may end after the stop time */
    double stop;
} Expected;

#define SLOTS 2
#define MAX_VARIABLES 256

/* The Real variables' values and the statuses of their gets (an output in initialization mode may be
 * refused), to compare a restored state with the saved one. */
static void read_reals(Fmu *fmu, double values[MAX_VARIABLES], int statuses[MAX_VARIABLES])
{
    for (size_t i = 0; i < fuzz_model->n_variables && i < MAX_VARIABLES; i++) {
        values[i] = 0.0;
        statuses[i] = OK;
        if (fuzz_model->variables[i].type == TYPE_REAL) statuses[i] = fmu_get_real(fmu, (unsigned)i, &values[i]);
        if (statuses[i] != OK) values[i] = 0.0; /* no value to compare */
    }
}

static void check_reals(Fmu *fmu, const double values[MAX_VARIABLES], const int statuses[MAX_VARIABLES],
                        const char *after)
{
    double now[MAX_VARIABLES];
    int now_statuses[MAX_VARIABLES];
    read_reals(fmu, now, now_statuses);
    for (size_t i = 0; i < fuzz_model->n_variables && i < MAX_VARIABLES; i++) {
        if (fuzz_model->variables[i].type != TYPE_REAL) continue;
        if (now_statuses[i] != statuses[i])
            FAIL("get %s returned %d after %s, %d when saved", fuzz_model->variables[i].name, now_statuses[i],
                 after, statuses[i]);
        if (memcmp(&now[i], &values[i], sizeof now[i]) != 0)
            FAIL("%s = %.17g after %s, saved %.17g", fuzz_model->variables[i].name, now[i], after, values[i]);
    }
}

static const Variable *pick_variable(Bytes *b, unsigned *reference)
{
    const uint8_t selector = take_byte(b);
    if (selector >= 240) { /* an arbitrary reference, mostly unknown */
        *reference = take_u32(b);
        return *reference < fuzz_model->n_variables ? &fuzz_model->variables[*reference] : NULL;
    }
    *reference = selector % fuzz_model->n_variables;
    return &fuzz_model->variables[*reference];
}

static int set_allowed(const Variable *v, const Expected *e)
{
    if (v->causality == CAUSALITY_OUTPUT || e->phase == TERMINATED) return 0;
    if (v->causality == CAUSALITY_PARAMETER) return e->phase == INSTANTIATED || e->phase == INITIALIZATION;
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Bytes b = {data, size};
    choose_model(&b);
    Fmu fmu;
    if (!fmu_instantiate(&fmu, "fuzz", take_byte(&b) & 1)) FAIL("instantiation with a good name and GUID failed");
    check_start_values(&fmu, "instantiation");
    Expected e = {INSTANTIATED, 0, 0.0, 0, 0.0};
    void *states[SLOTS] = {NULL, NULL};
    Expected saved[SLOTS];
    static double saved_values[SLOTS][MAX_VARIABLES];
    static int saved_statuses[SLOTS][MAX_VARIABLES];
    int discarded = 0;
    double discarded_step = 0.0;
    for (int calls = 0; calls < 64 && b.size > 0; calls++) {
        const uint8_t op = take_byte(&b) % 12;
        int status, terminate = 0;
        unsigned vr;
        const Variable *v;
        switch (op) {
        case 0: { /* setup */
            const double start = take_double(&b, 0.0);
            const int stop_defined = take_byte(&b) & 1;
            const double stop = take_double(&b, 1.0);
            status = fmu_setup(&fmu, start, stop_defined, stop);
            const int good = isfinite(start) && (!stop_defined || (isfinite(stop) && stop >= start));
            if (fuzz_version == 2 && status == OK && !(e.phase == INSTANTIATED && good))
                FAIL("fmi2SetupExperiment(%g, %d, %g) OK in phase %d", start, stop_defined, stop, e.phase);
            if (fuzz_version == 2 && status == OK) {
                e.time = start;
                e.stop_defined = stop_defined;
                e.stop = stop;
            }
            break;
        }
        case 1:
            status = fmu_enter(&fmu);
            if (status == OK && e.phase != INSTANTIATED) FAIL("enter initialization OK in phase %d", e.phase);
            if (status == OK) e.phase = INITIALIZATION;
            if (status == OK && fuzz_version == 3) {
                e.time = fmu.start;
                e.stop_defined = fmu.stop_defined;
                e.stop = fmu.stop;
            }
            break;
        case 2:
            status = fmu_exit(&fmu);
            if (e.phase != INITIALIZATION) {
                if (status == OK) FAIL("exit initialization OK in phase %d", e.phase);
                break;
            }
            if (status == OK) check_outputs_finite(&fmu, "initialization");
            e.phase = STEPPING;
            e.failed = status != OK;
            discarded = 0;
            break;
        case 3:
            status = fmu_terminate(&fmu);
            if ((status == OK) != (e.phase == STEPPING)) FAIL("terminate returned %d in phase %d", status, e.phase);
            if (status == OK) e.phase = TERMINATED;
            break;
        case 4:
            if (fmu_reset(&fmu) != OK) FAIL("reset refused");
            e.phase = INSTANTIATED;
            e.failed = 0;
            e.time = 0.0;
            e.stop_defined = 0;
            discarded = 0;
            check_start_values(&fmu, "reset");
            break;
        case 5: case 6: { /* set, then read back */
            v = pick_variable(&b, &vr);
            if (v == NULL || v->type == TYPE_REAL) {
                const double value = take_double(&b, v != NULL ? v->start : 0.0);
                status = fmu_set_real(&fmu, vr, value);
                if (v == NULL || v->type != TYPE_REAL || !set_allowed(v, &e)) {
                    if (status == OK) FAIL("set real of reference %u OK (phase %d)", vr, e.phase);
                    break;
                }
                if (status != OK) FAIL("set %s = %g refused in phase %d: %s", v->name, value, e.phase, last_message);
                double back = 0.0;
                if (fmu_get_real(&fmu, vr, &back) != OK || memcmp(&back, &value, sizeof back) != 0)
                    FAIL("%s set to %.17g reads %.17g", v->name, value, back);
            } else {
                const int value = (int)take_u32(&b);
                status = fmu_set_int(&fmu, v->type, vr, value);
                if (!set_allowed(v, &e)) {
                    if (status == OK) FAIL("set %s OK in phase %d", v->name, e.phase);
                    break;
                }
                if (status != OK) FAIL("set %s = %d refused in phase %d: %s", v->name, value, e.phase, last_message);
                int back = -1;
                const int wanted = v->type == TYPE_BOOLEAN ? value != 0 : value;
                if (fmu_get_int(&fmu, v->type, vr, &back) != OK || back != wanted)
                    FAIL("%s set to %d reads %d", v->name, value, back);
            }
            if (v->causality == CAUSALITY_INPUT) discarded = 0;
            break;
        }
        case 7: { /* get with a type that may be wrong */
            v = pick_variable(&b, &vr);
            const VariableType type = (VariableType)(take_byte(&b) % 3);
            double real;
            int integer;
            status = type == TYPE_REAL ? fmu_get_real(&fmu, vr, &real) : fmu_get_int(&fmu, type, vr, &integer);
            const int time = fuzz_version == 3 && vr == fuzz_model->n_variables && type == TYPE_REAL;
            const int computed = e.phase == INITIALIZATION && v != NULL && v->type == type &&
                                 v->causality == CAUSALITY_OUTPUT; /* may be refused: see the top */
            if ((status == OK) != (time || (v != NULL && v->type == type)) && !(computed && status == ERROR))
                FAIL("get of reference %u as type %d returned %d", vr, type, status);
            if (computed && status == OK && type == TYPE_REAL && !isfinite(real))
                FAIL("output %s = %g in initialization mode returned OK", v->name, real);
            break;
        }
        case 8: case 9: { /* doStep */
            const uint8_t kind = take_byte(&b);
            const double t = kind < 200 ? e.time : take_double(&b, e.time);
            const double h = kind < 100 ? 1e-4 : take_double(&b, 1e-4);
            status = fmu_do_step(&fmu, t, h, &terminate);
            /* a warning (the controller's step outside the range its form was shown for) is a step taken */
            if (status == OK || status == WARNING) {
                if (e.phase != STEPPING || e.failed) FAIL("doStep OK in phase %d (failed %d)", e.phase, e.failed);
                if (!(h > 0.0 && isfinite(t + h))) FAIL("doStep(%g, %g) OK", t, h);
                if (e.stop_defined && t + h > e.stop + 1e-9 * fmax(1.0, fabs(e.stop)))
                    FAIL("doStep to %.17g OK past the stop time %.17g", t + h, e.stop);
                check_outputs_finite(&fmu, "doStep");
                e.time = t + h;
                discarded = 0;
            } else if (status == DISCARD) {
                if (!terminate) FAIL("a discarded step without the request to end");
                if (discarded && h >= discarded_step) FAIL("the retry of a discarded step was discarded again");
                discarded = 1;
                discarded_step = h;
            } else if (status != ERROR) {
                FAIL("doStep returned %d", status);
            }
            break;
        }
        case 10: { /* save a state, or restore one */
            const int slot = take_byte(&b) % SLOTS;
            if (take_byte(&b) & 1 || states[slot] == NULL) {
                if (fmu_get_state(&fmu, &states[slot]) != OK) FAIL("get state refused: %s", last_message);
                saved[slot] = e;
                read_reals(&fmu, saved_values[slot], saved_statuses[slot]);
            } else {
                if (fmu_set_state(&fmu, states[slot]) != OK) FAIL("set state refused: %s", last_message);
                e = saved[slot];
                discarded = 0;
                check_reals(&fmu, saved_values[slot], saved_statuses[slot], "restoring a state");
            }
            break;
        }
        default: { /* a saved state through its serialized form, then free it */
            const int slot = take_byte(&b) % SLOTS;
            if (states[slot] == NULL) break;
            size_t length = 0;
            if (fmu_serialized_size(&fmu, states[slot], &length) != OK || length == 0) FAIL("serialized size");
            uint8_t *bytes = malloc(length);
            if (fmu_serialize(&fmu, states[slot], bytes, length) != OK) FAIL("serialize: %s", last_message);
            void *copy = NULL;
            if (fmu_deserialize(&fmu, bytes, length, &copy) != OK)
                FAIL("its own serialized state refused: %s", last_message);
            free(bytes);
            if (fmu_free_state(&fmu, &states[slot]) != OK || states[slot] != NULL) FAIL("free state");
            states[slot] = copy;
            if (fmu_set_state(&fmu, copy) != OK) FAIL("set a deserialized state: %s", last_message);
            check_reals(&fmu, saved_values[slot], saved_statuses[slot], "restoring a deserialized state");
            e = saved[slot];
            discarded = 0;
            break;
        }
        }
    }
    /* states left for fmi2FreeInstance to free (a leak otherwise, which LeakSanitizer reports) */
    if (states[0] != NULL && (take_byte(&b) & 1)) fmu_free_state(&fmu, &states[0]);
    fmu_free(&fmu);
    return 0;
}
