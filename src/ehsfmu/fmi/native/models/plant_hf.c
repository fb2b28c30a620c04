/* A higher-fidelity single-rod actuator: servo-valve dynamics, orifice flows, leakage,
 * friction, end stops: ehsfmu.models.plant_hf in C.
 *
 * The paper's plant (plant.c, eq. (1)-(4)) with what a real actuator has. State
 * (L, dL/dt, P1, P2, xv, dxv/dt) with absolute pressures.
 *
 * Servo valve (second order, normalised spool position xv in [-1, 1]):
 *
 *     d2xv/dt2 = omega_v^2 (sat(Vin/Vr) - xv) - 2 zeta_v omega_v dxv/dt
 *
 * with the input range Vr (+-10 V) and xv held in [-1, 1] (the spool's stroke). With
 * valve_dynamics off, xv = sat(Vin/Vr) at once (infinite bandwidth).
 *
 * Orifice flows of a critically centred four-way valve through its four metering edges,
 * Q1 into chamber 1 and Q2 out of chamber 2:
 *
 *     xv >= 0:  Q1 = k_PA xv phi(Ps - P1),  Q2 = k_BT xv phi(P2 - Pt)
 *     xv <  0:  Q1 = k_AT xv phi(P1 - Pt),  Q2 = k_PB xv phi(Ps - P2)
 *     phi(dp) = dp / sqrt(|dp| + p_lam)
 *
 * the turbulent sign(dp) sqrt(|dp|) made laminar (linear, smooth) for |dp| <~ p_lam.
 * Each edge's coefficient makes its flow gain at the rest pressures (P1 A1 = P2 A2,
 * P1 + P2 = Ps + Pt) the one of the paper's eq. (3): dQ1/dVin = K and dQ2/dVin = K/gamma
 * extending, gamma K and K retracting. With linear_flow the flows are eq. (3) itself,
 * Q1 = K Vr xv (gamma K Vr xv retracting), Q2 = Q1/gamma (K Vr xv retracting).
 *
 * Chambers, V1 = V01 + A1 L, V2 = V02 - A2 L, with internal leakage Q_l = C_l (P1 - P2)
 * and a relief flow Q_r,i = C_r max(P_i - Ps, 0):
 *
 *     dP1/dt = beta(P1)/V1 (Q1 - A1 dL/dt - Q_l - Q_r,1) + d2/(2 A1)
 *     dP2/dt = beta(P2)/V2 (A2 dL/dt - Q2 + Q_l - Q_r,2) - d2/(2 A2)
 *     beta(P) = beta_e (1 - exp(-P/p_c))  (P > 0), 0 otherwise
 *
 * Piston, with viscous and smoothed Coulomb friction and end stops at L_min, L_max
 * (stiffness k_e, damping c_e beyond them):
 *
 *     m d2L/dt2 = P1 A1 - P2 A2 - c dL/dt - F_c tanh(dL/dt / v_s) - ks L - F_e + (m/ks) d1
 *
 * The measured force is the spring's, F = ks L, as in the paper.
 *
 * The order of operations is the Python code's, with the same libm functions
 * (sqrt, expm1, tanh), so the results are bit-identical.
 */
#include "plant_hf.h"

#include <math.h>

#include "integrators.h"
#include "plant.h"


double orifice(double delta_p, double laminar)
{
    return delta_p / sqrt(fabs(delta_p) + laminar);
}

void rest_pressures(const PlantHFParameters *p, double pressures[2])
{
    const ActuatorParameters *a = &p->actuator;
    const double total = p->Ps + p->Pt;
    pressures[0] = total * a->A2 / (a->A1 + a->A2);
    pressures[1] = total * a->A1 / (a->A1 + a->A2);
}

ModelStatus edge_coefficients(const PlantHFParameters *p, double edges[4], char *message, size_t size)
{
    const ActuatorParameters *a = &p->actuator;
    const double lam = p->laminar_pressure;
    const double full = a->K * p->valve_input_range;
    const double gamma = actuator_gamma(a);
    double rest[2];
    rest_pressures(p, rest);
    const double head = rest[0], rod = rest[1];
    const double pa = orifice(p->Ps - head, lam);
    const double at = orifice(head - p->Pt, lam);
    const double pb = orifice(p->Ps - rod, lam);
    const double bt = gamma * orifice(rod - p->Pt, lam);
    if (pa == 0.0 || at == 0.0 || pb == 0.0 || bt == 0.0)
        return model_fail(MODEL_DISCARD, message, size, ZERO_DIVISION_ERROR);
    edges[0] = full / pa;
    edges[1] = gamma * full / at;
    edges[2] = full / pb;
    edges[3] = full / bt;
    return MODEL_OK;
}

double hf_valve_command(double v_in, const PlantHFParameters *p)
{
    const double command = v_in / p->valve_input_range;
    return command > 1.0 ? 1.0 : (command < -1.0 ? -1.0 : command);
}

