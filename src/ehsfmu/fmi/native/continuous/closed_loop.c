/* The continuous closed loop solved by CVODE: the C twin of the right-hand side of
 * ehsfmu.studies.continuous (see closed_loop.h). Every model function is the one the FMUs
 * use, so the loop evaluates what the Python models evaluate, operation by operation. */
#include "closed_loop.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "backstepping.h"
#include "control.h"
#include "disturbance.h"
#include "observers.h"
#include "pi_control.h"
#include "plant.h"
#include "reference.h"

/* SUNDIALS constants (cvode.h, sundials_types.h of SUNDIALS 7). */
#define CV_ADAMS 1
#define CV_NORMAL 1
#define CV_SUCCESS 0
#define CV_TSTOP_RETURN 1
#define SUN_COMM_NULL 0

/* The sampled-data design (design = 1, ehsfmu.models.sampled_control) is made for the communication step
 * it is called with: its feedback period, gains and reference model come from that step, so it has no
 * continuous-time form, and solving the loop of design 0 instead would answer another question. Refused
 * (MODEL_ERROR) with the ValueError text of ehsfmu.studies.continuous. */
static ModelStatus check_controller(const ClosedLoopControllerParameters *controller, char *message, size_t size)
{
    if (controller->kind == CLOSED_LOOP_HOSMC && controller->hosmc.design == 1)
        return model_fail(MODEL_ERROR, message, size,
                          "design = 1: the sampled-data design (ehsfmu.models.sampled_control) is made for the "
                          "communication step it is called with and has no continuous-time form; the continuous "
                          "closed loop solves design = 0");
    return MODEL_OK;
}

static int controller_states(const ClosedLoopControllerParameters *controller)
{
    switch (controller->kind) {
    case CLOSED_LOOP_PIOBC: return 4;
    case CLOSED_LOOP_PI: return 1;
    default: return 3;
    }
}

/* The controller's voltage on its state (the continuous_output of its Python model), the system
 * input its observer is driven with (HOSMC, PIOBC) or the PI's force error, the PI's limit flag,
 * and HOSMC's surface. */
typedef struct {
    double v_in;
    double observer_input;
    double error;
    int limited;
    double s;
} ControllerOutput;

static ModelStatus controller_output(const ClosedLoopControllerParameters *controller, const double *state, double y,
                                     const double reference[4], ControllerOutput *out, char *message, size_t size)
{
    ModelStatus status;
    out->s = NAN;
    if (controller->kind == CLOSED_LOOP_HOSMC) {
        const ControllerParameters *p = &controller->hosmc;
        double u;
        status = p->observer == 0 ? sliding_mode_control(state, reference, p, &u, &out->s, message, size)
                                  : sliding_mode_control_q(state, reference, p, &u, &out->s, message, size);
        if (status != MODEL_OK) return status;
        out->v_in = valve_voltage(u, state[1], p);
        out->observer_input = state[1] < 0.0 ? out->v_in * actuator_gamma(&p->nominal) : out->v_in;
        return MODEL_OK;
    }
    if (controller->kind == CLOSED_LOOP_PIOBC) {
        double voltage[2];
        if ((status = piobc_voltage(&controller->piobc, state, reference, voltage, message, size)) != MODEL_OK)
            return status;
        out->v_in = voltage[0];
        out->observer_input = voltage[1];
        return MODEL_OK;
    }
    out->error = reference[0] - y;
    out->limited = pi_controller_voltage(&controller->pi, state[0], out->error, &out->v_in);
    return MODEL_OK;
}

/* The controller's state derivative (the continuous_rhs of its Python model). */
static ModelStatus controller_rhs(const ClosedLoopControllerParameters *controller, const double *state, double y,
                                  const ControllerOutput *out, const double *gains, const PioGains *pio,
                                  double *derivative, char *message, size_t size)
{
    if (controller->kind == CLOSED_LOOP_HOSMC) {
        const ControllerParameters *p = &controller->hosmc;
        return p->observer == 0
                   ? high_gain_observer_rhs(state, y, out->observer_input, &p->nominal, gains, derivative, message, size)
                   : uncertain_observer_rhs(state, y, out->observer_input, &p->nominal, gains, derivative, message,
                                            size);
    }
    if (controller->kind == CLOSED_LOOP_PIOBC)
        return pio_rhs(state, y, out->observer_input, &controller->piobc.nominal, pio, derivative, message, size);
    derivative[0] = (double)out->limited * out->error <= 0.0 ? controller->pi.Ki * out->error : 0.0;
    return MODEL_OK;
}

/* What the right-hand side needs besides the state: the parameters and the observer gains. */
typedef struct {
    const PlantParameters *plant;
    const ClosedLoopControllerParameters *controller;
    const ReferenceParameters *reference;
    const DisturbanceParameters *disturbance;
    double gains[3];
    PioGains pio;
    const CvodeApi *api;
    int n_states;
    ModelStatus status;
    char *message;
    size_t size;
} LoopData;

