/* Sampled-data sliding-mode force control for the step it is called with (design = 1):
 * ehsfmu.models.sampled_control in C (the derivation is in the Python module's docstring).
 *
 * Feedback period: every M-th sample, T = M h, with the oil column's half period
 *
 *     T_osc = pi / omega_0,   omega_0^2 = (ks/m)(1 + g1(0)),   M = max(1, floor(0.9 T_osc / h)),
 *
 * and the two-tap average vbar_j = (v_j + v_{j-1})/2 (a zero at z = -1, where the oil column sits when
 * T = T_osc) while h < 1.5 T_osc.
 *
 * Slow model over T: e_{j+1} = e_j - g (v_j + d_j), g = T k_v(f), k_v = g2/(1 + g1) (eq. (4) with the oil
 * column settled); e = f - F the error to the reference model f.
 *
 * Surface and implicit reaching law: sigma1_{j+1} = sigma1_j + e_j, sigma2_{j+1} = sigma2_j + sigma1_j,
 *
 *     s_j = e_j + beta1 sigma1_j + beta2 sigma2_j,   beta1 = 2q, beta2 = q^2,   q = T lambda / (1 + T lambda),
 *     s_{j+1} = 0                                       if |s_j| <= T rho,
 *             = (s_j - T rho sgn s_j) / (1 + T Gamma)     otherwise   (implicit Euler, Sgn solved exactly),
 *     v_j = (shat_{j+1} - s_{j+1}) / g,   shat_{j+1} = (1 + beta1) e_j + (beta1 + beta2) sigma1_j + beta2 sigma2_j.
 *
 * Gains from the step: lambda = kappa / T_d, Gamma = r_Gamma lambda, T_d = T + 2 zeta_v / omega_v (the
 * valve's lag only when valve_bandwidth > 0).
 *
 * Feedforward: the nominal model (4) inverted along the reference model at the middle of the coming step,
 *
 *     u_ff = (f''' + (c/m) f'' + (ks/m)(1 + g1(f)) f') / ((ks/m) g2(f))
 *            + (2 zeta_v / omega_v) f'' / k_v + f''' / (omega_v^2 k_v)     (the valve's terms when modelled),
 *
 * f = y_d + delta, delta''' = -3(3a) delta'' - 3(3a)^2 delta' - (3a)^3 delta from
 * delta(0) = (F(0) - y_d(0), -y_d'(0), -y_d''(0)).
 *
 * Voltage: u = u_ff + vbar; Vin = u/gamma while f' < 0 (at mid-step), u otherwise, clipped to +-Vmax with
 * saturate_output; the sums stop while the held voltage is at the limit and the error pushes further.
 *
 * Reference derivatives (reference_derivatives): 1 the inputs; 2 Newton's backward differences of the last
 * four F_ref samples; 0 the differences until a derivative input is non-zero, then the inputs.
 *
 * Told sensor (sensor_noise sigma > 0 or measurement_delay d > 0): a steady-state Kalman estimator of the force
 * on the slow model, F_{k+1} = F_k + h (r_k + b_k), b_{k+1} = b_k + h c_k, c_{k+1} = c_k + w_k, the reading
 * y_k = F_{k-d} + n_k, r_k = k_v(F_now) u_k the applied input's force rate; its gains from the discrete Riccati
 * equation (var n = 1, var w = omega_f^6 h^2) iterated once at the first step, the bandwidth
 *
 *     omega_f = min((6 D / (sigma sqrt(h)))^(2/7), ESTIMATOR_CAP / T)     (ESTIMATOR_CAP / T when sigma = 0),
 *
 * D = disturbance_drift; at each sample the update with y_k at the reading's instant, the prediction over the d
 * inputs applied since, the law on e = f - F_now with the surface's pole lambda = min(kappa / T_d, omega_f).
 *
 * Every expression is the Python module's, in the same order of operations (the same roundings), and
 * every failure is the Python exception's: a division whose divisor can be zero (not a parameter that
 * the ranges keep positive) is checked, since Python raises ZeroDivisionError where IEEE gives inf/nan.
 * No global state, no allocation.
 */
