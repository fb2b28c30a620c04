/* The C math library's functions the native models call, on arguments read from standard input,
 * printed bit by bit, so that the libm of one platform (glibc, MinGW-w64/msvcrt, glibc on aarch64)
 * can be compared with another's.
 *
 * Input: one line per call, `FUNCTION X [Y]` with X and Y the 64 bits of an IEEE double in hex
 * (FUNCTION one of sin cos exp expm1 log tanh pow sqrt).
 * Output: one line per call, the 64 bits of the result in hex.
 */
#include <inttypes.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

static double from_bits(uint64_t bits) {
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static uint64_t to_bits(double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

int main(void) {
    char name[16];
    uint64_t x_bits, y_bits;
    while (scanf("%15s %" SCNx64, name, &x_bits) == 2) {
        const double x = from_bits(x_bits);
        double result;
        if (strcmp(name, "pow") == 0) {
            if (scanf("%" SCNx64, &y_bits) != 1) return 2;
            result = pow(x, from_bits(y_bits));
        } else if (strcmp(name, "sin") == 0) result = sin(x);
        else if (strcmp(name, "cos") == 0) result = cos(x);
        else if (strcmp(name, "exp") == 0) result = exp(x);
        else if (strcmp(name, "expm1") == 0) result = expm1(x);
        else if (strcmp(name, "log") == 0) result = log(x);
        else if (strcmp(name, "tanh") == 0) result = tanh(x);
        else if (strcmp(name, "sqrt") == 0) result = sqrt(x);
        else return 2;
        printf("%016" PRIx64 "\n", to_bits(result));
    }
    return 0;
}
