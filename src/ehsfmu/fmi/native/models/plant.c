/* Single-rod electrohydraulic actuator with a spring load, eq. (1)-(4) and (31):
 * ehsfmu.models.plant in C.
 *
 * Pressure form, eq. (1)-(3), state (L, dL/dt, P1, P2):
 *
 *     m d2L/dt2 = P1 A1 - P2 A2 - c dL/dt - ks L + (m/ks) d1
 *     dP1/dt = beta_e/V1 (Q1 - A1 dL/dt) + d2/(2 A1),    dP2/dt = beta_e/V2 (A2 dL/dt - Q2) - d2/(2 A2)
 *
 * with V1 = V01 + A1 L, V2 = V02 - A2 L, the load force F = ks L (friction neglected,
 * as in the paper) and the direction-dependent valve flows of eq. (3):
 * Q1 = gamma K Vin, Q2 = K Vin when dL/dt < 0, Q1 = K Vin, Q2 = K Vin/gamma otherwise.
 *
 * Reduced form, eq. (4) with the disturbances of eq. (31), state x = (F, dF/dt, Fh),
 * Fh = P1 A1 - P2 A2:
 *
 *     dx1/dt = x2
 *     dx2/dt = -(ks/m) x1 - (c/m) x2 + (ks/m) x3 + d1
 *     dx3/dt = -g1(x1) x2 + g2(x1) u + d2
 *
 *     g1(x1) = beta_e A1^2/(ks V01 + A1 x1) + beta_e A2^2/(ks V02 - A2 x1)
 *     g2(x1) = beta_e A1 K ks/(ks V01 + A1 x1) + beta_e A2 K ks/((ks V02 - A2 x1) gamma)
 *
 * with u = gamma Vin when x2 < 0, u = Vin otherwise. The disturbances enter the pressure
 * form so that both forms are the same system: d1 [N/s2] acts on d2F/dt2 and d2 [N/s]
 * on dFh/dt, split equally between the two chambers.
 *
 * Both forms are singular where a chamber volume vanishes, at F = -ks V01/A1 and
 * F = ks V02/A2; reaching either is a ChamberVolumeError of the Python model, here
 * MODEL_DISCARD with the same message, instead of a non-finite derivative.
 *
 * The order of operations is the Python code's, so the results are bit-identical.
 * Where the Python code raises an ArithmeticError other than ChamberVolumeError
 * (a float division by zero, an overflowing x ** 2), this code returns MODEL_DISCARD
 * with the text of that error.
 */
#include "plant.h"

#include <math.h>

#include "integrators.h"

double actuator_gamma(const ActuatorParameters *p)
{
    return p->A1 / p->A2;
}

void actuator_force_limits(const ActuatorParameters *p, double limits[2])
{
    limits[0] = -p->ks * p->V01 / p->A1;
    limits[1] = p->ks * p->V02 / p->A2;
}

/* The ChamberVolumeError at force x1 with chamber volumes V1, V2 (Python's _chamber_volume_error). */
static ModelStatus chamber_volume_error(double x1, double V1, double V2, const ActuatorParameters *p, char *message,
                                        size_t size)
{
    double limits[2];
    char force[32], low[32], high[32], v1[32], v2[32];
    actuator_force_limits(p, limits);
    return model_fail(MODEL_DISCARD, message, size,
                      "ChamberVolumeError: chamber volume vanished at force F = %s N: the model is valid only for "
                      "%s < F < %s N (V1 = %s m3, V2 = %s m3)",
                      repr_double(x1, force), format_g(limits[0], 6, low), format_g(limits[1], 6, high),
                      format_g(V1, 3, v1), format_g(V2, 3, v2));
}

/* ks V1 and ks V2 at force x1, the denominators of eq. (4); the ChamberVolumeError where
 * either is not positive. */
static ModelStatus chamber_denominators(double x1, const ActuatorParameters *p, double *head, double *rod,
                                        char *message, size_t size)
{
    *head = p->ks * p->V01 + p->A1 * x1;
    *rod = p->ks * p->V02 - p->A2 * x1;
    if (!(*head > 0.0 && *rod > 0.0)) return chamber_volume_error(x1, *head / p->ks, *rod / p->ks, p, message, size);
    return MODEL_OK;
}

