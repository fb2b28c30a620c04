/* PI-observer-based backstepping force control (PIOBC): ehsfmu.models.backstepping in C.
 *
 * A reconstruction of the paper's baseline, its reference [26] (Nakkarat and
 * Kuntanapreeda, 2009), of which the paper gives only the gains: PIO L1 = [0.181 0.016 0.104]^T,
 * L2 = [0 0 1e4]^T, backstepping k1 = 1.5, k2 = k3 = 1. Not the original design: a PI
 * observer (observers.h, pio_gains and pio_rhs) and a standard backstepping law on the
 * chain coordinates (10) of the paper, z = (F, dF/dt, d2F/dt2), for which eq. (11) reads
 *
 *     dz1/dt = z2,  dz2/dt = z3,  dz3/dt = phi(z) + b(z1) u,
 *     phi = -(ks/m)(1 + g1(z1)) z2 - (c/m) z3,   b = (ks/m) g2(z1)     (g1, g2 of eq. (4)).
 *
 * Backstepping in scaled time tau = t/T_c, back in seconds with kappa_i = k_i/T_c and
 * lambda = 1/T_c^2:
 *
 *     e1 = z1 - y_d,                         alpha1 = dy_d/dt - kappa1 e1,   e2 = z2 - alpha1,
 *     alpha2 = dalpha1/dt - lambda e1 - kappa2 e2,                           e3 = z3 - alpha2,
 *     u = [dalpha2/dt - lambda e2 - kappa3 e3 - phi(z)] / b(z1),
 *
 * where dalpha1/dt = d2y_d/dt2 - kappa1 (z2 - dy_d/dt) and
 * dalpha2/dt = d3y_d/dt3 - kappa1 (z3 - d2y_d/dt2) - lambda (z2 - dy_d/dt) - kappa2 (z3 - dalpha1/dt)
 * use only the state and the reference's derivatives. On the true state the errors obey
 *
 *     de~/dt = M e~ / T_c,   M = [[-k1, 1, 0], [-1, -k2, 1], [0, -1, -k3]],   e~ = (e1, T_c e2, T_c^2 e3),
 *
 * with V = |e~|^2/2, dV/dt = -(k1 e~1^2 + k2 e~2^2 + k3 e~3^2)/T_c: poles {-1.258, -1.121 +- 1.387j}/T_c.
 * The law runs on the PIO's estimate (z3 = (ks/m)(xhat3 - xhat1) - (c/m) xhat2); the valve
 * voltage follows from u by the sign of xhat2 (u = gamma V_in when retracting, eq. (3)), as for HOSMC.
 * The default T_c = 0.06 s (control_time_unit) gives the loop the peak voltage of HOSMC on
 * the paper's Fig. 3 scenario.
 *
 * Same operations in the same order as the Python module: the results are bit-identical
 * wherever pio_rhs and coupling_gains are. Where Python raises an ArithmeticError
 * (ChamberVolumeError, ZeroDivisionError, OverflowError) the functions return MODEL_DISCARD
 * with the text of that error (str(error)).
 */
#include "backstepping.h"

#include <math.h>
#include <string.h>

#include "integrators.h"
#include "plant.h"

static ModelStatus zero_division(char *message, size_t size)
{
    return model_fail(MODEL_DISCARD, message, size, ZERO_DIVISION_ERROR);
}

void error_matrix(const PIOBCParameters *p, double matrix[3][3])
{
    matrix[0][0] = -p->k1;
    matrix[0][1] = 1.0;
    matrix[0][2] = 0.0;
    matrix[1][0] = -1.0;
    matrix[1][1] = -p->k2;
    matrix[1][2] = 1.0;
    matrix[2][0] = 0.0;
    matrix[2][1] = -1.0;
    matrix[2][2] = -p->k3;
}

ModelStatus backstepping_control(const double xhat[3], const double reference[4], const PIOBCParameters *p,
                                 double *u, char *message, size_t size)
{
    const ActuatorParameters *n = &p->nominal;
    const double x1 = xhat[0], x2 = xhat[1], x3 = xhat[2];
    const double r = reference[0], dr = reference[1], d2r = reference[2], d3r = reference[3];
    const double unit = p->control_time_unit;
    const double kappa1 = p->k1 / unit, kappa2 = p->k2 / unit, kappa3 = p->k3 / unit;
    const double unit_sq = unit * unit;
    if (unit_sq == 0.0) return zero_division(message, size); /* T_c^2 underflows */
    const double cross = 1.0 / unit_sq; /* lambda */
    const double ks_m = n->ks / n->m, c_m = n->c / n->m;
    /* chain coordinates (10) from the estimate */
    const double z1 = x1, z2 = x2;
    const double z3 = ks_m * (x3 - x1) - c_m * x2;
    const double e1 = z1 - r;
    const double e2 = z2 - (dr - kappa1 * e1);
    const double dalpha1 = d2r - kappa1 * (z2 - dr);
    const double e3 = z3 - (dalpha1 - cross * e1 - kappa2 * e2);
    const double dalpha2 = d3r - kappa1 * (z3 - d2r) - cross * (z2 - dr) - kappa2 * (z3 - dalpha1);
    double g[2];
    ModelStatus status = coupling_gains(z1, n, g, message, size); /* g1, g2 of eq. (4) */
    if (status != MODEL_OK) return status;
    /* phi and b of eq. (11) */
    const double phi = -ks_m * (1.0 + g[0]) * z2 - c_m * z3;
    const double b = ks_m * g[1];
    if (b == 0.0) return zero_division(message, size);
    *u = (dalpha2 - cross * e2 - kappa3 * e3 - phi) / b;
    return MODEL_OK;
}

