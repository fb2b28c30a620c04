/* Sliding-mode force law on the high-gain observer's estimate, eq. (10)-(22), its
 * uncertain-system form (32)-(37) and the sampled-data controller HOSMC:
 * ehsfmu.models.control in C.
 *
 * With the estimate xhat of observer (8), the coordinates (10) are
 *
 *     z1 = xhat1,   z2 = xhat2,   z3 = -(ks/m) xhat1 - (c/m) xhat2 + (ks/m) xhat3,
 *
 * the tracking errors e1 = yd - z1, e2 = yd' - z2, e3 = yd'' - z3, the sliding surface (13)
 *
 *     s = a^2 e1 + 2 a e2 + e3,
 *
 * and the law (22)
 *
 *     u = m / (ks g2(z1)) [a^2 e2 + 2 a e3 + yd''' + (ks/m)(1 + g1(z1)) z2 + (c/m) z3 + w(s)]
 *
 * so that ds/dt = -w(s) on the true state. Erratum (as the Python module): the paper
 * prints yd'' where the derivation (14) needs yd''', the derivative of e3 = yd'' - z3.
 * The switching term w (p->switching):
 *
 *     0 linear,     eq. (16): w = Gamma s
 *     1 sign,       eq. (15): w = Gamma_sw sign(s)
 *     2 saturation:           w = Gamma_sw sat(s / phi)   (boundary layer phi)
 *
 * Valve voltage from eq. (4): Vin = u/gamma when the estimated force rate xhat2 < 0,
 * Vin = u otherwise, optionally clipped to +-Vmax.
 *
 * Uncertain system, eq. (32)-(37): with observer = 1 the estimate is qhat of observer (34)
 * and the law (37) is (22) with z = qhat; in plant coordinates (eq. (32) inverted with
 * d1 = 0) xhat = (q1, q2, q1 + (m q3 + c q2)/ks).
 *
 * HOSMC, the sampled-data controller: at each sampling instant the law is evaluated on
 * the current estimate and the reference, the measured force is sampled, the voltage is
 * held over the step and the observer is integrated over the step (RK4, sub-steps of at
 * most max_step) with the held input and the held measurement sample. With
 * sampling_compensation (beyond the paper) the law is evaluated on the observer's
 * one-RK4-step prediction over half the last step (new sample, held input) and on the
 * reference's Taylor prediction at that time.
 *
 * Disturbance-rejecting variants (p->disturbance_rejection 1, 2; derivation and gains in the Python
 * module's docstring). Errors to a reference model f (value, two derivatives) that follows the
 * reference with a triple pole at -a,
 *
 *     f''' = yd''' + 3a (yd'' - f'') + 3a^2 (yd' - f') + a^3 (yd - f),   f(0) = z(0),
 *
 * e_i = f^(i-1) - z_i, on a stiffness-matched surface (c1 = omega_0^2 = (ks/m)(1 + g1(0))):
 *
 *     1 integral:  s = e3 + c2 e2 + c1 e1 + c0 sigma,  dsigma/dt = f - y (measured),
 *                  poles (p + lambda)(p^2 + 2 zeta Omega p + Omega^2),
 *                  Omega = sqrt(zeta^2 lambda^2 + c1) - zeta lambda,  c2 = lambda + 2 zeta Omega,  c0 = lambda Omega^2
 *     2 ESO:       s = e3 + c2 e2 + c1 e1,  c2 = 2 zeta omega_0,  observer (8)/(34) extended by dhat
 *
 *     u = (c1 e2 + c2 e3 + f''' + (ks/m)(1 + g1(z1)) z2 + (c/m) z3 + c0 (f - y) - dhat + w(s)) / ((ks/m) g2(z1))
 *
 * Sampled: the reference model by RK4 over each step with the reference Taylor-predicted from its
 * sample; with interpolate_measurement the observer is integrated over a step by the sample that
 * ends it, with the measurement interpolated linearly between the two samples (rk4_timed) and
 * sigma by the trapezoidal rule, otherwise as the paper's observer and sigma by the rectangle
 * rule; sigma is frozen while the held voltage sits at its limit and the error pushes further.
 * Every new value is computed first and stored at the end, so a failure leaves the state.
 *
 * The FMU HOSMCController runs the model that params.design selects (as the adapter's
 * ehsfmu.models.sampled_control.controller_model): HOSMC here for design 0, the sampled-data
 * design of sampled_control.c for design 1.
 *
 * Same order of operations as the Python module, term by term.
 */
