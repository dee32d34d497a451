/* The field checks of a restored FMU state: model_validate's (model.h) and
 * the glue's of its own part. Each returns 0 when the field holds a value a
 * run can produce, else 1 with "<name> = <value> ..." in msg. Header only
 * (static inline functions), as pyfloat.h: a core stays standalone. */
#ifndef STATE_CHECKS_H
#define STATE_CHECKS_H

#include <math.h>
#include <stdio.h>

#include "pyfloat.h"

static inline int state_int(const char *name, int value, int lo, int hi, char *msg, size_t n)
{
    if (lo <= value && value <= hi)
        return 0;
    if (lo == hi)
        snprintf(msg, n, "%s = %d, where this state needs %d", name, value, lo);
    else
        snprintf(msg, n, "%s = %d lies outside [%d, %d]", name, value, lo, hi);
    return 1;
}

/* 0 or 1 */
static inline int state_flag(const char *name, int value, char *msg, size_t n)
{
    return state_int(name, value, 0, 1, msg, n);
}

static inline int state_finite(const char *name, const double *x, int count, char *msg,
                               size_t n)
{
    int k;
    char r[32];
    for (k = 0; k < count; k++)
        if (!isfinite(x[k])) {
            py_repr(x[k], r, sizeof r);
            if (count == 1)
                snprintf(msg, n, "%s = %s is not finite", name, r);
            else
                snprintf(msg, n, "%s[%d] = %s is not finite", name, k, r);
            return 1;
        }
    return 0;
}

#endif /* STATE_CHECKS_H */