/* ---- the sampled-data controller ---- */

void piobc_reset(PIOBC *c, const PIOBCParameters *p)
{
    c->estimate[0] = p->xhat1_0;
    c->estimate[1] = p->xhat2_0;
    c->estimate[2] = p->xhat3_0;
    c->estimate[3] = 0.0;
    c->v_in = 0.0;
    c->u_applied = 0.0;
    c->measurement = p->xhat1_0;
}

void piobc_init(PIOBC *c, const PIOBCParameters *p)
{
    const double proportional[3] = {p->L1_1, p->L1_2, p->L1_3};
    const double integral[3] = {p->L2_1, p->L2_2, p->L2_3};
    pio_gains(proportional, integral, p->observer_time_unit, &p->nominal, &c->gains);
    piobc_reset(c, p);
}

ModelStatus piobc_voltage(const PIOBCParameters *p, const double estimate[3], const double reference[4],
                          double out[2], char *message, size_t size)
{
    double u, v_in;
    ModelStatus status = backstepping_control(estimate, reference, p, &u, message, size);
    if (status != MODEL_OK) return status;
    const double gamma = actuator_gamma(&p->nominal);
    const int retracting = estimate[1] < 0.0; /* eq. (3): u = gamma V_in when retracting */
    if (retracting) {
        if (gamma == 0.0) return zero_division(message, size);
        v_in = u / gamma;
    } else {
        v_in = u;
    }
    if (p->saturate_output) {
        /* Python's min(max(v_in, -Vmax), Vmax): each keeps its first argument unless the
         * second compares greater (smaller), so a NaN stays NaN */
        const double low = -p->Vmax;
        if (low > v_in) v_in = low;
        if (p->Vmax < v_in) v_in = p->Vmax;
    }
    out[0] = v_in;
    out[1] = retracting ? v_in * gamma : v_in;
    return MODEL_OK;
}

ModelStatus piobc_sample(PIOBC *c, const PIOBCParameters *p, double measured_force, const double reference[4],
                         char *message, size_t size)
{
    double out[2];
    c->measurement = measured_force;
    ModelStatus status = piobc_voltage(p, c->estimate, reference, out, message, size);
    if (status != MODEL_OK) return status;
    c->v_in = out[0];
    c->u_applied = out[1];
    return MODEL_OK;
}

/* pio_rhs with the held measurement and input, as rk4_advance calls a right-hand side */
typedef struct {
    double y;
    double u;
    const ActuatorParameters *p;
    const PioGains *gains;
} PioArguments;

static ModelStatus pio_right_hand_side(const double *x, double *dx, const void *args, char *message, size_t size)
{
    const PioArguments *a = (const PioArguments *)args;
    return pio_rhs(x, a->y, a->u, a->p, a->gains, dx, message, size);
}

ModelStatus piobc_advance(PIOBC *c, const PIOBCParameters *p, double step, char *message, size_t size)
{
    int n;
    const ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    const PioArguments args = {c->measurement, c->u_applied, &p->nominal, &c->gains};
    return rk4_advance(pio_right_hand_side, c->estimate, 4, step, n, &args, message, size);
}

/* ---- FMU PIOBCController (ehsfmu.fmi.adapter.SampledController) ---- */

/* SampledController._publish: sample the inputs, then the diagnostics (estimate, sigma). */
static ModelStatus publish(PIOBCControllerInstance *m, char *message, size_t size)
{
    const double reference[4] = {m->io.F_ref, m->io.dF_ref, m->io.d2F_ref, m->io.d3F_ref};
    ModelStatus status = piobc_sample(&m->controller, &m->params, m->io.F_meas, reference, message, size);
    if (status != MODEL_OK) return status;
    m->io.Vin = m->controller.v_in;
    m->io.xhat1 = m->controller.estimate[0];
    m->io.xhat2 = m->controller.estimate[1];
    m->io.xhat3 = m->controller.estimate[2];
    m->io.sigma = m->controller.estimate[3];
    return MODEL_OK;
}

/* The model built from the parameters (no cross-field checks in PIOBCParameters), outputs at start. */
ModelStatus PIOBCController_initialize(PIOBCControllerInstance *m, double start_time, char *message, size_t size)
{
    (void)start_time;
    /* pio_gains divides by observer_time_unit ** 2, where Python raises (the harness checked only
     * that the time unit is > 0 and finite): OverflowError above about 1.3e154 s, ZeroDivisionError
     * below about 1.5e-162 s. */
    const double unit_sq = python_pow(m->params.observer_time_unit, 2.0);
    if (isinf(unit_sq))
        return model_fail(MODEL_DISCARD, message, size, OVERFLOW_ERROR);
    if (unit_sq == 0.0) return zero_division(message, size);
    piobc_init(&m->controller, &m->params);
    return publish(m, message, size);
}

/* Advance the observer over the step with the previous sample, then sample the held inputs. */
ModelStatus PIOBCController_step(PIOBCControllerInstance *m, double time, double step_size, char *message,
                                 size_t size)
{
    (void)time;
    ModelStatus status = piobc_advance(&m->controller, &m->params, step_size, message, size);
    if (status != MODEL_OK) return status;
    return publish(m, message, size);
}
