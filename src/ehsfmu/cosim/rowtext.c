/* Rows of doubles as CSV text, each value as C's and Python's "%.17g" print it, at a few tens of ns a value.
 *
 * printf's "%.17g" is exact (correctly rounded, ties to even) but slow: it works in multiple
 * precision. Here a value v = m 2^e (m an integer below 2^53) is scaled by a power of ten
 * known to 128 bits, 10^k ~ T 2^s with 2^127 <= T < 2^128 (T rounded down; the table is
 * computed exactly by the caller, ehsfmu/cosim/rowtext.py), so that x = v 10^k has 17 digits
 * before the point: x = m T 2^(e+s), a 181-bit product. The error of T is below 2^-127
 * relative, 2^-70 absolute on x < 2^57: the integer part and the rounding direction are exact
 * unless the fraction lies within 2^-54 of one half, where the value goes to snprintf (an
 * exact tie, or as good as one: about one value in 10^16 of random ones, and exactly
 * representable decimals such as 0.5 scaled to 18 digits). Then the 17 digits are laid out as
 * %g does: fixed notation for decimal exponents -4 <= X < 17, else d.ddde+XX; trailing zeros
 * and a bare point removed; "inf", "-inf", "nan" as printf writes them, and negative zero as "0" (printf's
 * "-0" reads as a sign a CSV reader does not expect of a zero).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#if defined(_WIN32)
#define ROWTEXT_EXPORT __declspec(dllexport)
#else
#define ROWTEXT_EXPORT __attribute__((visibility("default")))
#endif

/* Powers of ten 10^k = (high 2^64 + low) 2^shift, k = first_power .. first_power + n - 1. */
typedef struct {
    const uint64_t *high;
    const uint64_t *low;
    const int *shift;
    int first_power;
    int n;
} PowersOfTen;

/* Longest text of one value: sign, 17 digits, point, "e-308". */
enum { VALUE_CHARS = 25 };

typedef unsigned __int128 u128;

/* 64 bits of the 192-bit number words[2]:words[1]:words[0] from bit `position`, 0 <= position <= 128. */
static uint64_t bits_at(const uint64_t words[3], int position)
{
    const int word = position / 64, offset = position % 64;
    if (offset == 0) return words[word];
    return (words[word] >> offset) | (word < 2 ? words[word + 1] << (64 - offset) : 0);
}

/* The integer part of |v| 10^k and whether it rounds up; 0 if the rounding cannot be told (near a tie). */
static int scaled(uint64_t mantissa, int exponent, int k, const PowersOfTen *powers, uint64_t *integer,
                  int *round_up)
{
    const int index = k - powers->first_power;
    if (index < 0 || index >= powers->n) return 0;
    const u128 low = (u128)mantissa * powers->low[index], high = (u128)mantissa * powers->high[index];
    const u128 middle = (low >> 64) + (uint64_t)high;
    const uint64_t words[3] = {(uint64_t)low, (uint64_t)middle, (uint64_t)((high >> 64) + (middle >> 64))};
    const int point = -(exponent + powers->shift[index]); /* bits below the point */
    if (point < 64 || point > 192) return 0;
    *integer = bits_at(words, point);
    const uint64_t fraction = bits_at(words, point - 64);
    const uint64_t half = (uint64_t)1 << 63, margin = (uint64_t)1 << 10;
    if (fraction > half - margin && fraction < half + margin) return 0;
    *round_up = fraction > half;
    return 1;
}

