/* The loads of a real shift: the C twin of shiftact/loads.py (its docstrings
 * explain each law) and of plant.py's contact law _stop_function, which the end
 * stops, the blockers and the nut-fork contact share. Header only (static
 * functions), included by plant.c; every expression follows the Python one
 * operation by operation (docs/validation.md, "Native twins"). */
#ifndef LOADS_H
#define LOADS_H

#include "model.h"   /* first: its pragma turns contraction off for what follows */
#include <math.h>
#include <stdint.h>

#include "sensors.h"   /* splitmix64, TWO_POW_M53 */
#include "pyfloat.h"   /* py_pow: the ** of loads.oil_viscosity */

#define LOADS_PI 3.141592653589793        /* math.pi */
#define F_EFF 1.0                         /* loads.F_EFF */
#define CURRENT_LIMIT_BAND 0.05           /* loads.CURRENT_LIMIT_BAND */

/* _stop_function(k, c, r): spring and damper faded in over the ramp r */
typedef struct {
    double k, c, r;
} Contact;

static double contact_push(const Contact *ct, double pen, double v_in)
{
    double spring, damper, push;
    if (pen < ct->r) {
        double s = pen / ct->r;
        spring = ct->k * pen * pen / (2.0 * ct->r);
        damper = ct->c * v_in * s * s * (3.0 - 2.0 * s);
    } else {
        spring = ct->k * (pen - 0.5 * ct->r);
        damper = ct->c * v_in;
    }
    push = spring + damper;
    return push > 0.0 ? push : 0.0;
}

/* loads.stiction */
static double stiction_force(double F_s, double v_s, double v_eps, double v)
{
    double r = v / v_s;
    return F_s * exp(-r * r) * tanh(v / v_eps);
}

/* loads.lugre: sigma0 = (F_c + F_s) / x_pre, sigma1 = sqrt(sigma0 mass) */
typedef struct {
    double F_c, F_s, v_s, sigma0, sigma1;
} Lugre;

static void lugre_init(Lugre *lg, double F_c, double F_s, double v_s, double x_pre, double mass)
{
    lg->F_c = F_c;
    lg->F_s = F_s;
    lg->v_s = v_s;
    lg->sigma0 = (F_c + F_s) / x_pre;
    lg->sigma1 = sqrt(lg->sigma0 * mass);
}

/* the friction force of bristle deflection z at velocity v; its rate into *dz */
static double lugre_force(const Lugre *lg, double z, double v, double *dz)
{
    double r = v / lg->v_s;
    double fade = exp(-r * r);
    *dz = v - lg->sigma0 * fabs(v) * z / (lg->F_c + lg->F_s * fade);
    return lg->sigma0 * z + lg->sigma1 * fade * *dz;
}

/* loads.presync's force(d, v_towards), inside the window (the caller's test) */
static double presync_force(double F_sync, double sync_end, double width, double v_eps,
                            double d, double v_towards)
{
    double s = tanh(v_towards / v_eps);
    double shape = 0.5 * (1.0 - cos(2.0 * LOADS_PI * (d - sync_end) / width));
    return F_sync * shape * s * 0.5 * (1.0 + s);
}

/* loads.detents: scale = F_det / (0.75 sqrt(3)) */
static double detent_force(const double centres[2], double scale, double w_det, double x)
{
    double F = 0.0;
    int k;
    for (k = 0; k < 2; k++) {
        double s = (x - centres[k]) / w_det;
        if (-1.0 < s && s < 1.0)
            F += scale * (sin(LOADS_PI * s) + 0.5 * sin(2.0 * LOADS_PI * s));
    }
    return F;
}

/* loads.blockers: the force, and each gear's contact force into pushes */
static double blocker_force(const double gear[2], const double dir[2], const int released[2],
                            double block_at, const Contact *ct, double x, double v,
                            double pushes[2])
{
    double F = 0.0;
    int k;
    for (k = 0; k < 2; k++) {
        double push = 0.0;
        if (!released[k]) {
            double pen = block_at - dir[k] * (gear[k] - x);
            if (pen > 0.0) {
                push = contact_push(ct, pen, dir[k] * v);
                F += dir[k] * push;
            }
        }
        pushes[k] = push;
    }
    return F;
}

/* loads.screw_factor: up = 0.5 (1/eta - 1), down = 0.5 (1 - eta_back) */
static double screw_factor(double up, double down, double v_eps, double F, double v)
{
    double s = tanh(v / v_eps) * tanh(F / F_EFF);
    return 1.0 + s * (up * (1.0 + s) + down * (1.0 - s));
}