#include "control.h"

#include <math.h>
#include <string.h>

#include "integrators.h"
#include "observers.h"
#include "plant.h"

/* w(s): eq. (16), eq. (15), or the boundary-layer saturation */
double switching_term(double s, const ControllerParameters *p)
{
    if (p->switching == 0) return p->Gamma * s;
    if (p->switching == 1) return p->switching_gain * (s > 0.0 ? 1.0 : (s < 0.0 ? -1.0 : 0.0));
    const double ratio = s / p->boundary_layer;
    return p->switching_gain * (ratio > 1.0 ? 1.0 : (ratio < -1.0 ? -1.0 : ratio));
}

/* Law (22) on z of (10); surface (13) */
ModelStatus sliding_mode_law(double z1, double z2, double z3, const double reference[4],
                             const ControllerParameters *p, double *u, double *s, char *message, size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const double r = reference[0], dr = reference[1], d2r = reference[2], d3r = reference[3];
    const double a = p->a;
    const double ks_m = nominal->ks / nominal->m;
    const double c_m = nominal->c / nominal->m;
    const double e2 = dr - z2;
    const double e3 = d2r - z3;
    const double surface = a * a * (r - z1) + 2.0 * a * e2 + e3;
    double g[2];
    ModelStatus status = coupling_gains(z1, nominal, g, message, size);
    if (status != MODEL_OK) return status;
    const double bracket = a * a * e2 + 2.0 * a * e3 + d3r + ks_m * (1.0 + g[0]) * z2 + c_m * z3
                           + switching_term(surface, p);
    *u = bracket / (ks_m * g[1]);
    *s = surface;
    return MODEL_OK;
}

/* Law (22): z3 of (10) from xhat, as (ks (x3 - x1) - c x2) / m */
ModelStatus sliding_mode_control(const double xhat[3], const double reference[4], const ControllerParameters *p,
                                 double *u, double *s, char *message, size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const double x1 = xhat[0], x2 = xhat[1], x3 = xhat[2];
    const double z3 = (nominal->ks * (x3 - x1) - nominal->c * x2) / nominal->m;
    return sliding_mode_law(x1, x2, z3, reference, p, u, s, message, size);
}

/* Law (37): law (22) with z = qhat */
ModelStatus sliding_mode_control_q(const double qhat[3], const double reference[4], const ControllerParameters *p,
                                   double *u, double *s, char *message, size_t size)
{
    return sliding_mode_law(qhat[0], qhat[1], qhat[2], reference, p, u, s, message, size);
}

void predict_reference(const double reference[4], double dt, double predicted[4])
{
    const double r = reference[0], dr = reference[1], d2r = reference[2], d3r = reference[3];
    predicted[0] = r + dt * (dr + 0.5 * dt * (d2r + dt * d3r / 3.0));
    predicted[1] = dr + dt * (d2r + 0.5 * dt * d3r);
    predicted[2] = d2r + dt * d3r;
    predicted[3] = d3r;
}

/* Vin from u by eq. (4): u/gamma when retracting */
double valve_voltage(double u, double rate_estimate, const ControllerParameters *p)
{
    const double v_in = rate_estimate < 0.0 ? u / actuator_gamma(&p->nominal) : u;
    if (p->saturate_output) {
        const double limit = p->Vmax;
        return v_in > limit ? limit : (v_in < -limit ? -limit : v_in);
    }
    return v_in;
}