/* g1, g2 of eq. (4), sharing the volume check. */
ModelStatus coupling_gains(double x1, const ActuatorParameters *p, double gains[2], char *message, size_t size)
{
    double head, rod, a1_squared, a2_squared;
    ModelStatus status;
    if ((status = chamber_denominators(x1, p, &head, &rod, message, size)) != MODEL_OK) return status;
    if ((status = checked_pow(p->A1, 2.0, &a1_squared, message, size)) != MODEL_OK) return status;
    if ((status = checked_pow(p->A2, 2.0, &a2_squared, message, size)) != MODEL_OK) return status;
    const double g1 = p->beta_e * (a1_squared / head + a2_squared / rod);
    const double rod_gamma = rod * actuator_gamma(p);
    if (rod_gamma == 0.0) return model_fail(MODEL_DISCARD, message, size, ZERO_DIVISION_ERROR);
    gains[0] = g1;
    gains[1] = p->beta_e * p->K * p->ks * (p->A1 / head + p->A2 / rod_gamma);
    return MODEL_OK;
}

ModelStatus plant_g1(double x1, const ActuatorParameters *p, double *value, char *message, size_t size)
{
    double gains[2];
    ModelStatus status = coupling_gains(x1, p, gains, message, size);
    if (status == MODEL_OK) *value = gains[0];
    return status;
}

ModelStatus plant_g2(double x1, const ActuatorParameters *p, double *value, char *message, size_t size)
{
    double gains[2];
    ModelStatus status = coupling_gains(x1, p, gains, message, size);
    if (status == MODEL_OK) *value = gains[1];
    return status;
}

/* u of eq. (4): the retracting flow gain of eq. (3) is gamma K. */
double plant_input(double v_in, double rate, const ActuatorParameters *p)
{
    return rate < 0.0 ? actuator_gamma(p) * v_in : v_in;
}

/* Eq. (4) with the disturbances of eq. (31). */
ModelStatus reduced_rhs(const double x[3], double v_in, const ActuatorParameters *p, double d1, double d2,
                        double dx[3], char *message, size_t size)
{
    const double x1 = x[0], x2 = x[1], x3 = x[2];
    double gains[2];
    ModelStatus status = coupling_gains(x1, p, gains, message, size);
    if (status != MODEL_OK) return status;
    const double u = x2 < 0.0 ? actuator_gamma(p) * v_in : v_in;
    const double ks_m = p->ks / p->m;
    dx[0] = x2;
    dx[1] = -ks_m * x1 - p->c / p->m * x2 + ks_m * x3 + d1;
    dx[2] = -gains[0] * x2 + gains[1] * u + d2;
    return MODEL_OK;
}

/* Eq. (1)-(3) with the disturbances of eq. (31). */
ModelStatus pressure_rhs(const double state[4], double v_in, const ActuatorParameters *p, double d1, double d2,
                         double dstate[4], char *message, size_t size)
{
    const double L = state[0], v = state[1], P1 = state[2], P2 = state[3];
    const double V1 = p->V01 + p->A1 * L;
    const double V2 = p->V02 - p->A2 * L;
    /* the volumes themselves: what eq. (2) divides by */
    if (!(V1 > 0.0 && V2 > 0.0)) return chamber_volume_error(p->ks * L, V1, V2, p, message, size);
    double Q1, Q2; /* eq. (3) */
    if (v < 0.0) {
        Q1 = actuator_gamma(p) * p->K * v_in;
        Q2 = p->K * v_in;
    } else {
        Q1 = p->K * v_in;
        Q2 = p->K * v_in / actuator_gamma(p);
    }
    const double accel = (P1 * p->A1 - P2 * p->A2 - p->c * v - p->ks * L) / p->m + d1 / p->ks; /* eq. (1) */
    dstate[0] = v;
    dstate[1] = accel;
    dstate[2] = p->beta_e / V1 * (Q1 - p->A1 * v) + d2 / (2.0 * p->A1); /* eq. (2) */
    dstate[3] = p->beta_e / V2 * (p->A2 * v - Q2) - d2 / (2.0 * p->A2);
    return MODEL_OK;
}

