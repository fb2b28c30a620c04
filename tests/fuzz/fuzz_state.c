/* Fuzz target: FMU-state deserialization from arbitrary bytes.
 *
 * Bytes: model, FMI version, a mode byte, then either the whole serialized state (mode even)
 * or edits of a real one (mode odd: the state of an instance after initialization and a few
 * steps, serialized, then bytes XORed at offsets the input gives, so that the header passes
 * and the life cycle and model data are what is fuzzed). Checks:
 * - a state that is accepted can be set, and then a doStep returns OK only with finite outputs,
 *   within the sub-step bound (a hang is a timeout, which libFuzzer reports);
 * - a state that is refused says why (a log message) and leaves the instance as it was;
 * - the serialization of an accepted state reads back to the same bytes.
 */
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Bytes b = {data, size};
    choose_model(&b);
    const uint8_t mode = take_byte(&b);
    Fmu fmu;
    if (!fmu_instantiate(&fmu, "fuzz", 0)) FAIL("instantiation failed");
    fmu_setup(&fmu, 0.0, 0, 0.0);
    if (fmu_enter(&fmu) != OK || fmu_exit(&fmu) != OK) FAIL("default initialization failed: %s", last_message);
    int terminate;
    for (int k = 0; k < (mode >> 1) % 4; k++)
        if (fmu_do_step(&fmu, k * 1e-4, 1e-4, &terminate) != OK) FAIL("default step failed: %s", last_message);
    void *state = NULL;
    if (fmu_get_state(&fmu, &state) != OK) FAIL("get state");
    size_t length = 0;
    fmu_serialized_size(&fmu, state, &length);
    uint8_t *bytes;
    size_t n;
    if (mode & 1) {
        bytes = malloc(length);
        n = length;
        if (fmu_serialize(&fmu, state, bytes, length) != OK) FAIL("serialize");
        while (b.size >= 3) {
            const size_t at = (size_t)(take_byte(&b) << 8 | take_byte(&b)) % length;
            bytes[at] ^= take_byte(&b);
        }
    } else {
        n = b.size;
        bytes = malloc(n + 1); /* never NULL for an empty input */
        memcpy(bytes, b.data, n);
    }
    double before[256];
    const size_t checked = fuzz_model->n_variables < 256 ? fuzz_model->n_variables : 256;
    for (size_t i = 0; i < checked; i++)
        if (fuzz_model->variables[i].type == TYPE_REAL) fmu_get_real(&fmu, (unsigned)i, &before[i]);
    void *restored = NULL;
    last_message[0] = '\0';
    const int status = fmu_deserialize(&fmu, bytes, n, &restored);
    if (status == OK) {
        if (restored == NULL) FAIL("deserialized OK without a state");
        uint8_t *again = malloc(length);
        if (n != length || fmu_serialize(&fmu, restored, again, length) != OK || memcmp(again, bytes, n) != 0)
            FAIL("an accepted state does not serialize back to its bytes");
        free(again);
        if (fmu_set_state(&fmu, restored) != OK) FAIL("set an accepted state: %s", last_message);
        double t = NAN;
        if (fuzz_version == 3) {
            const unsigned time_reference = (unsigned)fuzz_model->n_variables;
            fmi3GetFloat64(fmu.c, &time_reference, 1, &t, 1);
        } else {
            fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &t);
        }
        if (fmu_do_step(&fmu, t, 1e-4, &terminate) == OK) check_outputs_finite(&fmu, "doStep from a deserialized state");
        fmu_terminate(&fmu);
    } else {
        if (status != ERROR) FAIL("deserialization returned %d", status);
        if (restored != NULL) FAIL("a refused deserialization made a state");
        if (last_message[0] == '\0') FAIL("a refused deserialization said nothing");
        for (size_t i = 0; i < checked; i++) {
            double now;
            if (fuzz_model->variables[i].type != TYPE_REAL) continue;
            fmu_get_real(&fmu, (unsigned)i, &now);
            if (memcmp(&now, &before[i], sizeof now) != 0) FAIL("a refused state changed %s", fuzz_model->variables[i].name);
        }
    }
    free(bytes);
    /* the states stay for fmi2FreeInstance to free (LeakSanitizer reports a leak otherwise) */
    fmu_free(&fmu);
    return 0;
}