/* xhat from qhat: eq. (32) inverted with d1 = 0 */
void estimate_in_x(const double estimate[3], const ControllerParameters *p, double x[3])
{
    if (p->observer == 0) {
        x[0] = estimate[0];
        x[1] = estimate[1];
        x[2] = estimate[2];
        return;
    }
    const ActuatorParameters *n = &p->nominal;
    const double q1 = estimate[0], q2 = estimate[1], q3 = estimate[2];
    x[0] = q1;
    x[1] = q2;
    x[2] = q1 + (n->m * q3 + n->c * q2) / n->ks;
}

/* ---- the disturbance-rejecting variants (disturbance_rejection 1, 2) ---- */

/* (c2, c1, c0): c1 = omega_0^2; integral surface (1): the pair's frequency from c1 = Omega^2 + 2 zeta Omega lambda */
ModelStatus surface_gains(const ControllerParameters *p, double gains[3], char *message, size_t size)
{
    double w0;
    ModelStatus status = oil_column_stiffness(&p->nominal, &w0, message, size);
    if (status != MODEL_OK) return status;
    const double zeta = p->surface_damping;
    if (p->disturbance_rejection == 1) {
        const double lam = p->integral_pole;
        const double omega = sqrt(zeta * zeta * lam * lam + w0) - zeta * lam;
        gains[0] = lam + 2.0 * zeta * omega;
        gains[1] = w0;
        gains[2] = lam * omega * omega;
    } else {
        gains[0] = 2.0 * zeta * sqrt(w0);
        gains[1] = w0;
        gains[2] = 0.0;
    }
    return MODEL_OK;
}

/* f''' = r''' + 3a (r'' - f'') + 3a^2 (r' - f') + a^3 (r - f) */
double model_jerk(const double model[3], const double reference[4], double a)
{
    const double f0 = model[0], f1 = model[1], f2 = model[2];
    const double r0 = reference[0], r1 = reference[1], r2 = reference[2], r3 = reference[3];
    return r3 + 3.0 * a * (r2 - f2) + 3.0 * a * a * (r1 - f1) + a * a * a * (r0 - f0);
}

/* Eq. (22) on the surface s = e3 + c2 e2 + c1 e1 + c0 sigma of the errors to the reference model */
ModelStatus robust_law(const double z[3], const double model[3], const double reference[4], double y, double sigma,
                       double disturbance, const double surface[3], const ControllerParameters *p, double *u,
                       double *s, char *message, size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const double z1 = z[0], z2 = z[1], z3 = z[2];
    const double ks_m = nominal->ks / nominal->m;
    const double c_m = nominal->c / nominal->m;
    const double c2 = surface[0], c1 = surface[1], c0 = surface[2];
    const double f0 = model[0], f1 = model[1], f2 = model[2];
    const double f3 = model_jerk(model, reference, p->a);
    const double e1 = f0 - z1;
    const double e2 = f1 - z2;
    const double e3 = f2 - z3;
    const double surface_value = e3 + c2 * e2 + c1 * e1 + c0 * sigma;
    double g[2];
    ModelStatus status = coupling_gains(z1, nominal, g, message, size);
    if (status != MODEL_OK) return status;
    const double bracket = c1 * e2 + c2 * e3 + f3 + ks_m * (1.0 + g[0]) * z2 + c_m * z3 + c0 * (f0 - y) - disturbance
                           + switching_term(surface_value, p);
    *u = bracket / (ks_m * g[1]);
    *s = surface_value;
    return MODEL_OK;
}

/* The observer of the variant: 0 (8), 1 (34), 2 (8) extended, 3 (34) extended */
static int observer_kind(const ControllerParameters *p)
{
    return (p->disturbance_rejection == 2 ? 2 : 0) + (p->observer == 0 ? 0 : 1);
}

static ModelStatus observer_rhs_of_kind(int kind, const double *x, double y, double u, const ActuatorParameters *p,
                                        const double *gains, double *dx, char *message, size_t size)
{
    switch (kind) {
    case 0: return high_gain_observer_rhs(x, y, u, p, gains, dx, message, size);
    case 1: return uncertain_observer_rhs(x, y, u, p, gains, dx, message, size);
    case 2: return extended_observer_rhs(x, y, u, p, gains, dx, message, size);
    default: return extended_uncertain_observer_rhs(x, y, u, p, gains, dx, message, size);
    }
}

