/* Fixed-step RK4, ehsfmu.models.integrators (see integrators.h). */
#include "integrators.h"

#include <math.h>
#include <string.h>

ModelStatus rk4_advance(RightHandSide rhs, double *state, int size, double step, int n, const void *args,
                        char *message, size_t message_size)
{
    double x[RK4_MAX_STATES], probe[RK4_MAX_STATES];
    double a[RK4_MAX_STATES], b[RK4_MAX_STATES], c[RK4_MAX_STATES], d[RK4_MAX_STATES];
    const double delta = step / n;
    const double half = 0.5 * delta;
    const double sixth = delta / 6.0;
    ModelStatus status;
    memcpy(x, state, (size_t)size * sizeof(double));
    for (int k = 0; k < n; k++) {
        if ((status = rhs(x, a, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + half * a[i];
        if ((status = rhs(probe, b, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + half * b[i];
        if ((status = rhs(probe, c, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + delta * c[i];
        if ((status = rhs(probe, d, args, message, message_size)) != MODEL_OK) return status;
        /* the Python version's order of operations: its unrolled 3- and 4-state forms add
         * 2 (b + c), its general form 2 b + 2 c */
        if (size == 3 || size == 4)
            for (int i = 0; i < size; i++) x[i] += sixth * (a[i] + 2.0 * (b[i] + c[i]) + d[i]);
        else
            for (int i = 0; i < size; i++) x[i] = x[i] + sixth * (a[i] + 2.0 * b[i] + 2.0 * c[i] + d[i]);
    }
    memcpy(state, x, (size_t)size * sizeof(double));
    return MODEL_OK;
}

ModelStatus rk4_timed(TimedRightHandSide rhs, double *state, int size, double step, int n, const void *args,
                      char *message, size_t message_size)
{
    double x[RK4_MAX_STATES], probe[RK4_MAX_STATES];
    double a[RK4_MAX_STATES], b[RK4_MAX_STATES], c[RK4_MAX_STATES], d[RK4_MAX_STATES];
    const double delta = step / n;
    const double half = 0.5 * delta;
    const double sixth = delta / 6.0;
    ModelStatus status;
    memcpy(x, state, (size_t)size * sizeof(double));
    for (int j = 0; j < n; j++) {
        const double t = (double)j * delta;
        const double middle = t + half;
        if ((status = rhs(t, x, a, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + half * a[i];
        if ((status = rhs(middle, probe, b, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + half * b[i];
        if ((status = rhs(middle, probe, c, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) probe[i] = x[i] + delta * c[i];
        if ((status = rhs(t + delta, probe, d, args, message, message_size)) != MODEL_OK) return status;
        for (int i = 0; i < size; i++) x[i] = x[i] + sixth * (a[i] + 2.0 * (b[i] + c[i]) + d[i]);
    }
    memcpy(state, x, (size_t)size * sizeof(double));
    return MODEL_OK;
}

ModelStatus rk4_substeps(double step, double max_step, int *n, char *message, size_t size)
{
    const double ratio = step / max_step - 1e-9;
    if (!(ratio <= RK4_MAX_SUBSTEPS)) {
        char a[32], b[32], c[32];
        return model_fail(MODEL_ERROR, message, size,
                          "communication step size = %s is invalid with max_step = %s: allowed range <= %d * "
                          "max_step = %s s (at most %d RK4 sub-steps per step)",
                          repr_double(step, a), repr_double(max_step, b), RK4_MAX_SUBSTEPS,
                          repr_double((double)RK4_MAX_SUBSTEPS * max_step, c), RK4_MAX_SUBSTEPS);
    }
    const double count = ceil(ratio);
    *n = count < 1.0 ? 1 : (int)count;
    return MODEL_OK;
}
