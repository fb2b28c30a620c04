/* Sampled-data sliding-mode force control for the step it is called with (design = 1): the C twin
 * of ehsfmu.models.sampled_control (equations in sampled_control.c and the Python module). */
#ifndef EHSFMU_SAMPLED_CONTROL_H
#define EHSFMU_SAMPLED_CONTROL_H

#include <stddef.h>

#include "model.h"
#include "parameters.h"

/* The longest measurement_delay (the field's range): the force estimator keeps that many inputs, plus one. */
#define SAMPLED_MAX_DELAY 16
/* ESTIMATOR_CAP of the Python module: the force estimator's bandwidth at most this over the feedback period. */
#define ESTIMATOR_CAP 0.1
/* RICCATI_ITERATIONS of the Python module: iterations of the discrete Riccati equation at most. */
#define RICCATI_ITERATIONS 200000

/* Right-hand side of the reference model's deviation delta = f - y_d (value, two derivatives): a triple
 * pole at -pole (Python's start_transient_rhs; its time argument, unused there, is left out). */
void start_transient_rhs(const double deviation[3], double pole, double derivative[3]);

/* (M, T, averaging) of the feedback for the communication step `step`: samples per feedback period in
 * *samples (an integer, as a double: it may exceed every C integer type), the period [s] in *period, whether
 * the two-tap average runs in *averaging. Fails as Python's math and math.floor() do (see the C file). */
ModelStatus feedback_schedule(double step, const ControllerParameters *p, double *samples, double *period,
                              int *averaging, char *message, size_t size);

/* The averaged feedback over sample `within` (0 .. M-1) of a feedback period of `samples` samples: the
 * ramp from v_{j-1} to v_j at the middle of the sample (held_feedback of the Python module). */
double held_feedback(double latest, double previous, double within, double samples);

/* (beta1, beta2, Gamma, lambda) of the surface and the reaching law for the feedback period `period`
 * into gains[4]. */
void implicit_gains(double period, const ControllerParameters *p, double gains[4]);

/* s_{j+1} of the implicit Euler step of ds/dt = -Gamma s - rho sgn(s). */
double implicit_reaching(double s, double period, double Gamma, double rho);

/* k_v(F) = g2 / (1 + g1) [N/(s V)] into *value; fails as coupling_gains does. */
ModelStatus slow_gain(double force, const ActuatorParameters *nominal, double *value, char *message, size_t size);

/* System input u_ff inverting the nominal model (and a modelled valve) along model = (f, f', f'', f''')
 * into *u. */
ModelStatus feedforward(const double model[4], const ControllerParameters *p, double *u, char *message,
                        size_t size);

/* The newest sample and its three derivatives from the last four samples (newest first) into out[4]:
 * Newton's backward differences. */
ModelStatus backward_derivatives(const double samples[4], double step, double out[4], char *message, size_t size);

/* Whether the design is told a sensor other than a perfect one (sensor_noise > 0 or measurement_delay > 0). */
int told_sensor(const ControllerParameters *p);

/* omega_f [rad/s] of the force estimator into *bandwidth: (6 D / (sigma sqrt(h)))^(2/7) capped at
 * ESTIMATOR_CAP / T (the cap alone when sensor_noise = 0); fails as feedback_schedule and Python do. */
ModelStatus estimator_bandwidth(double step, const ControllerParameters *p, double *bandwidth, char *message,
                                size_t size);

/* (k_F, k_b, k_c) of the force estimator into gains[3]: the steady-state Kalman gains from the discrete Riccati
 * equation iterated as in the Python module. */
void estimator_gains(double step, double bandwidth, double gains[3]);

/* implicit_gains with the surface's pole no faster than the estimator's `bandwidth`, into gains[4]. */
void estimator_limited_gains(double period, double bandwidth, const ControllerParameters *p, double gains[4]);

/* The warning an FMU logs when `step` lies outside the range where the selected form was shown to hold
 * (Python's step_warning): 1 with the text in warning[size], 0 (warning untouched) when there is none. */
