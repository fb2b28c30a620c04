/* Fuzz target: odd instantiate arguments.
 *
 * Bytes: model, FMI version, flags, then the instance name, the GUID (or instantiation token)
 * and the resource location as strings cut from the input (NULL, empty, blank, the right GUID
 * with a byte changed, ...). Checks: an instance exists exactly when the name is non-empty and
 * not blank, the GUID is the model's, the type is co-simulation (FMI 2.0) and no event mode is
 * asked (FMI 3.0); a refused instantiation says why when there is a logger; an instance made
 * works: it reads its start values and steps through a default initialization.
 */
#include <ctype.h>

#include "fuzz_common.h"

/* A string from the input: NULL, or up to 64 bytes (NUL-terminated copy in buffer). */
static const char *take_string(Bytes *b, char buffer[65], const char *good)
{
    const uint8_t kind = take_byte(b);
    if (kind < 16) return NULL;
    if (kind < 128 && good != NULL) { /* the good string, perhaps with one byte changed */
        snprintf(buffer, 65, "%s", good);
        if (kind & 1) buffer[take_byte(b) % (strlen(buffer) + 1)] ^= (char)take_byte(b);
        return buffer;
    }
    size_t n = take_byte(b) % 65;
    if (n > b->size) n = b->size;
    memcpy(buffer, b->data, n);
    buffer[n] = '\0';
    b->data += n;
    b->size -= n;
    return buffer;
}

static int name_valid(const char *name)
{
    if (name == NULL) return 0;
    for (; *name; name++)
        if (!isspace((unsigned char)*name)) return 1;
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Bytes b = {data, size};
    choose_model(&b);
    const uint8_t flags = take_byte(&b);
    char name_buffer[65], guid_buffer[65], resource_buffer[65];
    const char *name = take_string(&b, name_buffer, "fuzz");
    const char *guid = take_string(&b, guid_buffer, fuzz_model->guid);
    const char *resource = take_string(&b, resource_buffer, "file:///tmp/resources");
    const int guid_valid = guid != NULL && strcmp(guid, fuzz_model->guid) == 0;
    last_message[0] = '\0';
    void *c;
    int expected;
    if (fuzz_version == 2) {
        const fmi2Type type = (flags & 3) == 3 ? (fmi2Type)take_byte(&b) : (flags & 1 ? fmi2ModelExchange : fmi2CoSimulation);
        const fmi2CallbackFunctions *callbacks = flags & 4 ? NULL : &CALLBACKS2;
        c = fmi2Instantiate(name, type, guid, resource, callbacks, (flags >> 3) & 1, (flags >> 4) & 1);
        expected = name_valid(name) && guid_valid && type == fmi2CoSimulation;
        if (c == NULL && callbacks != NULL && last_message[0] == '\0') FAIL("a refused instantiation said nothing");
    } else {
        const fmi3LogMessageCallback logger = flags & 4 ? NULL : logger3;
        const int event_mode = (flags >> 5) & 1;
        const fmi3ValueReference required[2] = {take_u32(&b), 0};
        c = fmi3InstantiateCoSimulation(name, guid, resource, (flags >> 3) & 1, (flags >> 4) & 1, event_mode,
                                        (flags >> 6) & 1, flags & 128 ? required : NULL, flags & 128 ? 2 : 0, NULL,
                                        logger, NULL);
        expected = name_valid(name) && guid_valid && !event_mode;
        if (c == NULL && logger != NULL && last_message[0] == '\0') FAIL("a refused instantiation said nothing");
        if (flags & 1) { /* the other interface types are refused */
            void *other = fmi3InstantiateModelExchange(name, guid, resource, false, false, NULL, logger);
            if (other != NULL) FAIL("model exchange instantiated");
        }
    }
    if ((c != NULL) != expected)
        FAIL("instantiate(\"%s\", guid %s) gave %p", name ? name : "(NULL)", guid_valid ? "good" : "bad", c);
    if (c == NULL) return 0;
    Fmu fmu = {c, 0.0, 0.0, 0};
    check_start_values(&fmu, "instantiation");
    fmu_setup(&fmu, 0.0, 1, 1e-3);
    if (fmu_enter(&fmu) != OK || fmu_exit(&fmu) != OK) FAIL("default initialization failed: %s", last_message);
    int terminate;
    if (fmu_do_step(&fmu, 0.0, 1e-4, &terminate) != OK) FAIL("default step failed: %s", last_message);
    if (fmu_do_step(&fmu, 1e-4, 1.0, &terminate) != ERROR) FAIL("a step past the stop time was not refused");
    fmu_free(&fmu);
    return 0;
}