/* loads.current_limit: band = 0.05 I_max, onset = I_max - band; *zero_division
 * is set where Python's division by a band that underflowed to 0 raises */
static double current_limit(double onset, double band, double i, double e, int *zero_division)
{
    double s;
    if (e > 0.0 && i > onset) {
        if (band == 0.0)
            *zero_division = 1;
        s = (i - onset) / band;
    } else if (e < 0.0 && i < -onset) {
        if (band == 0.0)
            *zero_division = 1;
        s = (-onset - i) / band;
    } else {
        return e;
    }
    return s >= 1.0 ? 0.0 : e * (1.0 - s * s * (3.0 - 2.0 * s));
}

/* loads.coupling: half = 0.5 backlash, gap = x_nut - x_fork, dgap its rate */
static double coupling_force(double half, const Contact *ct, double gap, double dgap)
{
    if (gap > half)
        return contact_push(ct, gap - half, dgap);
    if (gap < -half)
        return -contact_push(ct, -half - gap, -dgap);
    return 0.0;
}

/* loads.brush_drop */
static double brush_drop(double V_drop, double i_drop, double i)
{
    return V_drop * tanh(i / i_drop);
}

/* loads.dog_teeth: start = dog_at - dog_width, push[k] = dir[k] F_dog */
static double dog_force(const double gear[2], const double dir[2], const double push[2],
                        const double factors[2], double dog_at, double dog_width,
                        double v_eps, double x, double v)
{
    double F = 0.0, start = dog_at - dog_width;
    int k;
    for (k = 0; k < 2; k++) {
        double d = dir[k] * (gear[k] - x);
        if (start < d && d < dog_at) {
            double s = tanh(dir[k] * v / v_eps);
            double shape = 0.5 * (1.0 - cos(2.0 * LOADS_PI * (dog_at - d) / dog_width));
            F += push[k] * factors[k] * shape * s * 0.5 * (1.0 + s);
        }
    }
    return F;
}

/* loads.dog_phase_factor: 2 min(u, 1 - u), u the n-th splitmix64 output of dog_seed's
 * stream (its state after n outputs is dog_seed + n GAMMA) */
static double dog_phase_factor(double dog_seed, double n)
{
    uint64_t state = (uint64_t)dog_seed + (uint64_t)n * 0x9E3779B97F4A7C15u;
    double u = (double)(splitmix64(&state) >> 11) * TWO_POW_M53;
    return 2.0 * (u < 1.0 - u ? u : 1.0 - u);
}

/* loads.free_flight: the flying gear whose sleeve is between dog_at and sync_start, or -1 */
static int free_flight_gear(const double gear[2], const double dir[2], const int flying[2],
                            double dog_at, double sync_start, double x)
{
    int k;
    for (k = 0; k < 2; k++) {
        double d = dir[k] * (gear[k] - x);
        if (flying[k] && dog_at < d && d < sync_start)
            return k;
    }
    return -1;
}

/* loads.oil_viscosity: the Walther (ASTM D341) line through two points, A and B */
#define OIL_T_HOT 100.0
#define OIL_T_COLD (-40.0)
#define OIL_KELVIN 273.15
#define WALTHER_SHIFT 0.7
#define OIL_MM2 1e6

typedef struct {
    double A, B;
} Walther;

static void walther_fit(Walther *w, double nu_hot, double nu_cold)
{
    double y_hot = log10(log10(nu_hot * OIL_MM2 + WALTHER_SHIFT));
    double y_cold = log10(log10(nu_cold * OIL_MM2 + WALTHER_SHIFT));
    double x_hot = log10(OIL_T_HOT + OIL_KELVIN);
    double x_cold = log10(OIL_T_COLD + OIL_KELVIN);
    w->B = (y_cold - y_hot) / (x_hot - x_cold);
    w->A = y_hot + w->B * x_hot;
}

static double walther_nu(const Walther *w, double T)
{
    return (py_pow(10.0, py_pow(10.0, w->A - w->B * log10(T + OIL_KELVIN), NULL), NULL)
            - WALTHER_SHIFT) / OIL_MM2;
}

/* loads.oil_drag_factor */
static double oil_drag_factor(double nu_hot, double nu_cold, double T_oil, double T_oil_ref,
                              double drag_exp)
{
    Walther w;
    walther_fit(&w, nu_hot, nu_cold);
    return py_pow(walther_nu(&w, T_oil) / walther_nu(&w, T_oil_ref), drag_exp, NULL);
}

#endif /* LOADS_H */