#include "sampled_control.h"

#include <limits.h>
#include <math.h>
#include <string.h>

#include "control.h"
#include "integrators.h"
#include "observers.h"
#include "plant.h"

/* Python's math.pi: the double nearest to pi (M_PI is POSIX, not C99). */
#define PYTHON_PI 3.141592653589793

/* Python's float division: ZeroDivisionError (an ArithmeticError: MODEL_DISCARD) for a zero divisor,
 * where IEEE division gives an infinity or a NaN. */
static ModelStatus divide(double numerator, double denominator, double *quotient, char *message, size_t size)
{
    if (denominator == 0.0) {
        model_fail(MODEL_DISCARD, message, size, ZERO_DIVISION_ERROR);
        return MODEL_DISCARD; /* here, not model_fail's result: the compiler sees *quotient set on MODEL_OK */
    }
    *quotient = numerator / denominator;
    return MODEL_OK;
}

/* (d1, d2, -pole (3 d2 + pole (3 d1 + pole d0))): Python's `-pole * x` is (-pole) * x. */
void start_transient_rhs(const double deviation[3], double pole, double derivative[3])
{
    const double d0 = deviation[0], d1 = deviation[1], d2 = deviation[2];
    derivative[0] = d1;
    derivative[1] = d2;
    derivative[2] = -pole * (3.0 * d2 + pole * (3.0 * d1 + pole * d0));
}

/* start_transient_rhs as a RightHandSide of rk4_advance: args points to the pole. */
static ModelStatus start_transient_callback(const double *x, double *dx, const void *args, char *message,
                                            size_t size)
{
    (void)message;
    (void)size;
    start_transient_rhs(x, *(const double *)args, dx);
    return MODEL_OK;
}

ModelStatus feedback_schedule(double step, const ControllerParameters *p, double *samples, double *period,
                              int *averaging, char *message, size_t size)
{
    double stiffness, oscillation, ratio;
    ModelStatus status = oil_column_stiffness(&p->nominal, &stiffness, message, size);
    if (status != MODEL_OK) return status;
    /* math.sqrt refuses a negative argument (ValueError, MODEL_ERROR) where C gives a NaN */
    if (stiffness < 0.0) return model_fail(MODEL_ERROR, message, size, "math domain error");
    if ((status = divide(PYTHON_PI, sqrt(stiffness), &oscillation, message, size)) != MODEL_OK) return status;
    if ((status = divide(0.9 * oscillation, step, &ratio, message, size)) != MODEL_OK) return status;
    /* math.floor() of a float gives a Python int: a NaN is a ValueError, an infinity an OverflowError */
    if (isnan(ratio)) return model_fail(MODEL_ERROR, message, size, "cannot convert float NaN to integer");
    if (isinf(ratio))
        return model_fail(MODEL_DISCARD, message, size, "OverflowError: cannot convert float infinity to integer");
    /* the integer floor() gives is exactly representable, so float(M) in M * step is this double */
    const double whole = floor(ratio);
    *samples = whole < 1.0 ? 1.0 : whole; /* max(1, math.floor(...)) */
    *period = *samples * step;
    *averaging = step < 1.5 * oscillation;
    return MODEL_OK;
}

double held_feedback(double latest, double previous, double within, double samples)
{
    return previous + (latest - previous) * ((within + 0.5) / samples);
}

void implicit_gains(double period, const ControllerParameters *p, double gains[4])
{
    double delay = period;
    /* twice the valve's low-frequency lag 2 zeta / w (the Python model says why) */
    if (p->valve_bandwidth > 0.0) delay = delay + 4.0 * p->valve_damping / p->valve_bandwidth;
    /* delay >= period > 0 and 1 + period lam >= 1: no division by zero */
    const double lam = p->sampled_bandwidth / delay;
    const double q = period * lam / (1.0 + period * lam);
    gains[0] = 2.0 * q;
    gains[1] = q * q;
    gains[2] = p->reaching_ratio * lam;
    gains[3] = lam;
}