double hf_bulk_modulus(double pressure, const PlantHFParameters *p)
{
    if (pressure <= 0.0) return 0.0;
    return p->actuator.beta_e * -expm1(-pressure / p->cavitation_pressure);
}

ModelStatus hf_rhs(const double state[6], double v_in, const PlantHFParameters *p, const double edges[4], double d1,
                   double d2, double dstate[6], char *message, size_t size)
{
    const ActuatorParameters *a = &p->actuator;
    const double L = state[0], v = state[1], P1 = state[2], P2 = state[3], wv = state[5];
    double xv = state[4];
    const double V1 = a->V01 + a->A1 * L;
    const double V2 = a->V02 - a->A2 * L;
    if (!(V1 > 0.0 && V2 > 0.0)) {
        char position[32], v1[32], v2[32], low[32], high[32];
        return model_fail(MODEL_DISCARD, message, size,
                          "ChamberVolumeError: chamber volume vanished at L = %s m (V1 = %s m3, V2 = %s m3): "
                          "the end stops at %s and %s m did not hold the piston",
                          repr_double(L, position), format_g(V1, 3, v1), format_g(V2, 3, v2),
                          format_g(p->L_min, 6, low), format_g(p->L_max, 6, high));
    }
    /* servo valve */
    double dxv, dwv;
    if (p->valve_dynamics) {
        const double command = hf_valve_command(v_in, p);
        const double omega = p->valve_bandwidth;
        dxv = wv;
        dwv = omega * omega * (command - xv) - 2.0 * p->valve_damping * omega * wv;
        if ((xv >= 1.0 && dxv > 0.0) || (xv <= -1.0 && dxv < 0.0)) {
            dxv = 0.0;
            dwv = 0.0;
        }
    } else {
        xv = hf_valve_command(v_in, p);
        dxv = 0.0;
        dwv = 0.0;
    }
    /* flows: eq. (3) or the orifice law */
    double Q1, Q2;
    if (p->linear_flow) {
        const double flow = a->K * p->valve_input_range * xv;
        if (v < 0.0) {
            Q1 = actuator_gamma(a) * flow;
            Q2 = flow;
        } else {
            Q1 = flow;
            Q2 = flow / actuator_gamma(a);
        }
    } else if (xv >= 0.0) {
        Q1 = edges[0] * xv * orifice(p->Ps - P1, p->laminar_pressure);
        Q2 = edges[3] * xv * orifice(P2 - p->Pt, p->laminar_pressure);
    } else {
        Q1 = edges[1] * xv * orifice(P1 - p->Pt, p->laminar_pressure);
        Q2 = edges[2] * xv * orifice(p->Ps - P2, p->laminar_pressure);
    }
    const double leak = p->leakage * (P1 - P2);
    const double relief1 = P1 > p->Ps ? p->relief_coefficient * (P1 - p->Ps) : 0.0;
    const double relief2 = P2 > p->Ps ? p->relief_coefficient * (P2 - p->Ps) : 0.0;
    /* piston: end stops and friction */
    double stop;
    if (L > p->L_max)
        stop = p->stop_stiffness * (L - p->L_max) + p->stop_damping * v;
    else if (L < p->L_min)
        stop = p->stop_stiffness * (L - p->L_min) + p->stop_damping * v;
    else
        stop = 0.0;
    /* (Python's `if p.coulomb_friction`: also true for NaN) */
    const double friction =
        a->c * v + (p->coulomb_friction != 0.0 ? p->coulomb_friction * tanh(v / p->stribeck_velocity) : 0.0);
    const double accel = (P1 * a->A1 - P2 * a->A2 - friction - a->ks * L - stop) / a->m + d1 / a->ks;
    dstate[0] = v;
    dstate[1] = accel;
    dstate[2] = hf_bulk_modulus(P1, p) / V1 * (Q1 - a->A1 * v - leak - relief1) + d2 / (2.0 * a->A1);
    dstate[3] = hf_bulk_modulus(P2, p) / V2 * (a->A2 * v - Q2 + leak - relief2) - d2 / (2.0 * a->A2);
    dstate[4] = dxv;
    dstate[5] = dwv;
    return MODEL_OK;
}

/* ---- the stepping model PlantHF ---- */

void plant_hf_reset(const PlantHFParameters *p, double state[6])
{
    double pressures[2];
    if (p->start_at_rest) {
        rest_pressures(p, pressures);
    } else {
        pressures[0] = p->P1_0;
        pressures[1] = p->P2_0;
    }
    state[0] = p->L0;
    state[1] = p->v0;
    state[2] = pressures[0];
    state[3] = pressures[1];
    state[4] = 0.0;
    state[5] = 0.0;
}