void reduced_from_pressure(const double state[4], const ActuatorParameters *p, double x[3])
{
    const double L = state[0], v = state[1], P1 = state[2], P2 = state[3];
    x[0] = p->ks * L;
    x[1] = p->ks * v;
    x[2] = P1 * p->A1 - P2 * p->A2;
}

/* ---- the stepping model Plant ---- */

void plant_reset(const PlantParameters *p, double state[4])
{
    state[0] = p->L0;
    state[1] = p->v0;
    state[2] = p->P1_0;
    state[3] = p->P2_0;
}

double plant_valve_voltage(const PlantParameters *p, double v_in)
{
    if (p->saturate_valve) {
        const double limit = p->Vmax;
        return v_in > limit ? limit : (v_in < -limit ? -limit : v_in);
    }
    return v_in;
}

typedef struct {
    double v_in;
    const ActuatorParameters *actuator;
    double d1, d2;
} PressureArgs;

static ModelStatus pressure_step_rhs(const double *x, double *dx, const void *args, char *message, size_t size)
{
    const PressureArgs *a = (const PressureArgs *)args;
    return pressure_rhs(x, a->v_in, a->actuator, a->d1, a->d2, dx, message, size);
}

ModelStatus plant_advance(const PlantParameters *p, double state[4], double step, double v_in, double d1, double d2,
                          char *message, size_t size)
{
    int n;
    ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    PressureArgs args;
    args.v_in = plant_valve_voltage(p, v_in);
    args.actuator = &p->actuator;
    args.d1 = d1;
    args.d2 = d2;
    return rk4_advance(pressure_step_rhs, state, 4, step, n, &args, message, size);
}

void plant_outputs(const PlantParameters *p, const double state[4], double outputs[7])
{
    const ActuatorParameters *a = &p->actuator;
    const double L = state[0], v = state[1], P1 = state[2], P2 = state[3];
    outputs[0] = a->ks * L;
    outputs[1] = a->ks * v;
    outputs[2] = P1 * a->A1 - P2 * a->A2;
    outputs[3] = L;
    outputs[4] = v;
    outputs[5] = P1;
    outputs[6] = P2;
}

/* ---- FMU EHSPlant (ehsfmu.fmi.adapter.SteppedPlant around Plant) ---- */

static void publish(EHSPlantInstance *m)
{
    double out[7];
    plant_outputs(&m->params, m->state, out);
    m->io.F = out[0];
    m->io.dF = out[1];
    m->io.Fh = out[2];
    m->io.L = out[3];
    m->io.v = out[4];
    m->io.P1 = out[5];
    m->io.P2 = out[6];
}

ModelStatus EHSPlant_initialize(EHSPlantInstance *m, double start_time, char *message, size_t size)
{
    const ActuatorParameters *a = &m->params.actuator;
    double limits[2];
    (void)start_time;
    /* PlantParameters.__post_init__: the initial force inside the force limits */
    actuator_force_limits(a, limits);
    const double force = a->ks * m->params.L0;
    if (!(limits[0] < force && force < limits[1])) {
        char l0[32], low[32], high[32];
        return model_fail(MODEL_ERROR, message, size,
                          "L0 = %s is invalid: allowed range %s < L0 < %s m (both chamber volumes positive)",
                          repr_double(m->params.L0, l0), format_g(limits[0] / a->ks, 6, low),
                          format_g(limits[1] / a->ks, 6, high));
    }
    plant_reset(&m->params, m->state);
    publish(m);
    return MODEL_OK;
}

ModelStatus EHSPlant_step(EHSPlantInstance *m, double time, double step_size, char *message, size_t size)
{
    (void)time;
    ModelStatus status = plant_advance(&m->params, m->state, step_size, m->io.Vin, m->io.d1, m->io.d2, message, size);
    if (status != MODEL_OK) return status;
    publish(m);
    return MODEL_OK;
}