double implicit_reaching(double s, double period, double Gamma, double rho)
{
    const double dead = period * rho;
    if (fabs(s) <= dead) return 0.0;
    const double reduced = s > 0.0 ? s - dead : s + dead;
    return reduced / (1.0 + period * Gamma); /* period, Gamma >= 0: the divisor is >= 1 */
}

ModelStatus slow_gain(double force, const ActuatorParameters *nominal, double *value, char *message, size_t size)
{
    double g[2];
    ModelStatus status = coupling_gains(force, nominal, g, message, size);
    if (status != MODEL_OK) return status;
    return divide(g[1], 1.0 + g[0], value, message, size);
}

ModelStatus feedforward(const double model[4], const ControllerParameters *p, double *u, char *message,
                        size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const double f0 = model[0], f1 = model[1], f2 = model[2], f3 = model[3];
    const double ks_m = nominal->ks / nominal->m;
    double g[2], value;
    ModelStatus status = coupling_gains(f0, nominal, g, message, size);
    if (status != MODEL_OK) return status;
    status = divide(f3 + nominal->c / nominal->m * f2 + ks_m * (1.0 + g[0]) * f1, ks_m * g[1], &value, message, size);
    if (status != MODEL_OK) return status;
    if (p->valve_bandwidth > 0.0) {
        double kv, jerk_term, valve;
        if ((status = divide(g[1], 1.0 + g[0], &kv, message, size)) != MODEL_OK) return status;
        const double w = p->valve_bandwidth;
        /* w * w underflows to zero for w below about 1.5e-162: Python's ZeroDivisionError */
        if ((status = divide(f3, w * w, &jerk_term, message, size)) != MODEL_OK) return status;
        if ((status = divide(2.0 * p->valve_damping / w * f2 + jerk_term, kv, &valve, message, size)) != MODEL_OK)
            return status;
        value = value + valve;
    }
    *u = value;
    return MODEL_OK;
}

ModelStatus backward_derivatives(const double samples[4], double step, double out[4], char *message, size_t size)
{
    const double r0 = samples[0], r1 = samples[1], r2 = samples[2], r3 = samples[3];
    const double d1 = r0 - r1;
    const double d2 = r0 - 2.0 * r1 + r2;
    const double d3 = r0 - 3.0 * r1 + 3.0 * r2 - r3;
    double first, second, third;
    ModelStatus status;
    /* step * step * step underflows to zero below about 1.7e-108 s: Python's ZeroDivisionError */
    if ((status = divide(d1 + 0.5 * d2 + d3 / 3.0, step, &first, message, size)) != MODEL_OK) return status;
    if ((status = divide(d2 + d3, step * step, &second, message, size)) != MODEL_OK) return status;
    if ((status = divide(d3, step * step * step, &third, message, size)) != MODEL_OK) return status;
    out[0] = r0;
    out[1] = first;
    out[2] = second;
    out[3] = third;
    return MODEL_OK;
}

int told_sensor(const ControllerParameters *p)
{
    return p->sensor_noise > 0.0 || p->measurement_delay > 0;
}

ModelStatus estimator_bandwidth(double step, const ControllerParameters *p, double *bandwidth, char *message,
                                size_t size)
{
    double samples, period, cap, balanced;
    int averaging;
    ModelStatus status = feedback_schedule(step, p, &samples, &period, &averaging, message, size);
    if (status != MODEL_OK) return status;
    if ((status = divide(ESTIMATOR_CAP, period, &cap, message, size)) != MODEL_OK) return status;
    if (p->sensor_noise <= 0.0) {
        *bandwidth = cap;
        return MODEL_OK;
    }
    /* math.sqrt refuses a negative argument (ValueError, MODEL_ERROR) where C gives a NaN */
    if (step < 0.0) return model_fail(MODEL_ERROR, message, size, "math domain error");
    if ((status = divide(6.0 * p->disturbance_drift, p->sensor_noise * sqrt(step), &balanced, message, size))
        != MODEL_OK)
        return status;
    balanced = pow(balanced, 2.0 / 7.0); /* Python's ** on a non-negative float: libm's pow, inf ** y = inf */
    *bandwidth = balanced < cap ? balanced : cap;
    return MODEL_OK;
}

