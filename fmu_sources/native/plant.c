/* ShiftActuatorPlant: the C twin of shiftact/plant.py (its docstrings explain
 * the physics and the integrator). Every expression follows the Python one
 * operation by operation; keep them equal (docs/validation.md, "Native twins"). */
#include <math.h>
#include <stdio.h>

#include "model.h"
#include "pyfloat.h"

#define TWO_PI (2.0 * 3.141592653589793)   /* 2.0 * math.pi */
#define STOP_DAMPING_RAMP 1e-4
#define MIN_STEP 1e-9
#define MAX_STEPS 20000

/* Dormand-Prince 5(4) tableau, each entry the double of the Python fraction */
#define A21 (1.0 / 5.0)
#define A31 (3.0 / 40.0)
#define A32 (9.0 / 40.0)
#define A41 (44.0 / 45.0)
#define A42 (-56.0 / 15.0)
#define A43 (32.0 / 9.0)
#define A51 (19372.0 / 6561.0)
#define A52 (-25360.0 / 2187.0)
#define A53 (64448.0 / 6561.0)
#define A54 (-212.0 / 729.0)
#define A61 (9017.0 / 3168.0)
#define A62 (-355.0 / 33.0)
#define A63 (46732.0 / 5247.0)
#define A64 (49.0 / 176.0)
#define A65 (-5103.0 / 18656.0)
#define B1 (35.0 / 384.0)
#define B3 (500.0 / 1113.0)
#define B4 (125.0 / 192.0)
#define B5 (-2187.0 / 6784.0)
#define B6 (11.0 / 84.0)
#define E1 (71.0 / 57600.0)
#define E3 (-71.0 / 16695.0)
#define E4 (71.0 / 1920.0)
#define E5 (-17253.0 / 339200.0)
#define E6 (22.0 / 525.0)
#define E7 (-1.0 / 40.0)

struct ModelData {
    /* parameters and derived constants */
    double R_a, L_a, K_e, K_t, B_equ, V_bat, F_c, c_v, v_eps;
    double sync_start, sync_end, x_min, x_max, k_stop, c_stop, max_substep;
    double lead, J_t, torque_per_force, sync_width;
    int nwin;                                  /* 2, or 0 without synchroniser force */
    double win_gear[2], win_dir[2], win_push[2];
    double si, sw, sx;                         /* 1 / ERROR_BOUNDS */
    double err_for_max_growth;                 /* (0.9 / 5.0) ** 5 */
    /* state */
    double i, w, x, u, F_dist, h_try;
};

const size_t MODEL_DATA_SIZE = sizeof(ModelData);

/* _stop_function's stop_push */
static double stop_push(const ModelData *m, double pen, double v_in)
{
    const double r = STOP_DAMPING_RAMP;
    double spring, damper, push;
    if (pen < r) {
        double s = pen / r;
        spring = m->k_stop * pen * pen / (2.0 * r);
        damper = m->c_stop * v_in * s * s * (3.0 - 2.0 * s);
    } else {
        spring = m->k_stop * (pen - 0.5 * r);
        damper = m->c_stop * v_in;
    }
    push = spring + damper;
    return push > 0.0 ? push : 0.0;
}

/* _force_function's fork_force */
static double fork_force(const ModelData *m, double x, double v, double F_dist)
{
    double F = m->F_c * tanh(v / m->v_eps) + m->c_v * v - F_dist;
    int k;
    for (k = 0; k < m->nwin; k++) {
        double direction = m->win_dir[k];
        double d = direction * (m->win_gear[k] - x);
        if (m->sync_end < d && d < m->sync_start) {
            double s = tanh(direction * v / m->v_eps);
            double shape = 0.5 * (1.0 - cos(TWO_PI * (d - m->sync_end) / m->sync_width));
            F += m->win_push[k] * shape * s * 0.5 * (1.0 + s);
        }
    }
    if (x < m->x_min)
        F -= stop_push(m, m->x_min - x, -v);
    if (x > m->x_max)
        F += stop_push(m, x - m->x_max, v);
    return F;
}

/* _rhs_function's rhs: r = (di/dt, dw/dt, dx/dt, F_fork) */
static void rhs(const ModelData *m, double i, double w, double x, double uV, double F_dist,
                double r[4])
{
    double v = m->lead * w;
    double F = fork_force(m, x, v, F_dist);
    r[0] = (uV - m->R_a * i - m->K_e * w) / m->L_a;
    r[1] = (m->K_t * i - m->B_equ * w - F * m->torque_per_force) / m->J_t;
    r[2] = v;
    r[3] = F;
}

/* ActuatorPlant.outputs from the state and the rhs there */
static void write_outputs(const ModelData *m, const double r[4], double *v)
{
    v[VR_x] = m->x;
    v[VR_v] = r[2];
    v[VR_a] = m->lead * r[1];
    v[VR_i] = m->i;
    v[VR_omega] = m->w;
    v[VR_F_fork] = r[3];
}

