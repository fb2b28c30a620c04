/* Fixed-step classical RK4 with sub-steps: the C twin of ehsfmu.models.integrators.
 *
 * rk4_advance(rhs, state, size, step, n, args): n equal sub-steps delta = step/n of
 *     k1 = f(x), k2 = f(x + delta/2 k1), k3 = f(x + delta/2 k2), k4 = f(x + delta k3),
 *     x <- x + delta/6 (k1 + 2 (k2 + k3) + k4)     (3 and 4 states)
 *     x <- x + delta/6 (k1 + 2 k2 + 2 k3 + k4)     (other sizes)
 * with the same order of operations as the Python version (bit-identical results).
 * A right-hand side returns MODEL_OK or a failure with its message; the state is
 * then left as it was before the call.
 */
#ifndef EHSFMU_INTEGRATORS_H
#define EHSFMU_INTEGRATORS_H

#include "model.h"

#define RK4_MAX_STATES 8

typedef ModelStatus (*RightHandSide)(const double *x, double *dx, const void *args, char *message, size_t size);

ModelStatus rk4_advance(RightHandSide rhs, double *state, int size, double step, int n, const void *args,
                        char *message, size_t message_size);

/* rk4_advance passing the time within the step (j*delta, +delta/2, +delta) to the right-hand side:
 * the twin of ehsfmu.models.integrators.rk4_timed (3- or 4-state order of operations for any size). */
typedef ModelStatus (*TimedRightHandSide)(double t, const double *x, double *dx, const void *args, char *message,
                                          size_t size);

ModelStatus rk4_timed(TimedRightHandSide rhs, double *state, int size, double step, int n, const void *args,
                      char *message, size_t message_size);

/* Most RK4 sub-steps of one communication step (ehsfmu.models.integrators.MAX_SUBSTEPS). */
#define RK4_MAX_SUBSTEPS 100000

/* Number of RK4 sub-steps for a step of `step` with sub-steps of at most `max_step`:
 * max(1, ceil(step / max_step - 1e-9)), as ehsfmu.models.integrators.substeps computes it;
 * a step that needs more than RK4_MAX_SUBSTEPS is refused (MODEL_ERROR, the ValueError's text
 * naming the step and max_step) and *n is left as it was. */
ModelStatus rk4_substeps(double step, double max_step, int *n, char *message, size_t size);

#endif