/* The observer with the measurement y0 + slope t (Python's _interpolated) */
typedef struct {
    double y0;
    double slope;
    double u;
    const ActuatorParameters *p;
    const double *gains;
    int kind;
} InterpolatedInputs;

static ModelStatus interpolated_observer(double t, const double *x, double *dx, const void *args, char *message,
                                         size_t size)
{
    const InterpolatedInputs *in = (const InterpolatedInputs *)args;
    return observer_rhs_of_kind(in->kind, x, in->y0 + in->slope * t, in->u, in->p, in->gains, dx, message, size);
}

/* The reference model with the reference Taylor-predicted from its sample (Python's reference_model_rhs) */
typedef struct {
    const double *reference;
    double a;
} ReferenceModelInputs;

static ModelStatus reference_model_callback(double t, const double *model, double *dmodel, const void *args,
                                            char *message, size_t size)
{
    const ReferenceModelInputs *in = (const ReferenceModelInputs *)args;
    double predicted[4];
    (void)message;
    (void)size;
    predict_reference(in->reference, t, predicted);
    dmodel[0] = model[1];
    dmodel[1] = model[2];
    dmodel[2] = model_jerk(model, predicted, in->a);
    return MODEL_OK;
}

/* The observer with the held measurement (a RightHandSide of rk4_advance) */
static RightHandSide held_observer_of(const ControllerParameters *p)
{
    static const RightHandSide callbacks[4] = {high_gain_observer_callback, uncertain_observer_callback,
                                               extended_observer_callback, extended_uncertain_observer_callback};
    return callbacks[observer_kind(p)];
}

/* Chain coordinates (10) of the estimate (observer (8)), or the estimate itself (observer (34)) */
static void chain_of(const double *estimate, const ControllerParameters *p, double z[3])
{
    z[0] = estimate[0];
    z[1] = estimate[1];
    if (p->observer == 0) {
        const ActuatorParameters *n = &p->nominal;
        z[2] = (n->ks * (estimate[2] - estimate[0]) - n->c * estimate[1]) / n->m;
    } else {
        z[2] = estimate[2];
    }
}

static const double *observer_gains(const HOSMC *c, const ControllerParameters *p)
{
    return p->disturbance_rejection == 2 ? c->eso_gains : c->gains;
}