void estimator_gains(double step, double bandwidth, double gains[3])
{
    /* the prior's covariance, upper triangle, of F+ = F + h (r + b), b+ = b + h c, c+ = c + w, y = F + n; first:
     * the force known to the reading's noise */
    double q = bandwidth * bandwidth * bandwidth * step;
    q = q * q;
    const double h = step;
    double p11 = 1.0, p12 = 0.0, p13 = 0.0, p22 = 0.0, p23 = 0.0, p33 = q;
    double k1 = 0.0, k2 = 0.0, k3 = 0.0;
    for (long i = 0; i < RICCATI_ITERATIONS; i++) {
        const double innovation = p11 + 1.0; /* >= 1: no division by zero */
        const double n1 = p11 / innovation, n2 = p12 / innovation, n3 = p13 / innovation;
        const double m11 = p11 - n1 * p11, m12 = p12 - n1 * p12, m13 = p13 - n1 * p13;
        const double m22 = p22 - n2 * p12, m23 = p23 - n2 * p13, m33 = p33 - n3 * p13;
        p11 = m11 + h * (2.0 * m12 + h * m22);
        p12 = (m12 + h * m22) + h * (m13 + h * m23);
        p13 = m13 + h * m23;
        p22 = (m22 + h * m23) + h * (m23 + h * m33);
        p23 = m23 + h * m33;
        p33 = m33 + q;
        if (fabs(n1 - k1) <= 1e-15 * n1 && fabs(n2 - k2) <= 1e-15 * fabs(n2) && fabs(n3 - k3) <= 1e-15 * fabs(n3)) {
            k1 = n1;
            k2 = n2;
            k3 = n3;
            break;
        }
        k1 = n1;
        k2 = n2;
        k3 = n3;
    }
    gains[0] = k1;
    gains[1] = k2;
    gains[2] = k3;
}

void estimator_limited_gains(double period, double bandwidth, const ControllerParameters *p, double gains[4])
{
    implicit_gains(period, p, gains);
    if (gains[3] <= bandwidth) return;
    /* period, bandwidth >= 0 here: 1 + period bandwidth >= 1 */
    const double q = period * bandwidth / (1.0 + period * bandwidth);
    gains[0] = 2.0 * q;
    gains[1] = q * q;
    gains[2] = p->reaching_ratio * bandwidth;
    gains[3] = bandwidth;
}

/* VALIDATED_STEPS of the Python module: the steps [s] over which each form was shown to hold. */
typedef struct {
    const char *form;
    double low;
    double high;
} ValidatedSteps;

int step_warning(double step, const ControllerParameters *p, char *warning, size_t size)
{
    static const ValidatedSteps validated[4] = {{"sampled-data", 1e-4, 2e-3}, {"paper", 0.0, 1e-4},
                                                {"integral", 0.0, 2e-4}, {"extended-state observer", 0.0, 2e-4}};
    const ValidatedSteps *range = &validated[p->design == 1 ? 0 : 1 + p->disturbance_rejection];
    char a[32], b[32], c[32];
    if (range->low <= step * (1.0 + 1e-9) && step <= range->high * (1.0 + 1e-9)) return 0;
    if (range->low > 0.0)
        model_fail(MODEL_OK, warning, size,
                   "communication step size = %s s lies outside the range where this controller form (%s) was "
                   "shown to hold: %s .. %s s",
                   repr_double(step, a), range->form, format_g(range->low, 6, b), format_g(range->high, 6, c));
    else
        model_fail(MODEL_OK, warning, size,
                   "communication step size = %s s lies outside the range where this controller form (%s) was "
                   "shown to hold: up to %s s",
                   repr_double(step, a), range->form, format_g(range->high, 6, c));
    return 1;
}

