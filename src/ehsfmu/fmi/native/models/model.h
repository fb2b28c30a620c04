/* The model interface of the native edition: what a model file offers the FMI harness.
 *
 * A model knows no FMI version. Its FMU instance is one plain-data struct
 * (no pointers: the harness copies it for FMU states and serializes it as bytes):
 *
 *     typedef struct {
 *         <Model>Signals io;       inputs then outputs, generated from ehsfmu.models.interfaces
 *         <Parameters> params;     the parameter dataclass, generated from ehsfmu.models.parameters
 *         ...                      the model's own state
 *     } <Model>Instance;
 *
 * and two functions:
 *
 *     ModelStatus <Model>_initialize(<Model>Instance *m, double start_time, char *message, size_t size);
 *         Called at the end of initialization, after the harness has checked every
 *         parameter against the range of its dataclass field. Checks what involves
 *         several parameters (the dataclass's __post_init__), builds the model's state
 *         and publishes the outputs at start_time.
 *
 *     ModelStatus <Model>_step(<Model>Instance *m, double time, double step_size, char *message, size_t size);
 *         One communication step from `time`, inputs held; publishes the outputs at
 *         time + step_size. The harness has checked the step size, the time and that
 *         every input is finite. On MODEL_DISCARD or MODEL_ERROR the harness restores
 *         the instance as it was before the call, so a model may fail half-way.
 *
 * MODEL_DISCARD is what the Python models raise as ArithmeticError (a numerical
 * failure such as a vanished chamber volume); MODEL_ERROR any other failure. The
 * message is what the pythonfmu edition logs for the Python model's exception
 * (ehsfmu.models.interfaces.failure_message): a ValueError's text as it is, any other
 * exception's text after its type name ("ChamberVolumeError: chamber volume vanished ...").
 */
#ifndef EHSFMU_MODEL_H
#define EHSFMU_MODEL_H

#include <stddef.h>

typedef enum { MODEL_OK = 0, MODEL_DISCARD = 1, MODEL_ERROR = 2 } ModelStatus;

/* Python's messages of the arithmetic errors the models can meet, as the FMUs log them. */
#define ZERO_DIVISION_ERROR "ZeroDivisionError: float division by zero"
#define OVERFLOW_ERROR "OverflowError: (34, 'Numerical result out of range')"

/* Writes a printf-style message into message[size] and returns `status`. */
ModelStatus model_fail(ModelStatus status, char *message, size_t size, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Python's repr() of a float (shortest text that reads back to the same double,
 * '1200.0', '1e-05', 'inf', 'nan'), so messages match the Python models' f"{x!r}". */
const char *repr_double(double value, char buffer[32]);

/* Python's float x ** y: libm's pow, called at run time. GCC turns pow(x, 2.0) into x*x even
 * without fast-math, and glibc's pow(x, 2.0) differs from x*x in the last bit for about 0.1 % of
 * arguments; Python calls pow. Overflow gives inf here (Python raises OverflowError: callers
 * that can overflow check isinf). */
double python_pow(double x, double y);

/* python_pow, with Python's OverflowError (MODEL_DISCARD, OVERFLOW_ERROR) for a finite x ** y
 * that overflows. */
ModelStatus checked_pow(double x, double y, double *result, char *message, size_t size);

/* Python's format(value, spec) for the 'g' specs the models' messages use: "%.<digits>g". */
const char *format_g(double value, int digits, char buffer[32]);

#endif