/* HOSMC._sample_robust: every new value computed first, stored at the end */
static ModelStatus sample_robust(HOSMC *c, const ControllerParameters *p, double measured_force,
                                 const double reference[4], double *v_in, char *message, size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const int integral = p->disturbance_rejection == 1, extended = p->disturbance_rejection == 2;
    const int states = extended ? 4 : 3;
    const double *gains = observer_gains(c, p);
    double observer[4] = {c->estimate[0], c->estimate[1], c->estimate[2], c->disturbance};
    double sigma = c->sigma;
    const double error = c->model[0] - measured_force;
    const double step = c->last_step;
    ModelStatus status;
    if (c->pending) {
        const InterpolatedInputs inputs = {c->measurement, (measured_force - c->measurement) / step, c->u_applied,
                                           nominal, gains, observer_kind(p)};
        int n;
        if ((status = rk4_substeps(step, p->max_step, &n, message, size)) != MODEL_OK) return status;
        status = rk4_timed(interpolated_observer, observer, states, step, n, &inputs, message, size);
        if (status != MODEL_OK) return status;
        const double increment = 0.5 * step * (c->error + error);
        if (integral && !((double)c->limited * increment > 0.0)) sigma = sigma + increment;
    }
    double at_observer[4] = {observer[0], observer[1], observer[2], observer[3]};
    double at_model[3] = {c->model[0], c->model[1], c->model[2]};
    double at_sigma = sigma, predicted[4];
    const double *at_reference = reference;
    if (p->sampling_compensation && step > 0.0) {
        const double half = 0.5 * step;
        const ObserverInputs inputs = {measured_force, c->u_applied, nominal, gains};
        status = rk4_advance(held_observer_of(p), at_observer, states, half, 1, &inputs, message, size);
        if (status != MODEL_OK) return status;
        const double model4[4] = {c->model[0], c->model[1], c->model[2], model_jerk(c->model, reference, p->a)};
        double model_predicted[4];
        predict_reference(model4, half, model_predicted);
        at_model[0] = model_predicted[0];
        at_model[1] = model_predicted[1];
        at_model[2] = model_predicted[2];
        if (integral) at_sigma = sigma + half * error;
        predict_reference(reference, half, predicted);
        at_reference = predicted;
    }
    double z[3], u, s;
    chain_of(at_observer, p, z);
    status = robust_law(z, at_model, at_reference, measured_force, at_sigma, extended ? at_observer[3] : 0.0,
                        c->surface, p, &u, &s, message, size);
    if (status != MODEL_OK) return status;
    const double v = valve_voltage(u, z[1], p);
    const double wanted = z[1] < 0.0 ? u / actuator_gamma(nominal) : u;
    /* everything computed: store */
    c->estimate[0] = observer[0];
    c->estimate[1] = observer[1];
    c->estimate[2] = observer[2];
    if (extended) c->disturbance = observer[3];
    c->sigma = sigma;
    c->error = error;
    c->measurement = measured_force;
    memcpy(c->reference, reference, sizeof c->reference);
    c->pending = 0;
    c->s = s;
    c->v_in = v;
    c->limited = v < wanted ? 1 : (v > wanted ? -1 : 0);
    /* The observer must see the input the plant gets, after the limit. */
    c->u_applied = z[1] < 0.0 ? v * actuator_gamma(nominal) : v;
    *v_in = v;
    return MODEL_OK;
}

/* HOSMC._advance_robust: the reference model; the observer and the integral unless interpolated */
static ModelStatus advance_robust(HOSMC *c, const ControllerParameters *p, double step, char *message, size_t size)
{
    int n;
    ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    const ReferenceModelInputs model_inputs = {c->reference, p->a};
    double model[3] = {c->model[0], c->model[1], c->model[2]};
    status = rk4_timed(reference_model_callback, model, 3, step, n, &model_inputs, message, size);
    if (status != MODEL_OK) return status;
    if (p->interpolate_measurement) {
        memcpy(c->model, model, sizeof c->model);
        c->pending = 1;
    } else {
        const int extended = p->disturbance_rejection == 2;
        double observer[4] = {c->estimate[0], c->estimate[1], c->estimate[2], c->disturbance};
        const ObserverInputs inputs = {c->measurement, c->u_applied, &p->nominal, observer_gains(c, p)};
        status = rk4_advance(held_observer_of(p), observer, extended ? 4 : 3, step, n, &inputs, message, size);
        if (status != MODEL_OK) return status;
        const double increment = step * c->error;
        if (p->disturbance_rejection == 1 && !((double)c->limited * increment > 0.0)) c->sigma = c->sigma + increment;
        memcpy(c->model, model, sizeof c->model);
        c->estimate[0] = observer[0];
        c->estimate[1] = observer[1];
        c->estimate[2] = observer[2];
        if (extended) c->disturbance = observer[3];
    }
    c->last_step = step;
    return MODEL_OK;
}

/* ---- HOSMC, the sampled-data controller ---- */

ModelStatus hosmc_build(HOSMC *c, const ControllerParameters *p, char *message, size_t size)
{
    ModelStatus status;
    if (p->observer == 0)
        high_gain_observer_gains(p->eps, &p->nominal, c->gains);
    else
        chain_observer_gains(p->eps, c->gains);
    memset(c->surface, 0, sizeof c->surface);
    memset(c->eso_gains, 0, sizeof c->eso_gains);
    if (p->disturbance_rejection && (status = surface_gains(p, c->surface, message, size)) != MODEL_OK) return status;
    if (p->disturbance_rejection == 2 &&
        (status = extended_observer_gains(p->eso_pole, p->disturbance_pole, &p->nominal, p->observer == 1,
                                          c->eso_gains, message, size)) != MODEL_OK)
        return status;
    hosmc_reset(c, p);
    return MODEL_OK;
}

