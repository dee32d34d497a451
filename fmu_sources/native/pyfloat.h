/* CPython float semantics the C twins need to match the Python cores and their
 * messages: repr(float) and the ** operator (with its OverflowError). Header
 * only (static inline functions): every translation unit that includes it gets its own
 * copy, so no link-time dependency between the glue and a core. */
#ifndef PYFLOAT_H
#define PYFLOAT_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Shortest decimal digits of finite x != 0 that read back as x (CPython's
 * repr picks these): digits (no dot, no sign) into d, returns the decimal
 * exponent e of the first digit (x = d[0].d[1]... * 10^e). printf rounds the
 * exact binary value correctly, so the first precision whose nearest decimal
 * reads back is the shortest one; at a power of two the interval of doubles
 * is wider above x, so the next decimal up is tried too. printf and strtod
 * agree on the locale's decimal point, which is never taken for a digit. */
static inline int py_shortest_digits(double x, char d[20])
{
    char buf[40], up[40];
    int p, k, j = 0;
    x = fabs(x);
    for (p = 1; p <= 17; p++) {
        char *e = NULL, *end;
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        if (strtod(buf, &end) == x)
            break;
        if (p == 17)
            break;
        memcpy(up, buf, sizeof up);   /* the neighbour above: +1 in the last digit */
        e = strchr(up, 'e');
        for (k = (int)(e - up) - 1; k >= 0; k--) {
            if (up[k] < '0' || up[k] > '9')
                continue;
            if (up[k] < '9') {
                up[k]++;
                break;
            }
            up[k] = '0';
        }
        if (k >= 0 && strtod(up, &end) == x) {   /* k < 0: carried past the first digit */
            memcpy(buf, up, sizeof buf);
            break;
        }
    }
    for (k = 0; buf[k] != 'e'; k++)
        if (buf[k] >= '0' && buf[k] <= '9')
            d[j++] = buf[k];
    while (j > 1 && d[j - 1] == '0')   /* 17 digits always read back, maybe with zeros */
        j--;
    d[j] = '\0';
    return atoi(strchr(buf, 'e') + 1);
}

/* CPython repr(x) into buf (size n, n >= 32 always suffices); returns its length. */
static inline size_t py_repr(double x, char *buf, size_t n)
{
    char d[20], out[48];
    size_t len = 0, nd, k;
    int e;
    if (x != x)
        return (size_t)snprintf(buf, n, "nan");
    if (isinf(x))
        return (size_t)snprintf(buf, n, x > 0 ? "inf" : "-inf");
    if (x == 0.0)
        return (size_t)snprintf(buf, n, signbit(x) ? "-0.0" : "0.0");
    e = py_shortest_digits(x, d);
    nd = strlen(d);
    if (signbit(x))
        out[len++] = '-';
    if (e < -4 || e >= 16) {            /* 1e-05, 1.5e+16 */
        out[len++] = d[0];
        if (nd > 1) {
            out[len++] = '.';
            for (k = 1; k < nd; k++)
                out[len++] = d[k];
        }
        len += (size_t)sprintf(out + len, "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
    } else if (e < 0) {                 /* 0.00123 */
        out[len++] = '0';
        out[len++] = '.';
        for (k = 1; k < (size_t)-e; k++)
            out[len++] = '0';
        for (k = 0; k < nd; k++)
            out[len++] = d[k];
    } else {                            /* 12.5, 120.0 */
        for (k = 0; k <= (size_t)e; k++)
            out[len++] = k < nd ? d[k] : '0';
        out[len++] = '.';
        if (nd > (size_t)e + 1)
            for (k = (size_t)e + 1; k < nd; k++)
                out[len++] = d[k];
        else
            out[len++] = '0';
    }
    out[len] = '\0';
    return (size_t)snprintf(buf, n, "%s", out);
}

/* The message of CPython's OverflowError from float ** (errno ERANGE). */
#define PY_POW_OVERFLOW "OverflowError: (34, 'Numerical result out of range')"
/* ... and of its ZeroDivisionError from float / */
#define PY_ZERO_DIVISION "ZeroDivisionError: float division by zero"

/* CPython's x ** y for floats, for the bases the cores use (x >= 0 or NaN):
 * libm pow, called for every exponent. Compilers rewrite pow(x, 2.0) into x * x,
 * which can differ from libm's pow in the last bit; the volatile exponent keeps
 * the libm call. *overflow is set when CPython would raise OverflowError (a
 * finite base and exponent giving an infinite result); pass NULL where it
 * cannot happen. */
static inline double py_pow(double x, double y, int *overflow)
{
    volatile double yy = y;
    double r = pow(x, yy);
    if (overflow && isinf(r) && isfinite(x) && isfinite(y))
        *overflow = 1;
    return r;
}

#endif /* PYFLOAT_H */
