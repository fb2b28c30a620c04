/* Disturbances of the uncertain system, eq. (31): ehsfmu.models.disturbance in C.
 *
 *     d1(t) = A1 cos(omega t)  [N/s2]  (mismatched, on dx2/dt)
 *     d2(t) = A2 cos(omega t)  [N/s]   (matched, on dx3/dt)
 */
#include "disturbance.h"

#include <math.h>

void disturbance_signal(double t, const DisturbanceParameters *p, double d[2])
{
    const double c = cos(p->omega * t);
    d[0] = p->d1_amplitude * c;
    d[1] = p->d2_amplitude * c;
}

/* ---- FMU DisturbanceSource (ehsfmu.fmi.adapter.TimeSignal) ---- */

/* Python's math.cos raises ValueError "math domain error" for an infinite omega*t (the range of
 * omega allows any finite value): MODEL_ERROR with that text, as ForceReference does for sin. */
static ModelStatus publish(DisturbanceSourceInstance *m, double t, char *message, size_t size)
{
    double d[2];
    if (isinf(m->params.omega * t)) return model_fail(MODEL_ERROR, message, size, "math domain error");
    disturbance_signal(t, &m->params, d);
    m->io.d1 = d[0];
    m->io.d2 = d[1];
    return MODEL_OK;
}

ModelStatus DisturbanceSource_initialize(DisturbanceSourceInstance *m, double start_time, char *message, size_t size)
{
    return publish(m, start_time, message, size);
}

ModelStatus DisturbanceSource_step(DisturbanceSourceInstance *m, double time, double step_size, char *message,
                                   size_t size)
{
    return publish(m, time + step_size, message, size);
}