static void observer_gains(LoopData *data)
{
    const ClosedLoopControllerParameters *controller = data->controller;
    memset(data->gains, 0, sizeof data->gains);
    memset(&data->pio, 0, sizeof data->pio);
    if (controller->kind == CLOSED_LOOP_HOSMC) {
        if (controller->hosmc.observer == 0)
            high_gain_observer_gains(controller->hosmc.eps, &controller->hosmc.nominal, data->gains);
        else
            chain_observer_gains(controller->hosmc.eps, data->gains);
    } else if (controller->kind == CLOSED_LOOP_PIOBC) {
        PIOBC piobc;
        piobc_init(&piobc, &controller->piobc);
        data->pio = piobc.gains;
    }
}

/* The loop's data for these parameters, with the observer's gains (everything else zero). */
static void loop_data(LoopData *data, const PlantParameters *plant, const ClosedLoopControllerParameters *controller,
                      const ReferenceParameters *reference, const DisturbanceParameters *disturbance)
{
    memset(data, 0, sizeof *data);
    data->plant = plant;
    data->controller = controller;
    data->reference = reference;
    data->disturbance = disturbance;
    observer_gains(data);
}

static ModelStatus loop_rhs(const LoopData *data, double t, const double *state, double *derivative, char *message,
                            size_t size)
{
    double reference[4], d[2] = {0.0, 0.0};
    ControllerOutput out;
    ModelStatus status;
    reference_signal(t, data->reference, reference);
    if ((status = controller_output(data->controller, state + 3, state[0], reference, &out, message, size)) !=
        MODEL_OK)
        return status;
    if (data->disturbance) disturbance_signal(t, data->disturbance, d);
    if ((status = reduced_rhs(state, plant_valve_voltage(data->plant, out.v_in), &data->plant->actuator, d[0], d[1],
                              derivative, message, size)) != MODEL_OK)
        return status;
    return controller_rhs(data->controller, state + 3, state[0], &out, data->gains, &data->pio, derivative + 3,
                          message, size);
}

ModelStatus closed_loop_rhs(double t, const double *state, const PlantParameters *plant,
                            const ClosedLoopControllerParameters *controller, const ReferenceParameters *reference,
                            const DisturbanceParameters *disturbance, double *derivative, char *message, size_t size)
{
    LoopData data;
    ModelStatus status = check_controller(controller, message, size);
    if (status != MODEL_OK) return status;
    loop_data(&data, plant, controller, reference, disturbance);
    return loop_rhs(&data, t, state, derivative, message, size);
}

ModelStatus closed_loop_initial_state(const PlantParameters *plant, const ClosedLoopControllerParameters *controller,
                                      double *state, int *n_states, char *message, size_t size)
{
    const double pressure_state[4] = {plant->L0, plant->v0, plant->P1_0, plant->P2_0};
    ModelStatus refused = check_controller(controller, message, size);
    if (refused != MODEL_OK) return refused;
    memset(state, 0, CLOSED_LOOP_MAX_STATES * sizeof *state);
    reduced_from_pressure(pressure_state, &plant->actuator, state);
    *n_states = 3 + controller_states(controller);
    if (controller->kind == CLOSED_LOOP_HOSMC) {
        HOSMC hosmc;
        ModelStatus status = hosmc_build(&hosmc, &controller->hosmc, message, size);
        if (status != MODEL_OK) return status;
        memcpy(state + 3, hosmc.estimate, sizeof hosmc.estimate);
    } else if (controller->kind == CLOSED_LOOP_PIOBC) {
        PIOBC piobc;
        piobc_init(&piobc, &controller->piobc);
        memcpy(state + 3, piobc.estimate, sizeof piobc.estimate);
    }
    return MODEL_OK;
}

ModelStatus closed_loop_output(double t, const double *state, const PlantParameters *plant,
                               const ClosedLoopControllerParameters *controller,
                               const ReferenceParameters *reference, double *row, char *message, size_t size)
{
    ControllerOutput out;
    ModelStatus status;
    (void)plant;
    if ((status = check_controller(controller, message, size)) != MODEL_OK) return status;
    reference_signal(t, reference, row + 6);
    if ((status = controller_output(controller, state + 3, state[0], row + 6, &out, message, size)) != MODEL_OK)
        return status;
    memcpy(row, state, 3 * sizeof *state);
    if (controller->kind == CLOSED_LOOP_HOSMC)
        estimate_in_x(state + 3, &controller->hosmc, row + 3);
    else if (controller->kind == CLOSED_LOOP_PIOBC)
        memcpy(row + 3, state + 3, 3 * sizeof *state);
    else
        row[3] = row[4] = row[5] = NAN;
    row[10] = out.v_in;
    row[11] = out.s;
    return MODEL_OK;
}