int step_warning(double step, const ControllerParameters *p, char *warning, size_t size);

/* The state of the sampled-data controller (Python's SampledHOSMC, attribute for attribute): the
 * observer's estimate (xhat of (8) or qhat of (34) by p->observer) and its gains, the held voltage, the
 * surface (lambda^2 s_j, the FMU's s), the held system input, the held measurement sample, the number
 * of samples taken, the communication step (0 until the first advance), the three previous F_ref
 * samples (newest first), whether a derivative input has been non-zero, the reference model's
 * deviation from the reference (value, two derivatives), the error sums (sigma1, sigma2), the held
 * feedback v_j and the last unaveraged one, the limit flag of the held voltage (+1 above, -1 below), and the
 * force estimator of a told sensor: its gains (k_F, k_b, k_c; set by the first advance), its estimate
 * (F, b, c) at the reading's instant, the slow model's force rates k_v u of the last measurement_delay + 1
 * samples (newest first; the rest zero) and the force estimate now (the measured force without a told
 * sensor). */
typedef struct {
    double estimate[3];
    double gains[3];
    double v_in;
    double s;
    double u_applied;
    double measurement;
    long long samples;
    double step;
    double history[3];
    int derivatives_seen;
    double deviation[3];
    double sums[2];
    double feedback;
    double previous_feedback;
    int limited;
    double estimator[3];
    double filtered[3];
    double rates[SAMPLED_MAX_DELAY + 1];
    double force_estimate;
} SampledHOSMC;

/* SampledHOSMC(params): the gains of the observer chosen in p->observer (p->eps > 0), then
 * sampled_hosmc_reset. Cannot fail today (as the Python constructor); a status for the harness's
 * initialization path all the same. */
ModelStatus sampled_hosmc_build(SampledHOSMC *c, const ControllerParameters *p, char *message, size_t size);

/* The initial estimate from xhat*_0, everything else at zero but the measurement (xhat1_0). */
void sampled_hosmc_reset(SampledHOSMC *c, const ControllerParameters *p);

/* (Fhat, dFhat/dt, Fhhat) of the observer into x[3]. */
void sampled_hosmc_state_estimate(const SampledHOSMC *c, const ControllerParameters *p, double x[3]);

/* The reference and its derivatives as p->reference_derivatives selects into out[4] (Python's
 * SampledHOSMC._reference); seen: a derivative input has been non-zero, this sample included. */
ModelStatus sampled_hosmc_reference(const SampledHOSMC *c, const ControllerParameters *p, const double reference[4],
                                    int seen, double out[4], char *message, size_t size);

/* ((F, b, c) at the reading's instant into filtered[3], F now into *force): the estimator's update with `reading`,
 * then its prediction over the delay with the inputs applied since (Python's SampledHOSMC._estimate). */
void sampled_hosmc_estimate(const SampledHOSMC *c, const ControllerParameters *p, double reading, double filtered[3],
                            double *force);

/* (v_j, sums after the period, lambda^2 s_j) of the implicit law at a feedback instant (Python's
 * SampledHOSMC._feedback) into *v, sums[2], *s. */
ModelStatus sampled_hosmc_feedback(const SampledHOSMC *c, const ControllerParameters *p, double error, double force,
                                   double *v, double sums[2], double *s, char *message, size_t size);

/* Samples the measured force and the reference; holds and returns the valve voltage in *v_in. Everything
 * is computed first and stored at the end: on failure the controller is left as it was. */
ModelStatus sampled_hosmc_sample(SampledHOSMC *c, const ControllerParameters *p, double measured_force,
                                 const double reference[4], double *v_in, char *message, size_t size);

/* Integrates the reference model and the observer over `step` (RK4, sub-steps of at most p->max_step)
 * with the held sample and input; the first call fixes the communication step. On failure the
 * controller is left as it was. */
ModelStatus sampled_hosmc_advance(SampledHOSMC *c, const ControllerParameters *p, double step, char *message,
                                  size_t size);

#endif
