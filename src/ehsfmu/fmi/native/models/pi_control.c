/* Industrial PI force loop on the measured force, with output limit, anti-windup and an
 * optional low-pass: ehsfmu.models.pi_control in C.
 *
 * With the force error e = y_d - y_f sampled at t_k and held over the step h:
 *
 *     V_in,k = sat_Vmax(Kp e_k + I_k),
 *     I_k+1  = I_k + Ki e_k h   unless the output is limited and e_k pushes further
 *                               into the limit
 *
 * (conditional integration: the integrator freezes while it would wind up).
 *
 * Low-pass on the measured force (filter_cutoff fc [Hz]; 0: none, y_f = y): the filter
 * dy_f/dt = 2 pi fc (y - y_f) discretised exactly over the step h_k before the sample y_k,
 * the reading over that step taken as the new sample (no extra step of delay):
 *
 *     y_f,0 = y_0,   y_f,k = a_k y_f,k-1 + (1 - a_k) y_k,   a_k = exp(-2 pi fc h_k).
 *
 * The filter's state y_f,k-1 advances with the step only, so a sample taken twice is the same.
 *
 * The tuning rule pi_tuning (Kp, Ki from the oil-column resonance of eq. (11) and a gain
 * margin) is a design-time function of the Python module and stays Python-only: the FMU
 * takes Kp and Ki as parameters, whose defaults it gives.
 *
 * Same operations in the same order as the Python module: the results are bit-identical.
 */
#include "pi_control.h"

#include <math.h>

/* M_PI is POSIX, not C99: the double nearest pi, as Python's math.pi. */
#define PI_CONTROL_PI 3.141592653589793

void pi_controller_reset(PIForceController *c)
{
    c->integral = 0.0;
    c->error = 0.0;
    c->v_in = 0.0;
    c->limited = 0;
    c->filtered = 0.0;
    c->filtered_before = 0.0;
    c->filter_coefficient = 0.0;
    c->started = 0;
}

double pi_controller_filtered(const PIForceController *c, const PIParameters *p, double measured_force)
{
    if (p->filter_cutoff == 0.0 || !c->started) return measured_force;
    return c->filter_coefficient * c->filtered_before + (1.0 - c->filter_coefficient) * measured_force;
}

int pi_controller_voltage(const PIParameters *p, double integral, double error, double *v_in)
{
    const double v = p->Kp * error + integral;
    if (p->saturate_output) {
        if (v > p->Vmax) {
            *v_in = p->Vmax;
            return 1;
        }
        if (v < -p->Vmax) {
            *v_in = -p->Vmax;
            return -1;
        }
    }
    *v_in = v;
    return 0;
}

double pi_controller_sample(PIForceController *c, const PIParameters *p, double measured_force,
                            const double reference[4])
{
    c->filtered = pi_controller_filtered(c, p, measured_force);
    c->error = reference[0] - c->filtered;
    c->limited = pi_controller_voltage(p, c->integral, c->error, &c->v_in);
    return c->v_in;
}

void pi_controller_advance(PIForceController *c, const PIParameters *p, double step)
{
    /* Python multiplies the int flag by the float error: a NaN product (an infinite
     * error with the flag 0) does not integrate, as there. */
    if ((double)c->limited * c->error <= 0.0) c->integral += p->Ki * c->error * step;
    if (p->filter_cutoff != 0.0) {
        c->filtered_before = c->filtered;
        c->filter_coefficient = exp(-2.0 * PI_CONTROL_PI * p->filter_cutoff * step);
        c->started = 1;
    }
}

/* ---- FMU PIController (ehsfmu.fmi.adapter.SampledController) ---- */

/* SampledController._publish: sample the inputs, then the diagnostics (error, integral). */
static void publish(PIControllerInstance *m)
{
    const double reference[4] = {m->io.F_ref, m->io.dF_ref, m->io.d2F_ref, m->io.d3F_ref};
    m->io.Vin = pi_controller_sample(&m->controller, &m->params, m->io.F_meas, reference);
    m->io.e = m->controller.error;
    m->io.integral = m->controller.integral;
}

/* The model built from the parameters (no cross-field checks in PIParameters), outputs at start. */
ModelStatus PIController_initialize(PIControllerInstance *m, double start_time, char *message, size_t size)
{
    (void)start_time;
    (void)message;
    (void)size;
    pi_controller_reset(&m->controller);
    publish(m);
    return MODEL_OK;
}

/* Advance over the step with the previous sample, then sample the held inputs. */
ModelStatus PIController_step(PIControllerInstance *m, double time, double step_size, char *message, size_t size)
{
    (void)time;
    (void)message;
    (void)size;
    pi_controller_advance(&m->controller, &m->params, step_size);
    publish(m);
    return MODEL_OK;
}