/* ---- SampledHOSMC ---- */

ModelStatus sampled_hosmc_build(SampledHOSMC *c, const ControllerParameters *p, char *message, size_t size)
{
    (void)message;
    (void)size;
    if (p->observer == 0)
        high_gain_observer_gains(p->eps, &p->nominal, c->gains);
    else
        chain_observer_gains(p->eps, c->gains);
    sampled_hosmc_reset(c, p);
    return MODEL_OK;
}

void sampled_hosmc_reset(SampledHOSMC *c, const ControllerParameters *p)
{
    const ActuatorParameters *n = &p->nominal;
    const double x0[3] = {p->xhat1_0, p->xhat2_0, p->xhat3_0};
    c->estimate[0] = x0[0];
    c->estimate[1] = x0[1];
    /* q3 of eq. (32) with d1 = 0 for observer (34) */
    c->estimate[2] = p->observer == 0 ? x0[2] : (n->ks * (x0[2] - x0[0]) - n->c * x0[1]) / n->m;
    c->v_in = 0.0;
    c->s = 0.0;
    c->u_applied = 0.0;
    c->measurement = x0[0];
    c->samples = 0;
    c->step = 0.0;
    memset(c->history, 0, sizeof c->history);
    c->derivatives_seen = 0;
    memset(c->deviation, 0, sizeof c->deviation);
    memset(c->sums, 0, sizeof c->sums);
    c->feedback = 0.0;
    c->previous_feedback = 0.0;
    c->limited = 0;
    memset(c->estimator, 0, sizeof c->estimator);
    memset(c->filtered, 0, sizeof c->filtered);
    memset(c->rates, 0, sizeof c->rates);
    c->force_estimate = x0[0];
}

void sampled_hosmc_state_estimate(const SampledHOSMC *c, const ControllerParameters *p, double x[3])
{
    estimate_in_x(c->estimate, p, x); /* the same expression, (q1, q2, q1 + (m q3 + c q2)/ks) */
}

ModelStatus sampled_hosmc_reference(const SampledHOSMC *c, const ControllerParameters *p, const double reference[4],
                                    int seen, double out[4], char *message, size_t size)
{
    if (p->reference_derivatives == 1 || (p->reference_derivatives == 0 && seen)) {
        memcpy(out, reference, 4 * sizeof *out);
        return MODEL_OK;
    }
    if (c->samples < 3 || c->step <= 0.0) {
        out[0] = reference[0];
        out[1] = out[2] = out[3] = 0.0;
        return MODEL_OK;
    }
    const double samples[4] = {reference[0], c->history[0], c->history[1], c->history[2]};
    return backward_derivatives(samples, c->step, out, message, size);
}

void sampled_hosmc_estimate(const SampledHOSMC *c, const ControllerParameters *p, double reading, double filtered[3],
                            double *force)
{
    if (c->samples == 0 || c->step <= 0.0) {
        filtered[0] = reading;
        filtered[1] = filtered[2] = 0.0;
        *force = reading;
        return;
    }
    const double h = c->step;
    const int delay = p->measurement_delay; /* 0 .. SAMPLED_MAX_DELAY by its range */
    const double predicted = c->filtered[0] + h * (c->rates[delay] + c->filtered[1]);
    const double drift = c->filtered[1] + h * c->filtered[2];
    const double innovation = reading - predicted;
    filtered[0] = predicted + c->estimator[0] * innovation;
    filtered[1] = drift + c->estimator[1] * innovation;
    filtered[2] = c->filtered[2] + c->estimator[2] * innovation;
    double ahead = filtered[0], rate = filtered[1];
    for (int i = delay - 1; i >= 0; i--) { /* the inputs since the reading's instant, oldest first */
        ahead = ahead + h * (c->rates[i] + rate);
        rate = rate + h * filtered[2];
    }
    *force = ahead;
}

