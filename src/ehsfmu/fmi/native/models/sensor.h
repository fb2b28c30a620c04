/* The load cell between the plant and the controller: the C twin of ehsfmu.models.sensor. */
#ifndef EHSFMU_SENSOR_H
#define EHSFMU_SENSOR_H

#include <stddef.h>
#include <stdint.h>

#include "model.h"
#include "parameters.h"
#include "signals.h"

/* The longest delay line: the upper end of LoadCellParameters.delay_samples' range. */
#define LOAD_CELL_MAX_DELAY 16

/* splitmix64's finalizer mu (sensor.noise: a bijection of 64-bit words). */
uint64_t splitmix64(uint64_t z);

/* kappa = mu(seed + gamma64): the key of the noise of a seed. */
uint64_t noise_key(uint64_t seed);

/* The standard Gaussian g_k of sample k for a key (Box-Muller, the cosine branch). */
double noise_sample(uint64_t key, uint64_t k);

/* The state of ehsfmu.models.sensor.LoadCell (its parameters are passed to each call). The delay line is
 * a ring indexed by the sample counter: before sample k, delay_line[(k + i) % d] is r_{k-d+i}, oldest first
 * (i = 0 .. d-1, d = delay_samples). No index of its own: any bytes of a restored state stay in bounds. */
typedef struct {
    uint64_t key;       /* kappa of the seed */
    uint64_t count;     /* k of the next sample */
    double step;        /* h_k: the step that ends at the next sample [s] */
    double filtered;    /* y_{k-1} [N] */
    double delay_line[LOAD_CELL_MAX_DELAY];
    double noise;       /* sigma g_k of the last sample [N] */
    double reading;     /* F_meas of the last sample [N] */
} LoadCell;

/* LoadCell.__init__ and reset: the key of the seed, no sample yet. */
void load_cell_reset(LoadCell *c, const LoadCellParameters *p);

/* LoadCell.advance: one communication step of `step` [s] ends at the next sample. */
void load_cell_advance(LoadCell *c, double step);

/* LoadCell.sample: the reading of the force at sample k into *reading; the next sample is k + 1.
 * MODEL_ERROR with Python's "math domain error" when the reading to quantize is infinite (a force and
 * a bias near the largest double), as math.remainder raises there. */
ModelStatus load_cell_sample(LoadCell *c, const LoadCellParameters *p, double force, double *reading,
                             char *message, size_t size);

/* FMU LoadCell (ehsfmu.fmi.adapter.SampledSensor; outputs F_meas, noise). */
typedef struct {
    LoadCellSignals io;
    LoadCellParameters params;
    LoadCell sensor;
} LoadCellInstance;

ModelStatus LoadCell_initialize(LoadCellInstance *m, double start_time, char *message, size_t size);
ModelStatus LoadCell_step(LoadCellInstance *m, double time, double step_size, char *message, size_t size);

#endif
