/* Industrial PI force loop with output limit and anti-windup: the C twin of ehsfmu.models.pi_control. */
#ifndef EHSFMU_PI_CONTROL_H
#define EHSFMU_PI_CONTROL_H

#include <stddef.h>

#include "model.h"
#include "parameters.h"
#include "signals.h"

/* The state of ehsfmu.models.pi_control.PIForceController (its parameters are passed to each call). */
typedef struct {
    double integral; /* I_k [V] */
    double error;    /* sampled force error e_k = y_d - y [N] */
    double v_in;     /* held valve voltage [V] */
    int limited;     /* +1 / -1 while the output sits at +Vmax / -Vmax, else 0 */
    double filtered;           /* y_f,k: the filtered reading of the last sample [N] */
    double filtered_before;    /* y_f,k-1: the filtered reading the next sample starts from [N] */
    double filter_coefficient; /* a_k = exp(-2 pi fc h_k) of the step before the next sample */
    int started;               /* 1 once a step has passed: the next sample filters */
} PIForceController;

/* PIForceController.reset: integrator, error, voltage, limit flag and filter state to zero. */
void pi_controller_reset(PIForceController *c);

/* PIForceController._voltage: sat(Kp e + I) into *v_in, the limit flag (+1, -1 or 0) returned. */
int pi_controller_voltage(const PIParameters *p, double integral, double error, double *v_in);

/* PIForceController._filtered: y_f,k of the reading (the reading itself without a filter or
 * before the first step). */
double pi_controller_filtered(const PIForceController *c, const PIParameters *p, double measured_force);

/* PIForceController.sample: samples the error, holds and returns the voltage. */
double pi_controller_sample(PIForceController *c, const PIParameters *p, double measured_force,
                            const double reference[4]);

/* PIForceController.advance: conditional integration of the held error over `step` [s], and the
 * filter's state and coefficient for the next sample. */
void pi_controller_advance(PIForceController *c, const PIParameters *p, double step);

/* FMU PIController (ehsfmu.fmi.adapter.SampledController; outputs Vin, e, integral). */
typedef struct {
    PIControllerSignals io;
    PIParameters params;
    PIForceController controller;
} PIControllerInstance;

ModelStatus PIController_initialize(PIControllerInstance *m, double start_time, char *message, size_t size);
ModelStatus PIController_step(PIControllerInstance *m, double time, double step_size, char *message, size_t size);

#endif