ModelStatus sampled_hosmc_feedback(const SampledHOSMC *c, const ControllerParameters *p, double error, double force,
                                   double *v, double sums[2], double *s, char *message, size_t size)
{
    double samples, period, gains[4], kv, value;
    int averaging;
    ModelStatus status = feedback_schedule(c->step, p, &samples, &period, &averaging, message, size);
    if (status != MODEL_OK) return status;
    if (told_sensor(p)) {
        double bandwidth;
        if ((status = estimator_bandwidth(c->step, p, &bandwidth, message, size)) != MODEL_OK) return status;
        estimator_limited_gains(period, bandwidth, p, gains);
    } else {
        implicit_gains(period, p, gains);
    }
    const double beta1 = gains[0], beta2 = gains[1], Gamma = gains[2], lam = gains[3];
    const double sigma1 = c->sums[0], sigma2 = c->sums[1];
    const double surface = error + beta1 * sigma1 + beta2 * sigma2;
    const double predicted = (1.0 + beta1) * error + (beta1 + beta2) * sigma1 + beta2 * sigma2;
    const double target = implicit_reaching(surface, period, Gamma, p->implicit_switching_gain);
    if ((status = slow_gain(force, &p->nominal, &kv, message, size)) != MODEL_OK) return status;
    if ((status = divide(predicted - target, period * kv, &value, message, size)) != MODEL_OK) return status;
    *v = value;
    /* anti-windup: no summing while the held voltage is at the limit and the error pushes further */
    if ((double)c->limited * error > 0.0) {
        sums[0] = sigma1;
        sums[1] = sigma2;
    } else {
        sums[0] = sigma1 + error;
        sums[1] = sigma2 + sigma1;
    }
    *s = lam * lam * surface;
    return MODEL_OK;
}

