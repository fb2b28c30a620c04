/* The FMI-free core of the harness (see instance.h for the rules it keeps). */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const CATEGORIES[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                         "logStatusFatal"};

void instance_log(Instance *instance, Status status, const char *format, ...)
{
    if (instance->log == NULL || (status == STATUS_OK && !instance->debug_logging)) return;
    char text[2 * FAILURE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* FMI lets importers read a message as a printf format: a literal % is written %% */
    char escaped[4 * FAILURE_SIZE];
    size_t j = 0;
    for (size_t i = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    instance->log(instance->log_environment, instance->name, status, CATEGORIES[status], escaped);
}

static void *value_of(const Instance *instance, const Variable *variable)
{
    return instance->data + variable->offset;
}

static void set_start_values(Instance *instance)
{
    memset(instance->data, 0, instance->model->instance_size);
    for (size_t i = 0; i < instance->model->n_variables; i++) {
        const Variable *variable = &instance->model->variables[i];
        if (variable->type == TYPE_REAL)
            *(double *)value_of(instance, variable) = variable->start;
        else
            *(int *)value_of(instance, variable) = (int)variable->start;
    }
}

void instance_reset(Instance *instance)
{
    set_start_values(instance);
    instance->initial_outputs_current = 0;
    instance->progress.phase = PHASE_INSTANTIATED;
    instance->progress.parameters_fixed = 0;
    instance->progress.initialization_failed = 0;
    instance->progress.time = 0.0;
    instance->progress.last_successful_time = 0.0;
    instance->progress.stop_defined = 0;
    instance->progress.stop_time = 0.0;
    snprintf(instance->progress.failure, FAILURE_SIZE, "not initialized");
    instance->discarded = 0;
    instance->terminate_requested = 0;
    instance->step_warned = 0;
}

int instance_name_valid(const char *name)
{
    if (name == NULL) return 0;
    for (; *name != '\0'; name++)
        if (*name != ' ' && *name != '\t' && *name != '\n' && *name != '\r' && *name != '\v' && *name != '\f')
            return 1;
    return 0;
}

Instance *instance_new(const ModelDescriptor *model, const char *name, LogFunction log, void *environment,
                       int logging_on)
{
    Instance *instance = calloc(1, sizeof *instance);
    if (instance == NULL) return NULL;
    instance->model = model;
    instance->log = log;
    instance->log_environment = environment;
    instance->debug_logging = logging_on;
    instance->name = malloc(strlen(name) + 1);
    instance->data = calloc(1, model->instance_size);
    instance->backup = calloc(1, model->instance_size);
    instance->scratch = calloc(1, model->instance_size);
    if (instance->name == NULL || instance->data == NULL || instance->backup == NULL || instance->scratch == NULL) {
        instance_free(instance);
        return NULL;
    }
    strcpy(instance->name, name);
    instance_reset(instance);
    return instance;
}

void instance_free(Instance *instance)
{
    if (instance == NULL) return;
    /* FMI: fmi2FreeInstance frees all memory the FMU allocated, states the importer kept included */
    while (instance->states != NULL) {
        StateNode *next = instance->states->next;
        free(instance->states);
        instance->states = next;
    }
    free(instance->name);
    free(instance->data);
    free(instance->backup);
    free(instance->scratch);
    free(instance);
}

Status instance_setup(Instance *instance, double start_time, int stop_defined, double stop_time)
{
    char a[32], b[32];
    if (!isfinite(start_time)) {
        instance_log(instance, STATUS_ERROR, "start time = %s is invalid: allowed range finite",
                     repr_double(start_time, a));
        return STATUS_ERROR;
    }
    if (stop_defined && !(isfinite(stop_time) && stop_time >= start_time)) {
        instance_log(instance, STATUS_ERROR, "stop time = %s is invalid: allowed range >= start time = %s, finite",
                     repr_double(stop_time, a), repr_double(start_time, b));
        return STATUS_ERROR;
    }
    instance->progress.time = start_time;
    instance->progress.last_successful_time = start_time;
    instance->progress.stop_defined = stop_defined != 0;
    instance->progress.stop_time = stop_defined ? stop_time : 0.0;
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *instance)
{
    instance->progress.phase = PHASE_INITIALIZATION;
    instance->initial_outputs_current = 0;
    return STATUS_OK;
}

/* The check of ehsfmu.models.parameters.validate for one parameter of the instance struct `data`; 0 and a
 * message if out of range. */
static int in_range(const unsigned char *data, const Variable *variable, char *message, size_t size)
{
    char text[32];
    if (variable->type == TYPE_BOOLEAN) return 1;
    const void *place = data + variable->offset;
    if (variable->type == TYPE_INTEGER && variable->choices != NULL) {
        const int value = *(const int *)place;
        for (int k = 0; k < variable->n_choices; k++)
            if (variable->choices[k] == value) return 1;
        snprintf(message, size, "%s = %d is invalid: allowed %s", variable->name, value, variable->allowed);
        return 0;
    }
    const double value = variable->type == TYPE_REAL ? *(const double *)place : (double)*(const int *)place;
    int bad = isnan(value) || (variable->finite && isinf(value));
    if (variable->has_low) bad = bad || (variable->low_open ? value <= variable->low : value < variable->low);
    if (variable->has_high) bad = bad || value > variable->high;
    if (!bad) return 1;
    if (variable->type == TYPE_REAL)
        snprintf(message, size, "%s = %s is invalid: allowed range %s", variable->name, repr_double(value, text),
                 variable->allowed);
    else
        snprintf(message, size, "%s = %d is invalid: allowed range %s", variable->name, (int)value,
                 variable->allowed);
    return 0;
}

/* 1 if every Real output of the instance struct `data` is finite; else 0 and the message. */
static int outputs_finite(const Instance *instance, const unsigned char *data, double time, char *message,
                          size_t size)
{
    for (size_t i = 0; i < instance->model->n_variables; i++) {
        const Variable *variable = &instance->model->variables[i];
        if (variable->causality != CAUSALITY_OUTPUT || variable->type != TYPE_REAL) continue;
        const double value = *(const double *)(data + variable->offset);
        if (!isfinite(value)) {
            char a[32], b[32];
            snprintf(message, size, "output %s = %s is not finite at t = %s s (a numerical overflow)",
                     variable->name, repr_double(value, a), repr_double(time, b));
            return 0;
        }
    }
    return 1;
}

static Status fail_initialization(Instance *instance)
{
    instance->progress.initialization_failed = 1;
    snprintf(instance->progress.failure, FAILURE_SIZE, "%s", instance->message);
    instance_log(instance, STATUS_ERROR, "%s", instance->progress.failure);
    return STATUS_ERROR;
}

/* What the end of initialization does to the instance struct `data` (the instance's own, or a copy in
 * initialization mode): every parameter checked against its range, the model's initialization (its own
 * checks, its state, its outputs at the FMU's time), every output finite. 0 and the message in
 * instance->message if a check fails; `data` is then partly initialized. */
static int initialize_data(Instance *instance, unsigned char *data)
{
    const ModelDescriptor *model = instance->model;
    for (size_t i = 0; i < model->n_variables; i++) {
        const Variable *variable = &model->variables[i];
        if (variable->causality == CAUSALITY_PARAMETER &&
            !in_range(data, variable, instance->message, sizeof instance->message))
            return 0;
    }
    instance->message[0] = '\0';
    return model->initialize(data, instance->progress.time, instance->message, sizeof instance->message) ==
               MODEL_OK &&
           outputs_finite(instance, data, instance->progress.time, instance->message, sizeof instance->message);
}

Status instance_exit_initialization(Instance *instance)
{
    const ModelDescriptor *model = instance->model;
    instance->progress.phase = PHASE_STEPPING;
    instance->progress.parameters_fixed = 1;
    instance->initial_outputs_current = 0;
    memcpy(instance->backup, instance->data, model->instance_size);
    if (!initialize_data(instance, instance->data)) {
        memcpy(instance->data, instance->backup, model->instance_size);
        return fail_initialization(instance);
    }
    return STATUS_OK;
}

/* The instance struct whose outputs a get returns (see instance.h): in initialization mode a copy of the
 * instance initialized as the end of initialization would (made again only after a change), else the
 * instance itself. NULL, with the message logged, when that initialization fails. */
static const unsigned char *outputs_of(Instance *instance)
{
    if (instance->progress.phase != PHASE_INITIALIZATION) return instance->data;
    if (!instance->initial_outputs_current) {
        memcpy(instance->scratch, instance->data, instance->model->instance_size);
        if (!initialize_data(instance, instance->scratch)) {
            instance_log(instance, STATUS_ERROR, "the outputs cannot be computed in initialization mode: %s",
                         instance->message);
            return NULL;
        }
        instance->initial_outputs_current = 1;
    }
    return instance->scratch;
}

Status instance_terminate(Instance *instance)
{
    instance->terminate_requested = 0;
    instance->progress.phase = PHASE_TERMINATED;
    return STATUS_OK;
}

/* The checks of FmuVariables.begin_step; 0 (and the message logged) to refuse the step. */
static int step_allowed(Instance *instance, double time, double step_size)
{
    char a[32], b[32];
    const Progress *progress = &instance->progress;
    if (progress->phase == PHASE_TERMINATED) {
        instance_log(instance, STATUS_ERROR, "doStep is not allowed when the FMU is terminated");
        return 0;
    }
    if (progress->phase != PHASE_STEPPING || progress->initialization_failed) {
        instance_log(instance, STATUS_ERROR, "cannot step: initialization failed: %s", progress->failure);
        return 0;
    }
    if (!(step_size > 0.0 && isfinite(step_size))) {
        instance_log(instance, STATUS_ERROR, "communication step size = %s is invalid: allowed range > 0, finite",
                     repr_double(step_size, a));
        return 0;
    }
    if (!(fabs(time - progress->time) <= 1e-9 * fmax(1.0, fabs(progress->time)))) {
        instance_log(instance, STATUS_ERROR, "doStep at t = %s s, but the FMU is at t = %s s", repr_double(time, a),
                     repr_double(progress->time, b));
        return 0;
    }
    const double end = time + step_size;
    if (!isfinite(end)) {
        instance_log(instance, STATUS_ERROR, "doStep from t = %s s by %s s ends at t = %s s: allowed range finite",
                     repr_double(time, a), repr_double(step_size, b), end > 0 ? "inf" : "-inf");
        return 0;
    }
    if (progress->stop_defined && end > progress->stop_time + 1e-9 * fmax(1.0, fabs(progress->stop_time))) {
        instance_log(instance, STATUS_ERROR, "doStep to t = %s s is past the stop time %s s the importer defined",
                     repr_double(end, a), repr_double(progress->stop_time, b));
        return 0;
    }
    for (size_t i = 0; i < instance->model->n_variables; i++) {
        const Variable *variable = &instance->model->variables[i];
        if (variable->causality != CAUSALITY_INPUT) continue;
        const double value = *(const double *)value_of(instance, variable);
        if (!isfinite(value)) {
            instance_log(instance, STATUS_ERROR, "input %s = %s is invalid: allowed range finite", variable->name,
                         repr_double(value, a));
            return 0;
        }
    }
    /* the models are deterministic: the same step from the same instance data fails again (a discard
       leaves the FMU's time where it was, so every step allowed here starts where the discarded one did) */
    if (instance->discarded && step_size >= instance->discarded_step &&
        memcmp(instance->data, instance->backup, instance->model->instance_size) == 0) {
        instance_log(instance, STATUS_ERROR,
                     "doStep from t = %s s by %s s repeats a discarded step from the same state: the model cannot "
                     "continue from here (a shorter step, other inputs or an earlier FMU state may)",
                     repr_double(time, a), repr_double(step_size, b));
        return 0;
    }
    return 1;
}

Status instance_do_step(Instance *instance, double time, double step_size)
{
    if (!step_allowed(instance, time, step_size)) return STATUS_ERROR;
    const size_t size = instance->model->instance_size;
    memcpy(instance->backup, instance->data, size);
    instance->message[0] = '\0';
    ModelStatus status =
        instance->model->step(instance->data, time, step_size, instance->message, sizeof instance->message);
    /* an output that is not finite is a numerical failure of the step, never returned with OK */
    if (status == MODEL_OK &&
        !outputs_finite(instance, instance->data, time + step_size, instance->message, sizeof instance->message))
        status = MODEL_DISCARD;
    if (status != MODEL_OK) {
        /* nothing of the step is kept: the importer may retry from the step's start */
        memcpy(instance->data, instance->backup, size);
        instance->progress.last_successful_time = instance->progress.time;
        instance->discarded = status == MODEL_DISCARD;
        instance->discarded_step = step_size;
        instance->terminate_requested = status == MODEL_DISCARD;
        instance_log(instance, status == MODEL_DISCARD ? STATUS_DISCARD : STATUS_ERROR, "%s", instance->message);
        return status == MODEL_DISCARD ? STATUS_DISCARD : STATUS_ERROR;
    }
    instance->discarded = 0;
    instance->terminate_requested = 0;
    instance->progress.time = time + step_size;
    instance->progress.last_successful_time = instance->progress.time;
    if (!instance->step_warned && instance->model->step_warning != NULL &&
        instance->model->step_warning(instance->data, step_size, instance->message, sizeof instance->message)) {
        /* once: a host at its own fixed step would otherwise hear it every step */
        instance->step_warned = 1;
        instance_log(instance, STATUS_WARNING, "%s", instance->message);
        return STATUS_WARNING;
    }
    return STATUS_OK;
}

static const Variable *lookup(Instance *instance, unsigned int reference, VariableType type)
{
    static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean"};
    if (reference >= instance->model->n_variables) {
        instance_log(instance, STATUS_ERROR, "no variable has value reference %u", reference);
        return NULL;
    }
    const Variable *variable = &instance->model->variables[reference];
    if (variable->type != type) {
        instance_log(instance, STATUS_ERROR, "variable %s (value reference %u) is %s, not %s", variable->name,
                     reference, TYPE_NAMES[variable->type], TYPE_NAMES[type]);
        return NULL;
    }
    return variable;
}

/* Whether `variable` may be set now; logs why not. */
static int settable(Instance *instance, const Variable *variable, const char *value, const char *current)
{
    if (variable->causality == CAUSALITY_OUTPUT) {
        instance_log(instance, STATUS_ERROR, "variable %s is an output: it cannot be set", variable->name);
        return 0;
    }
    if (variable->causality == CAUSALITY_PARAMETER && instance->progress.parameters_fixed) {
        instance_log(instance, STATUS_ERROR,
                     "parameter %s is fixed: it cannot change after initialization (value %s ignored, %s stays %s)",
                     variable->name, value, variable->name, current);
        return 0;
    }
    return 1;
}

/* The instance struct that holds the value of `variable` now; `outputs` caches outputs_of for one call. */
static const unsigned char *holder_of(Instance *instance, const Variable *variable, const unsigned char **outputs)
{
    if (variable->causality != CAUSALITY_OUTPUT) return instance->data;
    if (*outputs == NULL) *outputs = outputs_of(instance);
    return *outputs;
}

Status instance_get_real(Instance *instance, const unsigned int references[], size_t n, double values[])
{
    const unsigned char *outputs = NULL;
    for (size_t i = 0; i < n; i++) {
        const Variable *variable = lookup(instance, references[i], TYPE_REAL);
        if (variable == NULL) return STATUS_ERROR;
        const unsigned char *holder = holder_of(instance, variable, &outputs);
        if (holder == NULL) return STATUS_ERROR;
        values[i] = *(const double *)(holder + variable->offset);
    }
    return STATUS_OK;
}

Status instance_set_real(Instance *instance, const unsigned int references[], size_t n, const double values[])
{
    Status status = STATUS_OK;
    instance->initial_outputs_current = 0;
    for (size_t i = 0; i < n; i++) {
        const Variable *variable = lookup(instance, references[i], TYPE_REAL);
        if (variable == NULL) return STATUS_ERROR;
        double *place = value_of(instance, variable);
        char value[32], current[32];
        if (variable->causality != CAUSALITY_INPUT &&
            !settable(instance, variable, repr_double(values[i], value), repr_double(*place, current))) {
            status = STATUS_ERROR;
            continue;
        }
        *place = values[i];
    }
    return status;
}

static const char *int_text(VariableType type, int value, char buffer[32])
{
    if (type == TYPE_BOOLEAN) return strcpy(buffer, value ? "True" : "False");
    snprintf(buffer, 32, "%d", value);
    return buffer;
}

Status instance_get_int(Instance *instance, VariableType type, const unsigned int references[], size_t n,
                        int values[])
{
    const unsigned char *outputs = NULL;
    for (size_t i = 0; i < n; i++) {
        const Variable *variable = lookup(instance, references[i], type);
        if (variable == NULL) return STATUS_ERROR;
        const unsigned char *holder = holder_of(instance, variable, &outputs);
        if (holder == NULL) return STATUS_ERROR;
        values[i] = *(const int *)(holder + variable->offset);
    }
    return STATUS_OK;
}

Status instance_set_int(Instance *instance, VariableType type, const unsigned int references[], size_t n,
                        const int values[])
{
    Status status = STATUS_OK;
    instance->initial_outputs_current = 0;
    for (size_t i = 0; i < n; i++) {
        const Variable *variable = lookup(instance, references[i], type);
        if (variable == NULL) return STATUS_ERROR;
        int *place = value_of(instance, variable);
        const int value = type == TYPE_BOOLEAN ? values[i] != 0 : values[i];
        char text[32], current[32];
        if (!settable(instance, variable, int_text(type, value, text), int_text(type, *place, current))) {
            status = STATUS_ERROR;
            continue;
        }
        *place = value;
    }
    return status;
}

/* ---- FMU states ---- */

static size_t state_size(const Instance *instance)
{
    return sizeof(Progress) + instance->model->instance_size;
}

/* The node of `state` if this instance made it, else NULL (and the message). */
static StateNode *owned_state(Instance *instance, const void *state, const char *function)
{
    if (state == NULL) {
        instance_log(instance, STATUS_ERROR, "%s: no state given", function);
        return NULL;
    }
    for (StateNode *node = instance->states; node != NULL; node = node->next)
        if (node == state) return node;
    instance_log(instance, STATUS_ERROR, "%s: the state given is not an FMU state of this instance of %s", function,
                 instance->model->identifier);
    return NULL;
}

/* A new state in the instance's list, or NULL (and the message) when out of memory. */
static StateNode *new_state(Instance *instance, const char *function)
{
    StateNode *node = malloc(sizeof(StateNode) + instance->model->instance_size);
    if (node == NULL) {
        instance_log(instance, STATUS_ERROR, "%s: out of memory", function);
        return NULL;
    }
    node->next = instance->states;
    instance->states = node;
    return node;
}

Status instance_get_state(Instance *instance, void **state, const char *function)
{
    StateNode *node = *state == NULL ? new_state(instance, function) : owned_state(instance, *state, function);
    if (node == NULL) return STATUS_ERROR;
    node->progress = instance->progress;
    memcpy(node->data, instance->data, instance->model->instance_size);
    *state = node;
    return STATUS_OK;
}

Status instance_set_state(Instance *instance, const void *state, const char *function)
{
    const StateNode *node = owned_state(instance, state, function);
    if (node == NULL) return STATUS_ERROR;
    instance->progress = node->progress;
    memcpy(instance->data, node->data, instance->model->instance_size);
    instance->initial_outputs_current = 0;
    instance->terminate_requested = 0;
    return STATUS_OK;
}

Status instance_free_state(Instance *instance, void **state, const char *function)
{
    if (*state == NULL) return STATUS_OK; /* FMI: freeing a NULL state does nothing */
    for (StateNode **link = &instance->states; *link != NULL; link = &(*link)->next) {
        if (*link == *state) {
            StateNode *node = *link;
            *link = node->next;
            free(node);
            *state = NULL;
            return STATUS_OK;
        }
    }
    owned_state(instance, *state, function); /* logs why */
    return STATUS_ERROR;
}

/* Serialized: "ehsfmu-state 1", the model's GUID, the state's size, the state (the life cycle, then
 * the model's instance struct). The GUID changes with the variables; a state from another build of the
 * same variables is accepted only with the same size. */
#define SERIAL_MAGIC "ehsfmu-state 1"
#define SERIAL_GUID_SIZE 64
#define SERIAL_HEADER_SIZE (sizeof SERIAL_MAGIC + SERIAL_GUID_SIZE + sizeof(unsigned long))

size_t instance_serialized_size(const Instance *instance)
{
    return SERIAL_HEADER_SIZE + state_size(instance);
}

Status instance_serialize(Instance *instance, const void *state, unsigned char *bytes, size_t size,
                          const char *function)
{
    const unsigned long length = (unsigned long)state_size(instance);
    const StateNode *node = owned_state(instance, state, function);
    if (node == NULL) return STATUS_ERROR;
    if (bytes == NULL || size < instance_serialized_size(instance)) {
        instance_log(instance, STATUS_ERROR, "%s: %lu bytes given, %lu needed", function, (unsigned long)size,
                     (unsigned long)instance_serialized_size(instance));
        return STATUS_ERROR;
    }
    memset(bytes, 0, sizeof SERIAL_MAGIC + SERIAL_GUID_SIZE);
    memcpy(bytes, SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    bytes += sizeof SERIAL_MAGIC;
    strncpy((char *)bytes, instance->model->guid, SERIAL_GUID_SIZE - 1);
    bytes += SERIAL_GUID_SIZE;
    memcpy(bytes, &length, sizeof length);
    bytes += sizeof length;
    memcpy(bytes, &node->progress, sizeof(Progress));
    memcpy(bytes + sizeof(Progress), node->data, instance->model->instance_size);
    return STATUS_OK;
}

/* 1 if `progress` is a life cycle the harness can be in; logs why not. */
static int valid_progress(Instance *instance, const Progress *progress)
{
    if (!(progress->phase >= PHASE_INSTANTIATED && progress->phase <= PHASE_TERMINATED) ||
        (progress->parameters_fixed != 0 && progress->parameters_fixed != 1) ||
        progress->parameters_fixed != (progress->phase >= PHASE_STEPPING) ||
        (progress->initialization_failed != 0 && progress->initialization_failed != 1) ||
        (progress->stop_defined != 0 && progress->stop_defined != 1) || !isfinite(progress->time) ||
        !isfinite(progress->last_successful_time) ||
        (progress->stop_defined && !(isfinite(progress->stop_time) && progress->stop_time >= progress->time -
                                     1e-9 * fmax(1.0, fabs(progress->stop_time)))) ||
        memchr(progress->failure, '\0', sizeof progress->failure) == NULL) {
        instance_log(instance, STATUS_ERROR, "the serialized FMU state of %s is damaged (its life cycle is invalid)",
                     instance->model->identifier);
        return 0;
    }
    return 1;
}

/* 1 if the model's instance struct `data` (with life cycle `progress`) is one the harness could have
 * made: Booleans 0 or 1; after a successful initialization, every parameter in its range, the model's
 * own checks passed (its initialization, run on a copy) and every output finite. Logs why not. */
static int valid_model_data(Instance *instance, const Progress *progress, const unsigned char *data)
{
    const ModelDescriptor *model = instance->model;
    memcpy(instance->scratch, data, model->instance_size); /* aligned, and the bytes may be anywhere */
    instance->initial_outputs_current = 0;                 /* the copy of initialization mode is gone */
    for (size_t i = 0; i < model->n_variables; i++) {
        const Variable *variable = &model->variables[i];
        if (variable->type != TYPE_BOOLEAN) continue;
        const int value = *(const int *)(instance->scratch + variable->offset);
        if (value != 0 && value != 1) {
            instance_log(instance, STATUS_ERROR,
                         "the serialized FMU state of %s is damaged: Boolean %s = %d (allowed 0 or 1)",
                         model->identifier, variable->name, value);
            return 0;
        }
    }
    if (!progress->parameters_fixed || progress->initialization_failed) return 1;
    for (size_t i = 0; i < model->n_variables; i++) {
        const Variable *variable = &model->variables[i];
        if (variable->causality == CAUSALITY_PARAMETER &&
            !in_range(instance->scratch, variable, instance->message, sizeof instance->message)) {
            instance_log(instance, STATUS_ERROR, "the serialized FMU state of %s is damaged: %s", model->identifier,
                         instance->message);
            return 0;
        }
    }
    /* the model's own checks are those of its initialization: run it on the copy with the inputs at their
     * start values (the importer may have set any finite inputs since the state was made) */
    const int finite = outputs_finite(instance, instance->scratch, progress->time, instance->message,
                                      sizeof instance->message);
    for (size_t i = 0; finite && i < model->n_variables; i++) {
        const Variable *variable = &model->variables[i];
        if (variable->causality == CAUSALITY_INPUT) *(double *)(instance->scratch + variable->offset) = variable->start;
    }
    if (!finite ||
        model->initialize(instance->scratch, progress->time, instance->message, sizeof instance->message) !=
            MODEL_OK) {
        instance_log(instance, STATUS_ERROR, "the serialized FMU state of %s is damaged: %s", model->identifier,
                     instance->message);
        return 0;
    }
    return 1;
}

/* 1 if `bytes` are a serialized state of this model with a valid life cycle and model data; logs why not. */
static int valid_serial(Instance *instance, const unsigned char *bytes, size_t size)
{
    const size_t expected = instance_serialized_size(instance);
    unsigned long recorded = 0;
    char guid[SERIAL_GUID_SIZE] = {0}; /* the header exactly as instance_serialize writes it */
    strncpy(guid, instance->model->guid, SERIAL_GUID_SIZE - 1);
    if (size != expected || memcmp(bytes, SERIAL_MAGIC, sizeof SERIAL_MAGIC) != 0 ||
        memcmp(bytes + sizeof SERIAL_MAGIC, guid, SERIAL_GUID_SIZE) != 0) {
        instance_log(instance, STATUS_ERROR, "the serialized FMU state (%lu bytes) is not a state of %s %s",
                     (unsigned long)size, instance->model->identifier, instance->model->guid);
        return 0;
    }
    memcpy(&recorded, bytes + sizeof SERIAL_MAGIC + SERIAL_GUID_SIZE, sizeof recorded);
    if (recorded != state_size(instance)) {
        instance_log(instance, STATUS_ERROR, "the serialized FMU state has %lu bytes of state, %s has %lu",
                     recorded, instance->model->identifier, (unsigned long)state_size(instance));
        return 0;
    }
    /* a damaged life cycle would index tables by its phase, damaged model data step to NaN or hang */
    Progress progress;
    memcpy(&progress, bytes + SERIAL_HEADER_SIZE, sizeof progress);
    return valid_progress(instance, &progress) &&
           valid_model_data(instance, &progress, bytes + SERIAL_HEADER_SIZE + sizeof(Progress));
}

Status instance_deserialize(Instance *instance, const unsigned char *bytes, size_t size, void **state)
{
    if (bytes == NULL || !valid_serial(instance, bytes, size)) return STATUS_ERROR;
    StateNode *node = *state == NULL ? new_state(instance, "deserializing an FMU state")
                                     : owned_state(instance, *state, "deserializing an FMU state");
    if (node == NULL) return STATUS_ERROR;
    memcpy(&node->progress, bytes + SERIAL_HEADER_SIZE, sizeof(Progress));
    memcpy(node->data, bytes + SERIAL_HEADER_SIZE + sizeof(Progress), instance->model->instance_size);
    *state = node;
    return STATUS_OK;
}
