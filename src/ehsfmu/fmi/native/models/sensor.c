/* The load cell between the plant and the controller: ehsfmu.models.sensor in C.
 *
 * Sampled at the communication points: sample 0 at the end of initialization, sample k at the end of
 * the k-th step, from the force F_k at the input then. Per sample (a stage whose parameter is zero is
 * skipped, so with every parameter zero the reading is the force bit for bit):
 *
 *     x_k      = F_k + sigma g_k                               noise
 *     y_k      = a_k y_{k-1} + (1 - a_k) x_k,  y_0 = x_0,
 *                a_k = exp(-2 pi fc h_k)                       anti-alias filter
 *     b_k      = y_k + bias                                    bias
 *     c_k      = min(max(b_k, -full_scale), full_scale)        ADC range
 *     r_k      = c_k - remainder(c_k, q)                       quantization (IEEE remainder: exact)
 *     F_meas,k = r_{max(k-d, 0)}                               delay of d whole samples
 *
 * Noise, counter-based (sample k is a function of the seed s and k alone), all integers mod 2^64:
 *
 *     kappa  = mu(s + gamma64),  z_kj = mu(kappa + (2k + j + 1) gamma64),  j = 0, 1,
 *     u1     = (floor(z_k0 / 2^11) + 1) 2^-53,  u2 = floor(z_k1 / 2^11) 2^-53,
 *     g_k    = sqrt(-2 ln u1) cos(2 pi u2)
 *
 * with splitmix64's finalizer mu. Same operations in the same order as the Python module, the same libm
 * functions: the results are bit-identical.
 */
#include "sensor.h"

#include <math.h>

/* splitmix64's increment, the golden ratio's 64-bit fraction. */
static const uint64_t GOLDEN_GAMMA = UINT64_C(0x9E3779B97F4A7C15);
/* 2 pi as one double (the Python module's TWO_PI). */
static const double TWO_PI = 6.283185307179586;

uint64_t splitmix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

uint64_t noise_key(uint64_t seed)
{
    return splitmix64(seed + GOLDEN_GAMMA);
}

double noise_sample(uint64_t key, uint64_t k)
{
    const uint64_t z0 = splitmix64(key + (2 * k + 1) * GOLDEN_GAMMA);
    const uint64_t z1 = splitmix64(key + (2 * k + 2) * GOLDEN_GAMMA);
    /* both integers are below 2^53 + 1: exact as doubles, and the scaling by 2^-53 is exact */
    const double u1 = (double)((z0 >> 11) + 1) * 0x1p-53;
    const double u2 = (double)(z1 >> 11) * 0x1p-53;
    return sqrt(-2.0 * log(u1)) * cos(TWO_PI * u2);
}

void load_cell_reset(LoadCell *c, const LoadCellParameters *p)
{
    c->key = noise_key((uint64_t)p->seed);
    c->count = 0;
    c->step = 0.0;
    c->filtered = 0.0;
    for (int i = 0; i < LOAD_CELL_MAX_DELAY; i++) c->delay_line[i] = 0.0;
    c->noise = 0.0;
    c->reading = 0.0;
}

void load_cell_advance(LoadCell *c, double step)
{
    c->step = step;
}

ModelStatus load_cell_sample(LoadCell *c, const LoadCellParameters *p, double force, double *reading,
                             char *message, size_t size)
{
    const uint64_t k = c->count;
    double x = force;
    double noise = 0.0;
    if (p->noise_std > 0.0) {
        noise = p->noise_std * noise_sample(c->key, k);
        x = x + noise;
    }
    if (p->filter_cutoff > 0.0 && k > 0) {
        const double a = exp(-TWO_PI * p->filter_cutoff * c->step);
        x = a * c->filtered + (1.0 - a) * x;
    }
    const double filtered = x;
    if (p->bias != 0.0) x = x + p->bias;
    if (p->full_scale > 0.0) {
        if (x > p->full_scale)
            x = p->full_scale;
        else if (x < -p->full_scale)
            x = -p->full_scale;
    }
    if (p->resolution > 0.0) {
        if (isinf(x)) return model_fail(MODEL_ERROR, message, size, "math domain error");
        x = x - remainder(x, p->resolution);
    }
    /* the state changes only once the sample cannot fail (the harness restores a failed step anyway) */
    c->noise = noise;
    c->filtered = filtered;
    if (p->delay_samples > 0) {
        const uint64_t d = (uint64_t)p->delay_samples; /* 1 .. LOAD_CELL_MAX_DELAY: checked by the harness */
        const uint64_t oldest = k % d;                  /* r_{k-d}, which r_k replaces */
        if (k == 0)
            for (uint64_t i = 0; i < d; i++) c->delay_line[i] = x;
        c->reading = c->delay_line[oldest];
        c->delay_line[oldest] = x;
    } else {
        c->reading = x;
    }
    c->count = k + 1;
    *reading = c->reading;
    return MODEL_OK;
}

/* ---- FMU LoadCell (ehsfmu.fmi.adapter.SampledSensor) ---- */

/* SampledSensor._publish: sample the input F, then the diagnostic (the noise of the sample). */
static ModelStatus publish(LoadCellInstance *m, char *message, size_t size)
{
    double reading;
    const ModelStatus status = load_cell_sample(&m->sensor, &m->params, m->io.F, &reading, message, size);
    if (status != MODEL_OK) return status;
    m->io.F_meas = reading;
    m->io.noise = m->sensor.noise;
    return MODEL_OK;
}

/* The model built from the parameters (no cross-field checks in LoadCellParameters), sample 0 at start. */
ModelStatus LoadCell_initialize(LoadCellInstance *m, double start_time, char *message, size_t size)
{
    (void)start_time;
    load_cell_reset(&m->sensor, &m->params);
    return publish(m, message, size);
}

/* The step ends at the next sample: the held input F is sampled there. */
ModelStatus LoadCell_step(LoadCellInstance *m, double time, double step_size, char *message, size_t size)
{
    (void)time;
    load_cell_advance(&m->sensor, step_size);
    return publish(m, message, size);
}