ModelStatus sampled_hosmc_sample(SampledHOSMC *c, const ControllerParameters *p, double measured_force,
                                 const double reference[4], double *v_in, char *message, size_t size)
{
    const ActuatorParameters *nominal = &p->nominal;
    const int seen = c->derivatives_seen || (reference[1] != 0.0 || reference[2] != 0.0 || reference[3] != 0.0);
    double ref[4], deviation[3], transient[3], model[4], at_mid[4], uff;
    ModelStatus status = sampled_hosmc_reference(c, p, reference, seen, ref, message, size);
    if (status != MODEL_OK) return status;
    if (c->samples) {
        memcpy(deviation, c->deviation, sizeof deviation);
    } else { /* the reference model starts at the first measured force (-0.0 for a zero derivative, as Python) */
        deviation[0] = measured_force - ref[0];
        deviation[1] = -ref[1];
        deviation[2] = -ref[2];
    }
    const double pole = 3.0 * p->a;
    start_transient_rhs(deviation, pole, transient);
    model[0] = ref[0] + deviation[0];
    model[1] = ref[1] + deviation[1];
    model[2] = ref[2] + deviation[2];
    model[3] = ref[3] + transient[2];
    double filtered[3] = {c->filtered[0], c->filtered[1], c->filtered[2]}, force = measured_force;
    if (told_sensor(p)) sampled_hosmc_estimate(c, p, measured_force, filtered, &force);
    const double error = model[0] - force;
    double feedback = c->feedback, previous = c->previous_feedback, s = c->s;
    double applied = feedback;
    double sums[2] = {c->sums[0], c->sums[1]};
    if (c->step > 0.0) {
        double samples, period;
        int averaging;
        if ((status = feedback_schedule(c->step, p, &samples, &period, &averaging, message, size)) != MODEL_OK)
            return status;
        /* Python's self.samples % samples on non-negative ints: fmod is exact, and the count is exact
         * as a double below 2^53 samples */
        const double within = fmod((double)c->samples, samples);
        if (within == 0.0) {
            previous = feedback;
            status = sampled_hosmc_feedback(c, p, error, model[0], &feedback, sums, &s, message, size);
            if (status != MODEL_OK) return status;
        }
        applied = averaging ? held_feedback(feedback, previous, within, samples) : feedback;
    }
    const double half = 0.5 * c->step;
    predict_reference(model, half, at_mid);
    if ((status = feedforward(at_mid, p, &uff, message, size)) != MODEL_OK) return status;
    const double u = uff + applied;
    const double wanted = at_mid[1] < 0.0 ? u / actuator_gamma(nominal) : u;
    double v = wanted;
    if (p->saturate_output) v = wanted > p->Vmax ? p->Vmax : (wanted < -p->Vmax ? -p->Vmax : wanted);
    /* The observer and the force estimator must see the input the plant gets, after the limit. */
    const double u_applied = at_mid[1] < 0.0 ? v * actuator_gamma(nominal) : v;
    double newest_rate = 0.0;
    if (told_sensor(p)) {
        double kv;
        if ((status = slow_gain(force, nominal, &kv, message, size)) != MODEL_OK) return status;
        newest_rate = kv * u_applied;
    }
    /* everything computed: store */
    c->derivatives_seen = seen ? 1 : 0;
    memcpy(c->deviation, deviation, sizeof c->deviation);
    c->feedback = feedback;
    c->previous_feedback = previous;
    c->sums[0] = sums[0];
    c->sums[1] = sums[1];
    c->s = s;
    c->limited = v < wanted ? 1 : (v > wanted ? -1 : 0);
    c->measurement = measured_force;
    c->history[2] = c->history[1];
    c->history[1] = c->history[0];
    c->history[0] = reference[0];
    /* Python's int has no limit; 2^63 - 1 samples is out of any run's reach, but a deserialized FMU state is
     * arbitrary bytes, and a signed overflow would be undefined behaviour */
    if (c->samples < LLONG_MAX) c->samples = c->samples + 1;
    c->v_in = v;
    c->u_applied = u_applied;
    memcpy(c->filtered, filtered, sizeof c->filtered);
    c->force_estimate = force;
    if (told_sensor(p)) { /* Python's (rate, *rates[:-1]) over its measurement_delay + 1 entries */
        for (int i = p->measurement_delay; i > 0; i--) c->rates[i] = c->rates[i - 1];
        c->rates[0] = newest_rate;
    }
    *v_in = v;
    return MODEL_OK;
}

ModelStatus sampled_hosmc_advance(SampledHOSMC *c, const ControllerParameters *p, double step, char *message,
                                  size_t size)
{
    int n;
    ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    const double pole = 3.0 * p->a;
    double deviation[3] = {c->deviation[0], c->deviation[1], c->deviation[2]};
    double estimate[3] = {c->estimate[0], c->estimate[1], c->estimate[2]};
    if ((status = rk4_advance(start_transient_callback, deviation, 3, step, n, &pole, message, size)) != MODEL_OK)
        return status;
    const ObserverInputs inputs = {c->measurement, c->u_applied, &p->nominal, c->gains};
    status = rk4_advance(p->observer == 0 ? high_gain_observer_callback : uncertain_observer_callback, estimate, 3,
                         step, n, &inputs, message, size);
    if (status != MODEL_OK) return status;
    double estimator[3] = {c->estimator[0], c->estimator[1], c->estimator[2]};
    if (c->step == 0.0 && told_sensor(p)) {
        double bandwidth;
        if ((status = estimator_bandwidth(step, p, &bandwidth, message, size)) != MODEL_OK) return status;
        estimator_gains(step, bandwidth, estimator);
    }
    memcpy(c->deviation, deviation, sizeof c->deviation);
    memcpy(c->estimate, estimate, sizeof c->estimate);
    if (c->step == 0.0) {
        c->step = step;
        memcpy(c->estimator, estimator, sizeof c->estimator);
    }
    return MODEL_OK;
}