typedef struct {
    double v_in;
    const PlantHFParameters *params;
    const double *edges;
    double d1, d2;
} HFArgs;

static ModelStatus hf_step_rhs(const double *x, double *dx, const void *args, char *message, size_t size)
{
    const HFArgs *a = (const HFArgs *)args;
    return hf_rhs(x, a->v_in, a->params, a->edges, a->d1, a->d2, dx, message, size);
}

ModelStatus plant_hf_advance(const PlantHFParameters *p, const double edges[4], double state[6], double step,
                             double v_in, double d1, double d2, char *message, size_t size)
{
    int n;
    ModelStatus status = rk4_substeps(step, p->max_step, &n, message, size);
    if (status != MODEL_OK) return status;
    HFArgs args;
    args.v_in = v_in;
    args.params = p;
    args.edges = edges;
    args.d1 = d1;
    args.d2 = d2;
    status = rk4_advance(hf_step_rhs, state, 6, step, n, &args, message, size);
    if (status != MODEL_OK) return status;
    if (!p->valve_dynamics) {
        state[4] = hf_valve_command(v_in, p);
        state[5] = 0.0;
    } else {
        /* Python's min(max(xv, -1.0), 1.0): a NaN stays NaN */
        double xv = state[4];
        if (-1.0 > xv) xv = -1.0;
        if (1.0 < xv) xv = 1.0;
        state[5] = xv == state[4] ? state[5] : 0.0;
        state[4] = xv;
    }
    return MODEL_OK;
}

void plant_hf_outputs(const PlantHFParameters *p, const double state[6], double outputs[8])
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
    outputs[7] = state[4];
}

/* ---- FMU EHSPlantHF (ehsfmu.fmi.adapter.SteppedPlant around PlantHF) ---- */

static void publish(EHSPlantHFInstance *m)
{
    double out[8];
    plant_hf_outputs(&m->params, m->state, out);
    m->io.F = out[0];
    m->io.dF = out[1];
    m->io.Fh = out[2];
    m->io.L = out[3];
    m->io.v = out[4];
    m->io.P1 = out[5];
    m->io.P2 = out[6];
    m->io.xv = out[7];
}

ModelStatus EHSPlantHF_initialize(EHSPlantHFInstance *m, double start_time, char *message, size_t size)
{
    const PlantHFParameters *p = &m->params;
    const ActuatorParameters *a = &p->actuator;
    char b0[32], b1[32], b2[32], b3[32];
    (void)start_time;
    /* PlantHFParameters.__post_init__ */
    /* both rest pressures strictly between Pt and Ps: the edge coefficients divide by their drops */
    double rest[2];
    rest_pressures(p, rest);
    if (!(p->Pt < rest[0] && rest[0] < p->Ps && p->Pt < rest[1] && rest[1] < p->Ps)) {
        const double gamma = actuator_gamma(a);
        const double ratio = gamma > 1.0 / gamma ? gamma : 1.0 / gamma;
        return model_fail(MODEL_ERROR, message, size,
                          "Ps = %s, Pt = %s are invalid: allowed Ps > %s * Pt (gamma = A1/A2 = %s: both rest "
                          "pressures between Pt and Ps)",
                          repr_double(p->Ps, b0), repr_double(p->Pt, b1), format_g(ratio, 6, b2),
                          format_g(gamma, 6, b3));
    }
    const double low = -a->V01 / a->A1, high = a->V02 / a->A2;
    if (!(low < p->L_min && p->L_min < p->L_max && p->L_max < high))
        return model_fail(MODEL_ERROR, message, size,
                          "L_min = %s, L_max = %s are invalid: allowed %s < L_min < L_max < %s m "
                          "(both chambers keep a volume)",
                          repr_double(p->L_min, b0), repr_double(p->L_max, b1), format_g(low, 6, b2),
                          format_g(high, 6, b3));
    if (!(p->L_min <= p->L0 && p->L0 <= p->L_max))
        return model_fail(MODEL_ERROR, message, size,
                          "L0 = %s is invalid: allowed range L_min <= L0 <= L_max (%s .. %s m)",
                          repr_double(p->L0, b0), format_g(p->L_min, 6, b1), format_g(p->L_max, 6, b2));
    /* PlantHF(params): a failure of the model's construction is an error, not a discard */
    if (edge_coefficients(p, m->edges, message, size) != MODEL_OK) return MODEL_ERROR;
    plant_hf_reset(p, m->state);
    publish(m);
    return MODEL_OK;
}

ModelStatus EHSPlantHF_step(EHSPlantHFInstance *m, double time, double step_size, char *message, size_t size)
{
    (void)time;
    ModelStatus status =
        plant_hf_advance(&m->params, m->edges, m->state, step_size, m->io.Vin, m->io.d1, m->io.d2, message, size);
    if (status != MODEL_OK) return status;
    publish(m);
    return MODEL_OK;
}
