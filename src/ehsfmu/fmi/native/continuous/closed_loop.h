/* The continuous closed loop of ehsfmu.studies.continuous in C, solved by SUNDIALS CVODE:
 * plant (4)/(31), observer (8)/(34) with law (22)/(37), or the baselines PIOBC and PI, in their
 * continuous-time forms (no sampling, no hold), built from the C twins of native/models/.
 *
 * SUNDIALS comes as a shared library that this file does not link against: the caller passes
 * the CVODE functions it uses in a CvodeApi (ehsfmu.studies.continuous_compiled fills it from
 * the libraries scikit-sundae installs), so the library builds with the models' flags alone and
 * no SUNDIALS header. The prototypes are those of SUNDIALS 7 (sunrealtype double,
 * sunindextype int64_t, SUNComm int). */
#ifndef EHSFMU_CLOSED_LOOP_H
#define EHSFMU_CLOSED_LOOP_H

#include <stddef.h>
#include <stdint.h>

#include "model.h"
#include "parameters.h"

typedef void *SunContext;
typedef void *SunVector;
typedef int (*SunRhsFn)(double t, SunVector y, SunVector ydot, void *user_data);
typedef void (*SunErrHandlerFn)(int line, const char *function, const char *file, const char *message,
                                int code, void *user_data, SunContext context);

/* The SUNDIALS 7 functions the solve calls (names as in SUNDIALS, without the prefix of their library). */
typedef struct {
    int (*SUNContext_Create)(int comm, SunContext *context);
    int (*SUNContext_Free)(SunContext *context);
    int (*SUNContext_ClearErrHandlers)(SunContext context);
    int (*SUNContext_PushErrHandler)(SunContext context, SunErrHandlerFn handler, void *user_data);
    SunVector (*N_VNew_Serial)(int64_t length, SunContext context);
    double *(*N_VGetArrayPointer)(SunVector v);
    void (*N_VDestroy)(SunVector v);
    void *(*CVodeCreate)(int method, SunContext context);
    int (*CVodeInit)(void *memory, SunRhsFn rhs, double t0, SunVector y0);
    int (*CVodeSStolerances)(void *memory, double rtol, double atol);
    int (*CVodeSetUserData)(void *memory, void *user_data);
    int (*CVodeSetMaxStep)(void *memory, double max_step);
    int (*CVodeSetMaxNumSteps)(void *memory, long max_steps);
    int (*CVodeSetStopTime)(void *memory, double stop_time);
    int (*CVodeSetNonlinearSolver)(void *memory, void *solver);
    int (*CVodeSetMaxHnilWarns)(void *memory, int warnings);
    int (*CVode)(void *memory, double t_out, SunVector y, double *t_reached, int task);
    int (*CVodeGetNumSteps)(void *memory, long *steps);
    int (*CVodeGetNumRhsEvals)(void *memory, long *evaluations);
    void (*CVodeFree)(void **memory);
    void *(*SUNNonlinSol_FixedPoint)(SunVector y, int accelerators, SunContext context);
    int (*SUNNonlinSolFree)(void *solver);
} CvodeApi;

/* The controller of the loop (the kind of its parameter set, ehsfmu.studies.controllers). */
typedef enum { CLOSED_LOOP_HOSMC = 0, CLOSED_LOOP_PIOBC = 1, CLOSED_LOOP_PI = 2 } ClosedLoopController;

/* One controller's parameters; `kind` says which member is used. */
typedef struct {
    int kind;
    ControllerParameters hosmc;
    PIOBCParameters piobc;
    PIParameters pi;
} ClosedLoopControllerParameters;

/* The solver's settings: tolerances, largest step, and the step budget between two outputs. */
typedef struct {
    double rtol;
    double atol;
    double max_step;
    long max_steps_per_output;
} ClosedLoopSettings;

/* Columns of one output row: x (3), xhat in the plant coordinates (3), the reference and its
 * three derivatives (4), Vin, the estimated surface s (NaN for the baselines). */
#define CLOSED_LOOP_COLUMNS 12
/* Most states of the loop: the plant's three and a controller's (HOSMC 3, PIOBC 4, PI 1). */
#define CLOSED_LOOP_MAX_STATES 7

/* The loop's right-hand side at time t on state = (x, controller state) into derivative;
 * the number of states in *n_states when n_states is not NULL. */
ModelStatus closed_loop_rhs(double t, const double *state, const PlantParameters *plant,
                            const ClosedLoopControllerParameters *controller, const ReferenceParameters *reference,
                            const DisturbanceParameters *disturbance, double *derivative, char *message,
                            size_t size);

/* The initial state of the loop (plant from its initial pressures, the controller's initial
 * state) into state[CLOSED_LOOP_MAX_STATES]; its length into *n_states. */
ModelStatus closed_loop_initial_state(const PlantParameters *plant, const ClosedLoopControllerParameters *controller,
                                      double *state, int *n_states, char *message, size_t size);

/* The output row (CLOSED_LOOP_COLUMNS values) of the loop at time t on state. */
ModelStatus closed_loop_output(double t, const double *state, const PlantParameters *plant,
                               const ClosedLoopControllerParameters *controller,
                               const ReferenceParameters *reference, double *row, char *message, size_t size);

/* Solves the loop from t = 0 with CVODE (Adams, fixed-point iteration) and writes the output
 * row of each of the n times (increasing, times[0] = 0) into rows (n x CLOSED_LOOP_COLUMNS);
 * disturbance NULL means none. stats gets the number of steps and of right-hand-side
 * evaluations. MODEL_DISCARD with the model's message where the loop leaves the model's
 * domain (a vanished chamber volume), MODEL_ERROR with CVODE's message where the solver fails. */
ModelStatus closed_loop_solve(const CvodeApi *api, const PlantParameters *plant,
                              const ClosedLoopControllerParameters *controller, const ReferenceParameters *reference,
                              const DisturbanceParameters *disturbance, const ClosedLoopSettings *settings,
                              const double *times, size_t n, double *rows, long stats[2], char *message,
                              size_t size);

#endif
