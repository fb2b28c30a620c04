/* Sliding-mode force law (22)/(37) on the high-gain observer's estimate and the HOSMC
 * sampled-data controller: the C twin of ehsfmu.models.control. */
#ifndef EHSFMU_CONTROL_H
#define EHSFMU_CONTROL_H

#include <stddef.h>

#include "model.h"
#include "parameters.h"
#include "sampled_control.h"
#include "signals.h"

/* The switching term w(s) of the law chosen in p->switching: 0 linear (16), 1 sign (15), 2 saturation. */
double switching_term(double s, const ControllerParameters *p);

/* Law (22) on the coordinates (10) z = (z1, z2, z3) (Python's control._law): system input *u and
 * surface *s (13); MODEL_DISCARD with the plant's message where g1, g2 do not exist at z1. */
ModelStatus sliding_mode_law(double z1, double z2, double z3, const double reference[4],
                             const ControllerParameters *p, double *u, double *s, char *message, size_t size);

/* Law (22) on the estimate xhat = (F, dF/dt, Fh) of observer (8), reference (yd, yd', yd'', yd''') */
ModelStatus sliding_mode_control(const double xhat[3], const double reference[4], const ControllerParameters *p,
                                 double *u, double *s, char *message, size_t size);

/* Law (37) on the chain estimate qhat of observer (34): law (22) with z = qhat */
ModelStatus sliding_mode_control_q(const double qhat[3], const double reference[4], const ControllerParameters *p,
                                   double *u, double *s, char *message, size_t size);

/* The reference dt later, by its third-order Taylor expansion, into predicted[4] */
void predict_reference(const double reference[4], double dt, double predicted[4]);

/* Valve voltage for system input u by the sign of the estimated force rate, clipped to
 * +-Vmax when p->saturate_output is set */
double valve_voltage(double u, double rate_estimate, const ControllerParameters *p);

/* The observer's estimate in the plant coordinates (F, dF/dt, Fh) into x[3] */
void estimate_in_x(const double estimate[3], const ControllerParameters *p, double x[3]);

/* ---- the disturbance-rejecting variants (p->disturbance_rejection 1, 2) ---- */

/* (c2, c1, c0) of the stiffness-matched surface into gains[3] (Python's surface_gains). */
ModelStatus surface_gains(const ControllerParameters *p, double gains[3], char *message, size_t size);

/* Third derivative of the reference model (value and two derivatives in model[3]) that follows the
 * reference with a triple pole at -a. */
double model_jerk(const double model[3], const double reference[4], double a);

/* The variants' law on the chain estimate z (Python's robust_law): system input *u and surface *s. */
ModelStatus robust_law(const double z[3], const double model[3], const double reference[4], double y, double sigma,
                       double disturbance, const double surface[3], const ControllerParameters *p, double *u,
                       double *s, char *message, size_t size);

/* The state of the sampled-data controller HOSMC (Python's ehsfmu.models.control.HOSMC):
 * the observer's estimate (xhat of (8) or qhat of (34) by p->observer), its gains, the held
 * voltage, surface and system input, the last step and the held measurement sample; then the
 * variants' state: the disturbance estimate, the integral of the surface, the reference model,
 * the last sampled reference, the last measured error of the reference model, the surface gains,
 * the extended observer's gains, the limit flag of the held voltage and whether the observer
 * still has to be integrated over the last step (interpolated measurement). */
typedef struct {
    double estimate[3];
    double gains[3];
    double v_in;
    double s;
    double u_applied;
    double last_step;
    double measurement;
    double disturbance;
    double sigma;
    double model[3];
    double reference[4];
    double error;
    double surface[3];
    double eso_gains[4];
    int limited;
    int pending;
} HOSMC;

/* HOSMC(params): the gains of the observer chosen in p->observer (p->eps > 0), of the variant's
 * surface and extended observer, then hosmc_reset; fails as the Python constructor does. */
ModelStatus hosmc_build(HOSMC *c, const ControllerParameters *p, char *message, size_t size);

/* The initial estimate from xhat*_0, everything held at zero, the measurement at xhat1_0 */
void hosmc_reset(HOSMC *c, const ControllerParameters *p);

/* (Fhat, dFhat/dt, Fhhat) of the current estimate into x[3] */
void hosmc_state_estimate(const HOSMC *c, const ControllerParameters *p, double x[3]);

/* Samples the measured force and the reference and evaluates the law (at the half-step
 * prediction with p->sampling_compensation); holds and returns the valve voltage in *v_in. */
ModelStatus hosmc_sample(HOSMC *c, const ControllerParameters *p, double measured_force, const double reference[4],
                         double *v_in, char *message, size_t size);

/* Integrates the observer over `step` (RK4, sub-steps of at most p->max_step) with the held
 * input and measurement sample; on failure the estimate is left as it was. */
ModelStatus hosmc_advance(HOSMC *c, const ControllerParameters *p, double step, char *message, size_t size);

/* FMU HOSMCController (ehsfmu.fmi.adapter.SampledController around the model that params.design selects,
 * ehsfmu.models.sampled_control.controller_model): HOSMC (design 0) in `controller`, SampledHOSMC
 * (design 1) in `sampled`; the other member stays as the harness zeroed it. */
typedef struct {
    HOSMCControllerSignals io;
    ControllerParameters params;
    HOSMC controller;
    SampledHOSMC sampled;
} HOSMCControllerInstance;

ModelStatus HOSMCController_initialize(HOSMCControllerInstance *m, double start_time, char *message, size_t size);
/* 1 with the warning in message[size] when step_size lies outside the range where the selected form
 * (params.design, params.disturbance_rejection) was shown to hold (step_warning of sampled_control.h). */
int HOSMCController_step_warning(const HOSMCControllerInstance *m, double step_size, char *message, size_t size);

ModelStatus HOSMCController_step(HOSMCControllerInstance *m, double time, double step_size, char *message,
                                 size_t size);

#endif
