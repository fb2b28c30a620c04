/* The FMI-free core of the harness: one FMU instance of any model (see harness.h).
 *
 * Statuses are numbered as in FMI 2.0 and 3.0 (OK, Warning, Discard, Error, Fatal), so
 * fmi2.c and fmi3.c pass them through. Every rule below is the pythonfmu edition's
 * (ehsfmu.fmi.adapter with the status layer), with the same messages:
 *
 * - parameters may be set until initialization ends; later sets are refused (Error)
 *   and the value stays;
 * - at the end of initialization every parameter is checked against its range, then
 *   the model's own checks run; a failure is an Error now and at every later doStep;
 * - a doStep is refused (Error) for a step size that is not positive and finite, a
 *   start time that is not the FMU's time, an end time that is not finite or lies past
 *   the stop time the importer defined, a non-finite input; a numerical failure of the
 *   model, or an output that is not finite after it, is a Discard with the instance as
 *   it was at the step's start, and the FMU asks to end the simulation (fmi2Terminated,
 *   fmi3's terminateSimulation): the step cannot be taken from this state;
 * - a retry of a discarded step from the same state (same instance data, a step at least
 *   as long) would fail the same way (the models are deterministic): it is an Error, so a
 *   host that retries without end is stopped; a shorter step, other inputs or a restored
 *   FMU state are tried as usual;
 * - terminate is allowed once, after initialization (FMI 2.0's stepComplete and
 *   stepFailed states); an instance name must be a non-empty, non-blank string;
 * - FMU states are owned by the instance that made them: a state of another instance is
 *   refused, and freeing the instance frees the states the importer did not free;
 * - a deserialized state is checked like the life cycle it carries: Booleans 0 or 1 and,
 *   once initialized, every parameter in its range and the model's own checks
 *   (its initialization run on a copy);
 * - in initialization mode the outputs are those the end of initialization would give
 *   with the current inputs and parameters: a get of an output runs the parameters'
 *   range checks and the model's initialization on a copy of the instance (once after
 *   each change), so an importer may read them to set the inputs of other FMUs before
 *   any FMU leaves initialization; a failure there is an Error with the message the
 *   end of initialization would log;
 * - messages of status Warning and above always reach the logger, OK messages only
 *   with debug logging on.
 */
#ifndef EHSFMU_INSTANCE_H
#define EHSFMU_INSTANCE_H

#include <stddef.h>

#include "harness.h"

typedef enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3, STATUS_FATAL = 4 } Status;

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED } Phase;

/* The importer's logger, already adapted to the FMI version by fmi2.c / fmi3.c. */
typedef void (*LogFunction)(void *environment, const char *instance_name, Status status, const char *category,
                            const char *message);

#define FAILURE_SIZE 512

/* Everything of the life cycle that an FMU state must restore (plain data). */
typedef struct {
    Phase phase;
    int parameters_fixed;           /* initialization ended: parameters can no longer change */
    int initialization_failed;
    double time;                    /* the FMU's time: start time, then the end of the last step */
    double last_successful_time;    /* end of the last step kept (start of a discarded one) */
    int stop_defined;               /* the importer defined a stop time: no step may end after it */
    double stop_time;
    char failure[FAILURE_SIZE];     /* why initialization failed ("not initialized" before) */
} Progress;

/* An FMU state: a node of the instance's list of states (freed with the instance). */
typedef struct StateNode {
    struct StateNode *next;
    Progress progress;
    unsigned char data[];           /* the model's instance struct */
} StateNode;

typedef struct {
    const ModelDescriptor *model;
    char *name;
    LogFunction log;
    void *log_environment;
    int debug_logging;
    Progress progress;
    unsigned char *data;            /* the model's instance struct */
    unsigned char *backup;          /* the instance at the start of the current step */
    unsigned char *scratch;         /* a copy of a deserialized instance, to check it, or of the instance in
                                       initialization mode, initialized to give its outputs */
    int initial_outputs_current;    /* scratch holds the initialized copy of the instance's current data */
    int discarded;                  /* the last step was discarded; data equals backup since */
    int step_warned;                /* the model's step warning was logged since initialization */
    double discarded_step;          /* its step size */
    int terminate_requested;        /* the last step was discarded: the FMU asks to end */
    StateNode *states;              /* the FMU states made by this instance */
    char message[FAILURE_SIZE];     /* scratch for the model's messages */
} Instance;

Instance *instance_new(const ModelDescriptor *model, const char *name, LogFunction log, void *environment,
                       int logging_on);
void instance_free(Instance *instance);
void instance_reset(Instance *instance);
void instance_log(Instance *instance, Status status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* 0 (nothing allocated) for an instance name that is NULL, empty or blank. */
int instance_name_valid(const char *name);
Status instance_setup(Instance *instance, double start_time, int stop_defined, double stop_time);
Status instance_enter_initialization(Instance *instance);
Status instance_exit_initialization(Instance *instance);
Status instance_terminate(Instance *instance);
Status instance_do_step(Instance *instance, double time, double step_size);

/* Values of Integer and Boolean variables are ints here; fmi3.c converts its bools. */
Status instance_get_real(Instance *instance, const unsigned int references[], size_t n, double values[]);
Status instance_set_real(Instance *instance, const unsigned int references[], size_t n, const double values[]);
Status instance_get_int(Instance *instance, VariableType type, const unsigned int references[], size_t n,
                        int values[]);
Status instance_set_int(Instance *instance, VariableType type, const unsigned int references[], size_t n,
                        const int values[]);

/* FMU states: a state is a StateNode of the instance's list (plain data after the link).
 * `function` names the FMI call in messages; a state not made by `instance` is refused. */
Status instance_get_state(Instance *instance, void **state, const char *function);  /* allocates if *state is NULL */
Status instance_set_state(Instance *instance, const void *state, const char *function);
Status instance_free_state(Instance *instance, void **state, const char *function);
/* Serialized form: a header naming the model, then the state. */
size_t instance_serialized_size(const Instance *instance);
Status instance_serialize(Instance *instance, const void *state, unsigned char *bytes, size_t size,
                          const char *function);
/* Checks the header and the life cycle; allocates *state if it is NULL. */
Status instance_deserialize(Instance *instance, const unsigned char *bytes, size_t size, void **state);

#endif
