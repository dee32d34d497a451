/* AdaptiveController: the C twin of shiftact/adaptive.py, the FTAC law of
 * ftac_law.h with beta = 1 (adaptive.FIXED). Its interface has no delta: the
 * Python law takes the FTAC default 1e-4, which at p = 1 changes no value. */
#include "ftac_law.h"

int model_init(ModelData *m, double *v, double t0, char *msg, size_t n)
{
    (void)t0;
    return law_init(m, v, 1.0, 1e-4, msg, n);
}