static void append(char *msg, size_t n, size_t *used, const char *text)
{
    if (*used < n)
        *used += (size_t)snprintf(msg + *used, n - *used, "%s%s", *used ? "\n" : "", text);
}

/* check_geometry: each "parameter a = .. must be smaller than b = .." */
int model_check(const double *v, char *msg, size_t n)
{
    static const int pairs[3][2] = {{VR_sync_end, VR_sync_start}, {VR_x_min, VR_x_max},
                                    {VR_x_gear1, VR_x_gear2}};
    size_t used = 0;
    int k, problems = 0;
    if (n)
        msg[0] = '\0';
    for (k = 0; k < 3; k++) {
        double a = v[pairs[k][0]], b = v[pairs[k][1]];
        if (a >= b) {
            char ra[32], rb[32], text[160];
            py_repr(a, ra, sizeof ra);
            py_repr(b, rb, sizeof rb);
            snprintf(text, sizeof text, "parameter %s = %s must be smaller than %s = %s",
                     VAR_NAME[pairs[k][0]], ra, VAR_NAME[pairs[k][1]], rb);
            append(msg, n, &used, text);
            problems++;
        }
    }
    return problems;
}

/* ActuatorPlant.__init__: _derive, reset, then outputs() */
int model_init(ModelData *m, double *v, double t0, char *msg, size_t n)
{
    int overflow = 0;
    double g1 = v[VR_x_gear1], g2 = v[VR_x_gear2], neutral, r[4];
    (void)t0;
    m->R_a = v[VR_R_a];
    m->L_a = v[VR_L_a];
    m->K_e = v[VR_K_e];
    m->K_t = v[VR_K_t];
    m->B_equ = v[VR_B_equ];
    m->V_bat = v[VR_V_bat];
    m->F_c = v[VR_F_c];
    m->c_v = v[VR_c_v];
    m->v_eps = v[VR_v_eps];
    m->sync_start = v[VR_sync_start];
    m->sync_end = v[VR_sync_end];
    m->x_min = v[VR_x_min];
    m->x_max = v[VR_x_max];
    m->k_stop = v[VR_k_stop];
    m->c_stop = v[VR_c_stop];
    m->max_substep = v[VR_max_substep];
    m->lead = v[VR_h] / TWO_PI;
    m->J_t = v[VR_J_equ] + v[VR_J_s] + v[VR_m] * py_pow(m->lead, 2.0, &overflow);
    if (overflow) {
        snprintf(msg, n, "%s", PY_POW_OVERFLOW);
        return 1;
    }
    m->torque_per_force = m->lead / v[VR_eta];
    neutral = 0.5 * (g1 + g2);
    m->win_gear[0] = g1;
    m->win_dir[0] = g1 < neutral ? -1.0 : 1.0;
    m->win_gear[1] = g2;
    m->win_dir[1] = g2 > neutral ? 1.0 : -1.0;
    m->win_push[0] = m->win_dir[0] * v[VR_F_sync];
    m->win_push[1] = m->win_dir[1] * v[VR_F_sync];
    m->nwin = v[VR_F_sync] > 0.0 ? 2 : 0;
    m->sync_width = m->sync_start - m->sync_end;
    m->si = 1.0 / 1e-9;
    m->sw = 1.0 / 1e-7;
    m->sx = 1.0 / 1e-12;
    m->err_for_max_growth = py_pow(0.9 / 5.0, 5.0, NULL);
    m->i = 0.0;
    m->w = 0.0;
    m->x = v[VR_x0];
    m->u = 0.0;
    m->F_dist = 0.0;
    m->h_try = m->max_substep;
    rhs(m, m->i, m->w, m->x, m->u * m->V_bat, m->F_dist, r);
    write_outputs(m, r, v);
    if (n)
        msg[0] = '\0';
    return 0;
}

