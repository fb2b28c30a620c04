/* The FMI harness of the native edition: what it knows of a model, and its FMI-free core.
 *
 * A model is a ModelDescriptor (generated per FMU by ehsfmu.fmi.native_edition from
 * the same tables as the pythonfmu edition): its variables, the size of its instance
 * struct and its two functions (see models/model.h). The core below does everything
 * that is the same for every model and both FMI versions: the life cycle, getting and
 * setting variables, the range checks of the parameters, the checks of a step, the
 * FMU state and its serialization. fmi2.c and fmi3.c translate FMI calls into it.
 */
#ifndef EHSFMU_HARNESS_H
#define EHSFMU_HARNESS_H

#include <stddef.h>

#include "model.h"

typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN } VariableType;
typedef enum { CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_PARAMETER } Causality;

/* One variable; Real variables are doubles in the instance struct, Integer and Boolean ints. */
typedef struct {
    const char *name;
    unsigned int value_reference;
    VariableType type;
    Causality causality;
    size_t offset;          /* place of the value in the model's instance struct */
    double start;
    /* allowed range of a parameter (ehsfmu.models.parameters.validate) */
    int has_low;
    double low;
    int low_open;
    int has_high;
    double high;
    int finite;
    const int *choices;     /* allowed values of an Integer with choices, else NULL */
    int n_choices;
    const char *allowed;    /* the range in words (describe_range), for messages */
} Variable;

typedef struct {
    const char *identifier;
    const char *guid;
    size_t instance_size;
    const Variable *variables;
    size_t n_variables;
    /* At the end of initialization, and in initialization mode on a copy of the instance to give the outputs
     * a get asks for (instance.h): its result depends on the instance struct and start_time only. */
    ModelStatus (*initialize)(void *instance, double start_time, char *message, size_t size);
    ModelStatus (*step)(void *instance, double time, double step_size, char *message, size_t size);
    /* Optional (NULL: none): 1 with a message when the communication step lies outside the range the
     * model was shown to hold at; the harness logs it once per initialization, at the first such step. */
    int (*step_warning)(const void *instance, double step_size, char *message, size_t size);
} ModelDescriptor;

/* The model of this FMU binary (each FMU is compiled with one generated <Model>_model.c). */
extern const ModelDescriptor ehsfmu_model;

#endif
