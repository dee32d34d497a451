/* De-energised holding: the C twin of shiftact/hold.py's HoldGate (its
 * docstring explains the option). Shared by ftac_law.h and pid.c; the VR_
 * macros are those of the including model. */
#ifndef HOLD_GATE_H
#define HOLD_GATE_H

#include "model.h"

typedef struct {
    int on;
    double band, settle;
    /* state */
    int have_ref;      /* ref is not None */
    double ref, timer;
    int off;
} HoldGate;

/* HoldGate(params) and reset() */
static void hold_gate_init(HoldGate *g, const double *v)
{
    g->on = v[VR_hold_off] != 0.0;
    g->band = v[VR_hold_band];
    g->settle = v[VR_hold_settle];
    g->have_ref = 0;
    g->ref = 0.0;
    g->timer = 0.0;
    g->off = 0;
}

/* HoldGate.closed: 1 when the duty is 0 over the next step */
static int hold_gate_closed(HoldGate *g, double xd, double x, double h)
{
    double e;
    if (!g->on)
        return 0;
    if (!g->have_ref || xd != g->ref) {
        g->have_ref = 1;
        g->ref = xd;
        g->timer = 0.0;
        g->off = 0;
    }
    if (!g->off) {
        e = x - xd;
        if (-g->band < e && e < g->band) {
            g->timer += h;
            g->off = g->timer >= g->settle;
        } else {
            g->timer = 0.0;
        }
    }
    return g->off;
}

#endif /* HOLD_GATE_H */