/* ActuatorPlant.step: adaptive Dormand-Prince 5(4), FSAL, over [t, t + h] */
int model_step(ModelData *m, double *v, double t_comm, double h, char *msg, size_t n)
{
    double u = v[VR_u], F_dist = v[VR_F_dist];
    double uV, h_max, si = m->si, sw = m->sw, sx = m->sx;
    double i = m->i, w = m->w, x = m->x, t = 0.0, h_try;
    double k1[4], k2[4], k3[4], k4[4], k5[4], k6[4], k7[4], end_rhs[4];
    long steps = 0;
    (void)t_comm;
    u = u < -1.0 ? -1.0 : (u > 1.0 ? 1.0 : u);
    m->u = u;
    m->F_dist = F_dist;
    uV = u * m->V_bat;
    h_max = m->max_substep;
    rhs(m, i, w, x, uV, F_dist, k1);
    h_try = h_max < m->h_try ? h_max : m->h_try;
    for (;;) {
        double dt, ni, nw, nx, err, e, grow;
        int last, c;
        steps += 1;
        if (steps > MAX_STEPS) {
            char rh[32];
            py_repr(h, rh, sizeof rh);
            snprintf(msg, n, "StepBudgetExceeded: the plant needed more than %d internal steps "
                     "within one communication step of %s s (stiff parameters?)", MAX_STEPS, rh);
            return 1;
        }
        dt = h - t;
        last = h_try >= dt * (1.0 - 1e-12);
        if (!last)
            dt = h_try;
        rhs(m, i + dt * (A21 * k1[0]), w + dt * (A21 * k1[1]), x + dt * (A21 * k1[2]),
            uV, F_dist, k2);
        rhs(m, i + dt * (A31 * k1[0] + A32 * k2[0]), w + dt * (A31 * k1[1] + A32 * k2[1]),
            x + dt * (A31 * k1[2] + A32 * k2[2]), uV, F_dist, k3);
        rhs(m, i + dt * (A41 * k1[0] + A42 * k2[0] + A43 * k3[0]),
            w + dt * (A41 * k1[1] + A42 * k2[1] + A43 * k3[1]),
            x + dt * (A41 * k1[2] + A42 * k2[2] + A43 * k3[2]), uV, F_dist, k4);
        rhs(m, i + dt * (A51 * k1[0] + A52 * k2[0] + A53 * k3[0] + A54 * k4[0]),
            w + dt * (A51 * k1[1] + A52 * k2[1] + A53 * k3[1] + A54 * k4[1]),
            x + dt * (A51 * k1[2] + A52 * k2[2] + A53 * k3[2] + A54 * k4[2]), uV, F_dist, k5);
        rhs(m, i + dt * (A61 * k1[0] + A62 * k2[0] + A63 * k3[0] + A64 * k4[0] + A65 * k5[0]),
            w + dt * (A61 * k1[1] + A62 * k2[1] + A63 * k3[1] + A64 * k4[1] + A65 * k5[1]),
            x + dt * (A61 * k1[2] + A62 * k2[2] + A63 * k3[2] + A64 * k4[2] + A65 * k5[2]),
            uV, F_dist, k6);
        ni = i + dt * (B1 * k1[0] + B3 * k3[0] + B4 * k4[0] + B5 * k5[0] + B6 * k6[0]);
        nw = w + dt * (B1 * k1[1] + B3 * k3[1] + B4 * k4[1] + B5 * k5[1] + B6 * k6[1]);
        nx = x + dt * (B1 * k1[2] + B3 * k3[2] + B4 * k4[2] + B5 * k5[2] + B6 * k6[2]);
        rhs(m, ni, nw, nx, uV, F_dist, k7);
        err = fabs(dt * (E1 * k1[0] + E3 * k3[0] + E4 * k4[0] + E5 * k5[0] + E6 * k6[0]
                         + E7 * k7[0])) * si;
        e = fabs(dt * (E1 * k1[1] + E3 * k3[1] + E4 * k4[1] + E5 * k5[1] + E6 * k6[1]
                       + E7 * k7[1])) * sw;
        if (e > err)
            err = e;
        e = fabs(dt * (E1 * k1[2] + E3 * k3[2] + E4 * k4[2] + E5 * k5[2] + E6 * k6[2]
                       + E7 * k7[2])) * sx;
        if (e > err)
            err = e;
        /* step-size factor 0.9 err^(-1/5), limited to [0.2, 5] */
        if (err <= m->err_for_max_growth) {
            grow = 5.0;
        } else {
            grow = 0.9 * py_pow(err, -0.2, NULL);
            grow = grow > 0.2 ? grow : 0.2;
        }
        /* NaN (overflow) or a vanishing step: accept (the glue reports the outputs) */
        if (err <= 1.0 || err != err || dt < MIN_STEP * h) {
            double h_new;
            i = ni;
            w = nw;
            x = nx;
            for (c = 0; c < 4; c++)
                end_rhs[c] = k7[c];
            for (c = 0; c < 3; c++)
                k1[c] = k7[c];
            t += dt;
            /* a last step shortened to land on h says nothing against h_try */
            h_new = dt * grow;
            if (last && !(h_new > h_try))
                h_new = h_try;
            h_try = h_new < h_max ? h_new : h_max;
            if (last)
                break;
        } else {
            h_try = dt * grow;
        }
    }
    m->i = i;
    m->w = w;
    m->x = x;
    m->h_try = h_try;
    write_outputs(m, end_rhs, v);
    if (n)
        msg[0] = '\0';
    return 0;
}