void hosmc_reset(HOSMC *c, const ControllerParameters *p)
{
    const double x0[3] = {p->xhat1_0, p->xhat2_0, p->xhat3_0};
    c->estimate[0] = x0[0];
    c->estimate[1] = x0[1];
    if (p->observer == 0) {
        c->estimate[2] = x0[2];
    } else {
        const ActuatorParameters *n = &p->nominal;
        c->estimate[2] = (n->ks * (x0[2] - x0[0]) - n->c * x0[1]) / n->m; /* q3 of eq. (32), d1 = 0 */
    }
    c->v_in = 0.0;
    c->s = 0.0;
    c->u_applied = 0.0;
    c->last_step = 0.0;
    c->measurement = x0[0];
    /* the disturbance-rejecting variants */
    c->disturbance = 0.0;
    c->sigma = 0.0;
    chain_of(c->estimate, p, c->model);
    memset(c->reference, 0, sizeof c->reference);
    c->error = 0.0;
    c->limited = 0;
    c->pending = 0;
}

void hosmc_state_estimate(const HOSMC *c, const ControllerParameters *p, double x[3])
{
    estimate_in_x(c->estimate, p, x);
}

/* Observer (8) or (34), as p->observer chooses */
static RightHandSide observer_of(const ControllerParameters *p)
{
    return p->observer == 0 ? high_gain_observer_callback : uncertain_observer_callback;
}

ModelStatus hosmc_sample(HOSMC *c, const ControllerParameters *p, double measured_force, const double reference[4],
                         double *v_in, char *message, size_t size)
{
    double estimate[3] = {c->estimate[0], c->estimate[1], c->estimate[2]};
    double predicted[4];
    const double *at = reference;
    double u, s;
    ModelStatus status;
    if (p->disturbance_rejection) return sample_robust(c, p, measured_force, reference, v_in, message, size);
    c->measurement = measured_force;
    if (p->sampling_compensation && c->last_step > 0.0) {
        const double half = 0.5 * c->last_step;
        const ObserverInputs inputs = {measured_force, c->u_applied, &p->nominal, c->gains};
        status = rk4_advance(observer_of(p), estimate, 3, half, 1, &inputs, message, size);
        if (status != MODEL_OK) return status;
        predict_reference(reference, half, predicted);
        at = predicted;
    }
    status = p->observer == 0 ? sliding_mode_control(estimate, at, p, &u, &s, message, size)
                              : sliding_mode_control_q(estimate, at, p, &u, &s, message, size);
    if (status != MODEL_OK) return status;
    c->s = s;
    c->v_in = valve_voltage(u, estimate[1], p);
    /* The observer must see the input the plant gets, after the limit. */
    c->u_applied = estimate[1] < 0.0 ? c->v_in * actuator_gamma(&p->nominal) : c->v_in;
    *v_in = c->v_in;
    return MODEL_OK;
}

ModelStatus hosmc_advance(HOSMC *c, const ControllerParameters *p, double step, char *message, size_t size)
{
    if (p->disturbance_rejection) return advance_robust(c, p, step, message, size);
    int n;
    ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    const ObserverInputs inputs = {c->measurement, c->u_applied, &p->nominal, c->gains};
    status = rk4_advance(observer_of(p), c->estimate, 3, step, n, &inputs, message, size);
    if (status != MODEL_OK) return status;
    c->last_step = step;
    return MODEL_OK;
}

/* ---- FMU HOSMCController (ehsfmu.fmi.adapter.SampledController) ---- */

/* Vin = sample(F_meas, (F_ref, dF_ref, d2F_ref, d3F_ref)), then xhat1..3 = state_estimate(), s: the adapter's
 * _publish with HOSMCController's _diagnostics, on the model that params.design selects. */
