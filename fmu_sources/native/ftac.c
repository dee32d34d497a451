/* FiniteTimeAdaptiveController: the C twin of shiftact/ftac.py's FTACLaw; the
 * law, the checks and the step are ftac_law.h's. */
#include "ftac_law.h"

int model_init(ModelData *m, double *v, double t0, char *msg, size_t n)
{
    (void)t0;
    return law_init(m, v, v[VR_beta], v[VR_delta], msg, n);
}