/* The 17 significant digits of finite v > 0 and its decimal exponent X (v ~ d.ddd 10^X); 0 to fall back. */
static int digits17(double v, const PowersOfTen *powers, char digits[17], int *decimal_exponent)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    const int biased = (int)((bits >> 52) & 0x7ff);
    uint64_t mantissa = bits & (((uint64_t)1 << 52) - 1);
    int exponent = -1074;
    if (biased != 0) {
        mantissa |= (uint64_t)1 << 52;
        exponent = biased - 1075;
    }
    const uint64_t low_bound = 10000000000000000u, high_bound = 100000000000000000u; /* 10^16, 10^17 */
    /* floor(log10 v) from the binary exponent (78913 / 2^18 ~ log10 2): exact or one too small */
    const int binary_exponent = exponent + 63 - __builtin_clzll(mantissa);
    int x = binary_exponent >= 0 ? (binary_exponent * 78913) >> 18 : -((-binary_exponent * 78913 + 262143) >> 18);
    uint64_t n = 0;
    int round_up = 0, tries = 0;
    for (;;) {
        if (++tries > 3 || !scaled(mantissa, exponent, 16 - x, powers, &n, &round_up)) return 0;
        if (n >= high_bound) x += 1;
        else if (n < low_bound) x -= 1;
        else break;
    }
    n += (uint64_t)round_up;
    if (n == high_bound) {
        n = low_bound;
        x += 1;
    }
    /* 17 digits as 1 + 8 + 8: two divisions of the 64-bit number, the rest in 32 bits */
    uint32_t parts[2] = {(uint32_t)(n % 100000000u), (uint32_t)((n / 100000000u) % 100000000u)};
    digits[0] = (char)('0' + n / 10000000000000000u);
    for (int part = 0; part < 2; part++) {
        uint32_t value = parts[part];
        for (int i = 0; i < 8; i++) {
            digits[16 - 8 * part - i] = (char)('0' + value % 10u);
            value /= 10u;
        }
    }
    *decimal_exponent = x;
    return 1;
}

/* Writes v as "%.17g" would; returns the number of characters (at most VALUE_CHARS, no terminator). */
static size_t format_value(double v, const PowersOfTen *powers, char *out)
{
    char *p = out;
    if (isnan(v)) {
        memcpy(out, "nan", 3);
        return 3;
    }
    if (v == 0.0) { /* either zero */
        *p = '0';
        return 1;
    }
    if (signbit(v)) {
        *p++ = '-';
        v = -v;
    }
    if (isinf(v)) {
        memcpy(p, "inf", 3);
        return (size_t)(p - out) + 3;
    }
    char digits[17];
    int x;
    if (!digits17(v, powers, digits, &x)) {
        char text[32];
        const int length = snprintf(text, sizeof text, "%.17g", v);
        memcpy(p, text, (size_t)length);
        return (size_t)(p - out) + (size_t)length;
    }
    int last = 16; /* the last digit kept: trailing zeros go */
    while (last > 0 && digits[last] == '0') last--;
    if (x >= -4 && x < 17) {
        if (x >= 0) {
            for (int i = 0; i <= x; i++) *p++ = digits[i];
            if (last > x) {
                *p++ = '.';
                for (int i = x + 1; i <= last; i++) *p++ = digits[i];
            }
        } else {
            *p++ = '0';
            *p++ = '.';
            for (int i = 0; i < -x - 1; i++) *p++ = '0';
            for (int i = 0; i <= last; i++) *p++ = digits[i];
        }
        return (size_t)(p - out);
    }
    *p++ = digits[0];
    if (last > 0) {
        *p++ = '.';
        for (int i = 1; i <= last; i++) *p++ = digits[i];
    }
    *p++ = 'e';
    *p++ = x < 0 ? '-' : '+';
    const int magnitude = x < 0 ? -x : x;
    if (magnitude >= 100) *p++ = (char)('0' + magnitude / 100);
    *p++ = (char)('0' + (magnitude / 10) % 10);
    *p++ = (char)('0' + magnitude % 10);
    return (size_t)(p - out);
}

/* Bytes needed at most for n_rows rows of n_columns values. */
ROWTEXT_EXPORT size_t ehsfmu_rows_capacity(size_t n_rows, size_t n_columns)
{
    return n_rows * (n_columns * (VALUE_CHARS + 1) + 1);
}

/* The rows (row-major, n_rows x n_columns) as CSV lines into `out` (ehsfmu_rows_capacity bytes); the length. */
ROWTEXT_EXPORT size_t ehsfmu_format_rows(const double *rows, size_t n_rows, size_t n_columns,
                                         const PowersOfTen *powers, char *out)
{
    char *p = out;
    for (size_t i = 0; i < n_rows; i++) {
        const double *row = rows + i * n_columns;
        for (size_t j = 0; j < n_columns; j++) {
            if (j) *p++ = ',';
            p += format_value(row[j], powers, p);
        }
        *p++ = '\n';
    }
    return (size_t)(p - out);
}