static ModelStatus publish(HOSMCControllerInstance *m, char *message, size_t size)
{
    const double reference[4] = {m->io.F_ref, m->io.dF_ref, m->io.d2F_ref, m->io.d3F_ref};
    double v_in, x[3], s;
    ModelStatus status;
    if (m->params.design == 1) {
        status = sampled_hosmc_sample(&m->sampled, &m->params, m->io.F_meas, reference, &v_in, message, size);
        if (status != MODEL_OK) return status;
        sampled_hosmc_state_estimate(&m->sampled, &m->params, x);
        s = m->sampled.s;
    } else {
        status = hosmc_sample(&m->controller, &m->params, m->io.F_meas, reference, &v_in, message, size);
        if (status != MODEL_OK) return status;
        hosmc_state_estimate(&m->controller, &m->params, x);
        s = m->controller.s;
    }
    m->io.Vin = v_in;
    m->io.xhat1 = x[0];
    m->io.xhat2 = x[1];
    m->io.xhat3 = x[2];
    m->io.s = s;
    return MODEL_OK;
}

/* ControllerParameters.__post_init__'s cross checks (the fields' own ranges are the harness's): the observer
 * is integrated by RK4 in sub-steps of at most max_step, and its error poles (about 1/eps to 2.7/eps, the
 * extended-state observer's at eso_pole) must be resolved by them */
static ModelStatus check_cross_fields(const ControllerParameters *p, char *message, size_t size)
{
    char b0[32], b1[32];
    if (!(p->eps >= p->max_step))
        return model_fail(MODEL_ERROR, message, size,
                          "eps = %s is invalid: allowed range eps >= max_step = %s s (the observer's RK4 sub-step "
                          "must resolve its poles; lower max_step for a smaller eps)",
                          repr_double(p->eps, b0), format_g(p->max_step, 6, b1));
    if (p->disturbance_rejection == 2 && !(p->eso_pole * p->max_step <= 1.0))
        return model_fail(MODEL_ERROR, message, size,
                          "eso_pole = %s is invalid: allowed range eso_pole <= 1/max_step = %s 1/s (the observer's "
                          "RK4 sub-step must resolve its poles; lower max_step for a faster pole)",
                          repr_double(p->eso_pole, b0), format_g(1.0 / p->max_step, 6, b1));
    return MODEL_OK;
}

ModelStatus HOSMCController_initialize(HOSMCControllerInstance *m, double start_time, char *message, size_t size)
{
    (void)start_time;
    if (check_cross_fields(&m->params, message, size) != MODEL_OK) return MODEL_ERROR;
    ModelStatus status = m->params.design == 1 ? sampled_hosmc_build(&m->sampled, &m->params, message, size)
                                               : hosmc_build(&m->controller, &m->params, message, size);
    if (status != MODEL_OK) return status;
    return publish(m, message, size);
}

int HOSMCController_step_warning(const HOSMCControllerInstance *m, double step_size, char *message, size_t size)
{
    /* controller_step_warning: the sampled-data design keeps what it made for its first step */
    const double first = m->params.design == 1 ? m->sampled.step : 0.0;
    if (first > 0.0 && fabs(step_size - first) > 1e-9 * first) {
        char a[32], b[32];
        model_fail(MODEL_OK, message, size,
                   "communication step size = %s s differs from the first, %s s, which the sampled-data design "
                   "made its feedback period, gains and derivative estimates for: they stay the first step's "
                   "(initialize the FMU again to change the step)",
                   repr_double(step_size, a), repr_double(first, b));
        return 1;
    }
    return step_warning(step_size, &m->params, message, size);
}

ModelStatus HOSMCController_step(HOSMCControllerInstance *m, double time, double step_size, char *message,
                                 size_t size)
{
    (void)time;
    ModelStatus status = m->params.design == 1
                             ? sampled_hosmc_advance(&m->sampled, &m->params, step_size, message, size)
                             : hosmc_advance(&m->controller, &m->params, step_size, message, size);
    if (status != MODEL_OK) return status;
    return publish(m, message, size);
}