/* CVODE's right-hand side: the loop's, a failure of the model stops the solve (its message kept). */
static int cvode_rhs(double t, SunVector y, SunVector ydot, void *user_data)
{
    LoopData *data = (LoopData *)user_data;
    const double *state = data->api->N_VGetArrayPointer(y);
    double *derivative = data->api->N_VGetArrayPointer(ydot);
    ModelStatus status = loop_rhs(data, t, state, derivative, data->message, data->size);
    if (status != MODEL_OK) {
        data->status = status;
        return -1;
    }
    return 0;
}

/* CVODE's errors go into the message of the solve instead of stderr. */
static void cvode_error(int line, const char *function, const char *file, const char *text, int code,
                        void *user_data, SunContext context)
{
    LoopData *data = (LoopData *)user_data;
    (void)line;
    (void)file;
    (void)context;
    if (data->status == MODEL_OK) {
        data->status = MODEL_ERROR;
        snprintf(data->message, data->size, "CVODE %s (%d): %s", function, code, text);
    }
}

ModelStatus closed_loop_solve(const CvodeApi *api, const PlantParameters *plant,
                              const ClosedLoopControllerParameters *controller, const ReferenceParameters *reference,
                              const DisturbanceParameters *disturbance, const ClosedLoopSettings *settings,
                              const double *times, size_t n, double *rows, long stats[2], char *message,
                              size_t size)
{
    LoopData data;
    SunContext context = NULL;
    SunVector y = NULL;
    void *memory = NULL, *nonlinear = NULL;
    double initial[CLOSED_LOOP_MAX_STATES], t_reached = 0.0;
    size_t k;
    ModelStatus status;

    loop_data(&data, plant, controller, reference, disturbance);
    data.api = api;
    data.message = message;
    data.size = size;
    stats[0] = stats[1] = 0;
    if ((status = closed_loop_initial_state(plant, controller, initial, &data.n_states, message, size)) != MODEL_OK)
        return status;
    if (n == 0) return MODEL_OK;
    if ((status = closed_loop_output(times[0], initial, plant, controller, reference, rows, message, size)) !=
        MODEL_OK)
        return status;
    if (n == 1) return MODEL_OK;

    if (api->SUNContext_Create(SUN_COMM_NULL, &context) != 0) {
        snprintf(message, size, "CVODE: SUNContext_Create failed");
        return MODEL_ERROR;
    }
    api->SUNContext_ClearErrHandlers(context);
    api->SUNContext_PushErrHandler(context, cvode_error, &data);
    y = api->N_VNew_Serial(data.n_states, context);
    memory = api->CVodeCreate(CV_ADAMS, context);
    if (y && memory) {
        memcpy(api->N_VGetArrayPointer(y), initial, (size_t)data.n_states * sizeof *initial);
        nonlinear = api->SUNNonlinSol_FixedPoint(y, 0, context);
    }
    if (!y || !memory || !nonlinear || api->CVodeInit(memory, cvode_rhs, times[0], y) != CV_SUCCESS ||
        api->CVodeSetUserData(memory, &data) != CV_SUCCESS ||
        api->CVodeSStolerances(memory, settings->rtol, settings->atol) != CV_SUCCESS ||
        api->CVodeSetMaxStep(memory, settings->max_step) != CV_SUCCESS ||
        api->CVodeSetMaxNumSteps(memory, settings->max_steps_per_output) != CV_SUCCESS ||
        api->CVodeSetStopTime(memory, times[n - 1]) != CV_SUCCESS ||
        api->CVodeSetNonlinearSolver(memory, nonlinear) != CV_SUCCESS ||
        api->CVodeSetMaxHnilWarns(memory, -1) != CV_SUCCESS) { /* a step too small fails, not printed */
        if (data.status == MODEL_OK) snprintf(message, size, "CVODE: the solver could not be set up");
        status = MODEL_ERROR;
    }
    for (k = 1; k < n && status == MODEL_OK; ++k) {
        int flag = api->CVode(memory, times[k], y, &t_reached, CV_NORMAL);
        if (flag != CV_SUCCESS && flag != CV_TSTOP_RETURN) {
            status = data.status != MODEL_OK ? data.status : MODEL_ERROR;
            if (data.status == MODEL_OK)
                snprintf(message, size, "CVODE failed with flag %d at t = %.6g s", flag, t_reached);
            break;
        }
        status = closed_loop_output(times[k], api->N_VGetArrayPointer(y), plant, controller, reference,
                                    rows + k * CLOSED_LOOP_COLUMNS, message, size);
    }
    if (memory) {
        api->CVodeGetNumSteps(memory, &stats[0]);
        api->CVodeGetNumRhsEvals(memory, &stats[1]);
    }
    if (nonlinear) api->SUNNonlinSolFree(nonlinear);
    if (memory) api->CVodeFree(&memory);
    if (y) api->N_VDestroy(y);
    api->SUNContext_Free(&context);
    return status;
}
