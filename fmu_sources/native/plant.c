/* ShiftActuatorPlant: the C twin of shiftact/plant.py (its docstrings explain
 * the physics and the integrator). Every expression follows the Python one
 * operation by operation; keep them equal (docs/validation.md, "Native twins").
 * The real loads are loads.h, the sensors sensors.h. */
#include <math.h>
#include <stdio.h>

#include "model.h"   /* first: no fused multiply-add in what follows */
#include "loads.h"
#include "pyfloat.h"
#include "sensors.h"
#include "state_checks.h"

#define TWO_PI (2.0 * 3.141592653589793)   /* 2.0 * math.pi */
#define SYNC_TOLERANCE 1e-9
#define SPEED_TOLERANCE 1e-9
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

/* the extended model's error bounds: EXTENDED_BOUNDS (i, w, x, J_1, J_2),
 * FORK_BOUNDS (x_f, v_f) with backlash, WINDING_BOUND (T_w) with R_th and again
 * (T_h) with R_th_ha, DRIVELINE_BOUNDS (dw, W_sync) with J_in, FRICTION_BOUND (each
 * LuGre bristle z) with x_pre */
#define NS_MAX 13
static const double EXTENDED_BOUNDS[5] = {1e-9, 1e-7, 1e-12, 1e-9, 1e-9};
static const double FORK_BOUNDS[2] = {1e-12, 1e-9};
#define WINDING_BOUND 1e-6
static const double DRIVELINE_BOUNDS[2] = {1e-9, 1e-9};
#define FRICTION_BOUND 1e-12

struct ModelData {
    /* parameters and derived constants */
    double R_a, L_a, K_e, K_t, B_equ, V_bat, F_c, c_v, v_eps;
    double sync_start, sync_end, x_min, x_max, max_substep;
    double lead, J_t, torque_per_force, sync_width;
    Contact stop;                              /* k_stop, c_stop, stop_ramp */
    int nwin;                                  /* 2, or 0 without synchroniser force */
    double win_gear[2], win_dir[2], F_sync;
    double si, sw, sx;                         /* 1 / ERROR_BOUNDS */
    double err_for_max_growth;                 /* (0.9 / 5.0) ** 5 */
    /* the extended model (any real load on): which loads, their constants */
    int extended, two_mass, ns;                /* ns: 5, + 2 with the fork, + 1 with R_th,
                                                  + 1 with R_th_ha, + 2 with J_in */
    int thermal, sag, i_T;                     /* R_th > 0 (T_w = y[i_T]), R_bat > 0 */
    int housing;                               /* R_th > 0 and R_th_ha > 0 (T_h = y[i_T + 1]) */
    double R_ref, alpha_R, T_ref, T_amb, R_th, C_th, R_bat;
    double R_th_ha, C_th_h, alpha_K, K_factor, K_t_ref, K_e_ref;
    int stiction, detents, blockers, screw, limit, drop, friction;
    double T_c, V_drop, i_drop;
    double F_s, v_s, detent_scale, w_det, block_at, J_sync, up, down, inv_eta;
    double onset, band, half, m_fork;
    Contact block, fork;
    int synchro, dogs, i_S;                    /* J_in > 0 (dw = y[i_S]), F_dog > 0 */
    int presync;                               /* J_in > 0, F_sync > 0: struts load the cone */
    double J_in, dw0, dw_tol, cone, dog_push[2], dog_at, dog_width;
    double drags[2], dw_clash, clashes;        /* _drag_torques; the clash count (a state) */
    double dog_seed, dog_factors[2], dog_draws;   /* dog-tooth phase; factors, draws: state */
    int flying[2];                             /* ring indexed, teeth not yet met */
    int stick_fork, stick_motor, i_Z, i_M;     /* LuGre bristles (x_pre > 0): y[i_Z], y[i_M] */
    Lugre lugre_fork, lugre_motor;
    double xweights[NS_MAX];
    /* plausibility bounds */
    double x_lo, x_hi, i_bound, x_margin, i_ratio;
    /* state */
    double i, w, x, u, F_dist, h_try;
    double end[4];                             /* rhs at the end of the last ideal step */
    double y[NS_MAX], xend[NS_MAX + 1];        /* extended state; its rhs (dy, F) */
    int released[2];
    int zero_division;                         /* a division by 0 Python raises on */
    Sensors sensors;
};

const size_t MODEL_DATA_SIZE = sizeof(ModelData);

/* _force_function's fork_force; with_stops 0: the fork's loads with backlash
 * (built with x_min = -inf, x_max = inf, so its stop terms never fire) */
static double fork_force(const ModelData *m, double x, double v, double F_dist, int with_stops)
{
    double F = m->F_c * tanh(v / m->v_eps) + m->c_v * v - F_dist;
    int k;
    for (k = 0; k < m->nwin; k++) {
        double direction = m->win_dir[k];
        double d = direction * (m->win_gear[k] - x);
        if (m->sync_end < d && d < m->sync_start)
            F += direction * presync_force(m->F_sync, m->sync_end, m->sync_width, m->v_eps, d,
                                           direction * v);
    }
    if (with_stops && x < m->x_min)
        F -= contact_push(&m->stop, m->x_min - x, -v);
    if (with_stops && x > m->x_max)
        F += contact_push(&m->stop, x - m->x_max, v);
    return F;
}

/* _rhs_function's rhs: r = (di/dt, dw/dt, dx/dt, F_fork) */
static void rhs(const ModelData *m, double i, double w, double x, double uV, double F_dist,
                double r[4])
{
    double v = m->lead * w;
    double F = fork_force(m, x, v, F_dist, 1);
    r[0] = (uV - m->R_a * i - m->K_e * w) / m->L_a;
    r[1] = (m->K_t * i - m->B_equ * w - F * m->torque_per_force) / m->J_t;
    r[2] = v;
    r[3] = F;
}

/* _extended_rhs's fork_load: everything that acts on the fork (the nut without backlash);
 * the fork bristle's rate into dy[i_Z] */
static double fork_load(const ModelData *m, double x, double v, double F_dist, double pushes[2],
                        const double *y, double *dy)
{
    double F = fork_force(m, x, v, F_dist, !m->two_mass);
    pushes[0] = pushes[1] = 0.0;
    if (m->stiction)
        F += stiction_force(m->F_s, m->v_s, m->v_eps, v);
    else if (m->stick_fork)
        F += lugre_force(&m->lugre_fork, y[m->i_Z], v, &dy[m->i_Z]);
    if (m->detents)
        F += detent_force(m->win_gear, m->detent_scale, m->w_det, x);
    if (m->dogs)
        F += dog_force(m->win_gear, m->win_dir, m->dog_push, m->dog_factors, m->dog_at,
                       m->dog_width, m->v_eps, x, v);
    if (m->blockers)
        F += blocker_force(m->win_gear, m->win_dir, m->released, m->block_at, &m->block, x, v,
                           pushes);
    return F;
}

/* _extended_rhs's rhs: dy[ns] and dy[ns] = F on the nut */
static void xrhs(ModelData *m, const double *y, double u, double F_dist, double *dy)
{
    double i = y[0], w = y[1], x = y[2], e, v, F, c, torque, pushes[2], uV, R, T = 0.0;
    double T_h = m->T_amb, K_e_T = m->K_e, K_t_T = m->K_t;
    /* the bridge sees V_bat less the sag of the supply current u i across R_bat */
    uV = m->sag ? u * (m->V_bat - m->R_bat * (u * i)) : u * m->V_bat;
    if (m->thermal) {
        T = y[m->i_T];
        R = m->R_ref * (1.0 + m->alpha_R * (T - m->T_ref));
        if (m->housing) {   /* the magnets at the housing's temperature (_at_ambient's factor) */
            double k;
            T_h = y[m->i_T + 1];
            k = m->K_factor * (1.0 + m->alpha_K * (T_h - m->T_ref));
            K_e_T = m->K_e_ref * k;
            K_t_T = m->K_t_ref * k;
        }
    } else {
        R = m->R_a;
    }
    e = uV - R * i - K_e_T * w;
    if (m->drop)
        e -= brush_drop(m->V_drop, m->i_drop, i);
    if (m->limit)
        e = current_limit(m->onset, m->band, i, e, &m->zero_division);
    v = m->lead * w;
    if (m->two_mass) {
        double x_f = y[5], v_f = y[6];
        double F_c = coupling_force(m->half, &m->fork, x - x_f, v - v_f);
        double F_e = fork_load(m, x_f, v_f, F_dist, pushes, y, dy);
        F = F_c;
        if (x < m->x_min)
            F -= contact_push(&m->stop, m->x_min - x, -v);
        if (x > m->x_max)
            F += contact_push(&m->stop, x - m->x_max, v);
        dy[5] = v_f;
        dy[6] = (F_c - F_e) / m->m_fork;
    } else {
        F = fork_load(m, x, v, F_dist, pushes, y, dy);
    }
    c = m->screw ? screw_factor(m->up, m->down, m->v_eps, F, v) : m->inv_eta;
    torque = K_t_T * i - m->B_equ * w;
    if (m->stick_motor)
        torque -= m->lead * lugre_force(&m->lugre_motor, y[m->i_M], v, &dy[m->i_M]);
    else if (m->friction)
        torque -= m->T_c * tanh(v / m->v_eps);
    dy[0] = e / m->L_a;
    dy[1] = (torque - F * m->lead * c) / m->J_t;
    dy[2] = v;
    dy[3] = pushes[0];
    dy[4] = pushes[1];
    if (m->thermal)   /* copper loss into the winding, out through R_th to the housing */
        dy[m->i_T] = (i * i * R - (T - T_h) / m->R_th) / m->C_th;
    if (m->housing)   /* from the winding into the housing, out through R_th_ha to ambient */
        dy[m->i_T + 1] = ((T - T_h) / m->R_th - (T_h - m->T_amb) / m->R_th_ha) / m->C_th_h;
    if (m->synchro) {   /* the strut and blocker forces load the cone (docs/model.md) */
        double dw = y[m->i_S];
        double F_ax = pushes[0] + pushes[1];
        double T_cone = m->cone * F_ax;
        double F_pre = 0.0, T_pre, drag;
        int g_pre = 0, k;
        if (m->presync) {   /* the fork's own position and speed */
            double x_f = m->two_mass ? y[5] : x, v_f = m->two_mass ? y[6] : v;
            for (k = 0; k < 2; k++) {
                double direction = m->win_dir[k];
                double d = direction * (m->win_gear[k] - x_f);
                if (!m->released[k] && m->sync_end < d && d < m->sync_start) {
                    F_pre = presync_force(m->F_sync, m->sync_end, m->sync_width, m->v_eps, d,
                                          direction * v_f);
                    g_pre = k;
                }
            }
        }
        /* the strut's share as a cone friction torque with the sign of the slip */
        T_pre = m->cone * F_pre * tanh(dw / m->dw_tol);
        if (F_ax > 0.0) {
            drag = pushes[0] > 0.0 ? m->drags[0] : m->drags[1];
        } else if (F_pre > 0.0) {
            drag = m->drags[g_pre];
        } else {   /* after indexing, before the teeth: the drag alone turns the shaft */
            int g = free_flight_gear(m->win_gear, m->win_dir, m->flying, m->dog_at,
                                     m->sync_start, m->two_mass ? y[5] : x);
            drag = g < 0 ? 0.0 : m->drags[g];
        }
        dy[m->i_S] = (drag - T_cone - T_pre) / m->J_in;
        dy[m->i_S + 1] = T_cone * fabs(dw) + T_pre * dw;
    }
    dy[m->ns] = F;
}

static int zero_division(ModelData *m, char *msg, size_t n)
{
    if (!m->zero_division)
        return 0;
    snprintf(msg, n, "%s", PY_ZERO_DIVISION);
    return 1;
}

/* ActuatorPlant.outputs from the state and the rhs there */
static void write_outputs(const ModelData *m, double *v)
{
    double x_fork = m->extended && m->two_mass ? m->y[5] : m->x;
    const Sensors *q = &m->sensors;
    v[VR_x] = m->x;
    if (m->extended) {
        v[VR_v] = m->xend[2];
        v[VR_a] = m->lead * m->xend[1];
        v[VR_F_fork] = m->xend[m->ns];
    } else {
        v[VR_v] = m->end[2];
        v[VR_a] = m->lead * m->end[1];
        v[VR_F_fork] = m->end[3];
    }
    v[VR_i] = m->i;
    v[VR_omega] = m->w;
    v[VR_T_winding] = m->extended && m->thermal ? m->y[m->i_T] : m->T_amb;
    v[VR_V_bridge] = m->extended && m->sag ? m->V_bat - m->R_bat * (m->u * m->i) : m->V_bat;
    v[VR_dw_sync] = m->extended && m->synchro ? m->y[m->i_S] : 0.0;
    v[VR_W_sync] = m->extended && m->synchro ? m->y[m->i_S + 1] : 0.0;
    v[VR_T_housing] = m->extended && m->housing ? m->y[m->i_T + 1] : m->T_amb;
    v[VR_clashes] = m->extended ? m->clashes : 0.0;
    v[VR_x_fork] = x_fork;
    v[VR_x_meas] = q->exact ? x_fork : q->queue[q->head][0];
    v[VR_i_meas] = q->exact ? m->i : q->queue[q->head][1];
}

static void append(char *msg, size_t n, size_t *used, const char *text)
{
    if (*used < n)
        *used += (size_t)snprintf(msg + *used, n - *used, "%s%s", *used ? "\n" : "", text);
}

/* _is_integer: finite first (floor(inf) raises) */
static int is_integer(double x)
{
    return x - x == 0.0 && x == floor(x);
}

/* _not_smaller: parameter a not below parameter b (why: the reason, appended) */
static void not_smaller(const double *v, int a, int b, const char *why, char *msg, size_t n,
                        size_t *used)
{
    char ra[32], rb[32], text[256];
    py_repr(v[a], ra, sizeof ra);
    py_repr(v[b], rb, sizeof rb);
    snprintf(text, sizeof text, "parameter %s = %s must be smaller than %s = %s%s", VAR_NAME[a],
             ra, VAR_NAME[b], rb, why);
    append(msg, n, used, text);
}

/* check_geometry, its problems in its order */
int model_check(const double *v, char *msg, size_t n)
{
    static const int pairs[3][2] = {{VR_sync_end, VR_sync_start}, {VR_x_min, VR_x_max},
                                    {VR_x_gear1, VR_x_gear2}};
    static const int whole[3] = {VR_sensor_delay, VR_seed, VR_dog_seed};
    size_t used = 0;
    int k, problems = 0;
    char ra[32], rb[32], rc[32], text[256];
    if (n)
        msg[0] = '\0';
    if (!(v[VR_x_min] <= v[VR_x0] && v[VR_x0] <= v[VR_x_max])) {
        py_repr(v[VR_x0], ra, sizeof ra);
        py_repr(v[VR_x_min], rb, sizeof rb);
        py_repr(v[VR_x_max], rc, sizeof rc);
        snprintf(text, sizeof text, "parameter x0 = %s lies outside the travel [x_min, x_max] "
                 "= [%s, %s]", ra, rb, rc);
        append(msg, n, &used, text);
        problems++;
    }
    for (k = 0; k < 3; k++)
        if (!is_integer(v[whole[k]])) {
            py_repr(v[whole[k]], ra, sizeof ra);
            snprintf(text, sizeof text, "parameter %s = %s must be a whole number",
                     VAR_NAME[whole[k]], ra);
            append(msg, n, &used, text);
            problems++;
        }
    if (v[VR_backlash] > 0.0 && !(v[VR_m_fork] < v[VR_m])) {
        not_smaller(v, VR_m_fork, VR_m, " (the fork is part of the moving mass)", msg, n, &used);
        problems++;
    }
    if ((v[VR_J_sync] > 0.0 || v[VR_J_in] > 0.0)
        && !(v[VR_sync_end] < v[VR_block_at] && v[VR_block_at] < v[VR_sync_start])) {
        py_repr(v[VR_block_at], ra, sizeof ra);
        py_repr(v[VR_sync_end], rb, sizeof rb);
        py_repr(v[VR_sync_start], rc, sizeof rc);
        snprintf(text, sizeof text, "parameter block_at = %s must lie inside the synchroniser "
                 "window (%s, %s)", ra, rb, rc);
        append(msg, n, &used, text);
        problems++;
    }
    if (v[VR_J_in] > 0.0 && !(v[VR_dw_tol] < v[VR_dw0])) {
        not_smaller(v, VR_dw_tol, VR_dw0, "", msg, n, &used);
        problems++;
    }
    if (v[VR_J_in] > 0.0 && !(v[VR_oil_nu_hot] < v[VR_oil_nu_cold])) {
        not_smaller(v, VR_oil_nu_hot, VR_oil_nu_cold, " (oil thickens in the cold)", msg, n,
                    &used);
        problems++;
    }
    if (v[VR_J_in] > 0.0 && !(v[VR_dog_at] < v[VR_block_at])) {
        not_smaller(v, VR_dog_at, VR_block_at, " (the teeth meet after the ring)", msg, n,
                    &used);
        problems++;
    }
    for (k = 0; k < 3; k++)
        if (v[pairs[k][0]] >= v[pairs[k][1]]) {
            not_smaller(v, pairs[k][0], pairs[k][1], "", msg, n, &used);
            problems++;
        }
    return problems;
}

/* ActuatorPlant._derive: the extended model's constants (loads switched on) */
static void derive_extended(ModelData *m, const double *v)
{
    int k;
    double drag;
    m->two_mass = v[VR_backlash] > 0.0;
    m->thermal = v[VR_R_th] > 0.0;
    m->i_T = m->two_mass ? 7 : 5;
    m->synchro = v[VR_J_in] > 0.0;
    m->housing = m->thermal && v[VR_R_th_ha] > 0.0;
    m->i_S = m->i_T + (m->thermal ? 1 : 0) + (m->housing ? 1 : 0);
    /* _bristles: the LuGre bristles after every other state */
    m->i_Z = m->i_S + (m->synchro ? 2 : 0);
    m->stick_fork = v[VR_x_pre] > 0.0 && v[VR_F_c] + v[VR_F_s] > 0.0;
    m->stick_motor = v[VR_x_pre] > 0.0 && v[VR_T_c] > 0.0;
    m->i_M = m->i_Z + (m->stick_fork ? 1 : 0);
    m->ns = m->i_M + (m->stick_motor ? 1 : 0);
    m->sag = v[VR_R_bat] > 0.0;
    m->R_bat = v[VR_R_bat];
    m->R_ref = v[VR_R_a];
    m->alpha_R = v[VR_alpha_R];
    m->T_ref = v[VR_T_ref];
    m->R_th = v[VR_R_th];
    m->C_th = v[VR_C_th];
    m->R_th_ha = v[VR_R_th_ha];
    m->C_th_h = v[VR_C_th_h];
    m->alpha_K = v[VR_alpha_K];
    m->K_factor = v[VR_K_factor];
    m->K_t_ref = v[VR_K_t];
    m->K_e_ref = v[VR_K_e];
    m->stiction = v[VR_F_s] > 0.0 && !m->stick_fork;
    m->F_s = v[VR_F_s];
    m->v_s = v[VR_v_s];
    m->detents = v[VR_F_det] > 0.0;
    m->detent_scale = v[VR_F_det] / (0.75 * sqrt(3.0));
    m->w_det = v[VR_w_det];
    m->blockers = v[VR_J_sync] > 0.0 || m->synchro;
    m->dogs = m->synchro && v[VR_F_dog] > 0.0;
    m->presync = m->synchro && v[VR_F_sync] > 0.0;
    m->J_in = v[VR_J_in];
    m->dw0 = v[VR_dw0];
    m->dw_tol = v[VR_dw_tol];
    m->cone = v[VR_mu_cone] * v[VR_R_cone] / sin(v[VR_alpha_cone]);
    /* _drag_torques: -T at the upshift gear, +T at the other, T_drag at T_oil */
    drag = v[VR_T_drag] * oil_drag_factor(v[VR_oil_nu_hot], v[VR_oil_nu_cold], v[VR_T_oil],
                                          v[VR_T_oil_ref], v[VR_drag_exp]);
    for (k = 0; k < 2; k++)
        m->drags[k] = (int)v[VR_upshift_gear] == k + 1 ? -drag : drag;
    m->dw_clash = v[VR_dw_clash];
    m->dog_seed = v[VR_dog_seed];
    m->dog_at = v[VR_dog_at];
    m->dog_width = v[VR_dog_width];
    m->J_sync = v[VR_J_sync];
    m->block_at = v[VR_block_at];
    m->block.k = v[VR_k_block];
    m->block.c = v[VR_c_block];
    m->block.r = v[VR_stop_ramp];
    m->screw = v[VR_eta_back] > 0.0;
    m->up = 0.5 * (1.0 / v[VR_eta] - 1.0);
    m->down = 0.5 * (1.0 - v[VR_eta_back]);
    m->inv_eta = 1.0 / v[VR_eta];
    m->limit = v[VR_I_max] > 0.0;
    m->band = CURRENT_LIMIT_BAND * v[VR_I_max];
    m->onset = v[VR_I_max] - m->band;
    m->half = 0.5 * v[VR_backlash];
    m->fork.k = v[VR_k_fork];
    m->fork.c = v[VR_c_fork];
    m->fork.r = v[VR_stop_ramp];
    m->m_fork = v[VR_m_fork];
    m->drop = v[VR_V_drop] > 0.0;
    m->V_drop = v[VR_V_drop];
    m->i_drop = v[VR_i_drop];
    m->friction = v[VR_T_c] > 0.0;
    m->T_c = v[VR_T_c];
    for (k = 0; k < 5; k++)
        m->xweights[k] = 1.0 / EXTENDED_BOUNDS[k];
    if (m->two_mass)
        for (k = 0; k < 2; k++)
            m->xweights[5 + k] = 1.0 / FORK_BOUNDS[k];
    if (m->thermal)
        m->xweights[m->i_T] = 1.0 / WINDING_BOUND;
    if (m->housing)
        m->xweights[m->i_T + 1] = 1.0 / WINDING_BOUND;
    if (m->synchro)
        for (k = 0; k < 2; k++)
            m->xweights[m->i_S + k] = 1.0 / DRIVELINE_BOUNDS[k];
    for (k = m->i_Z; k < m->ns; k++)
        m->xweights[k] = 1.0 / FRICTION_BOUND;
}

/* the synchroniser windows fork_force loops over: both gears, or none without F_sync */
static int sync_windows(const double *v)
{
    return v[VR_F_sync] > 0.0 ? 2 : 0;
}

/* Sensors(params).reset(x_fork, i) */
static int reset_sensors(ModelData *m, const double *v, char *msg, size_t n)
{
    double x_fork = m->extended && m->two_mass ? m->y[5] : m->x;
    return sensors_reset(&m->sensors, v[VR_sensor_resolution], v[VR_sensor_noise],
                         v[VR_current_resolution], v[VR_current_noise], v[VR_sensor_delay],
                         v[VR_seed], v[VR_sensor_fs_error], v[VR_x_min],
                         v[VR_sensor_latency], x_fork, m->i, msg, n);
}

/* Every parameter is fixed (physics, sizes, seeds, methods): nothing to retune. */
void model_tune(ModelData *m, const double *v)
{
    (void)m;
    (void)v;
}

/* The rhs at the state and the held u and F_dist (kept for the outputs), then
 * the outputs (initialization; plant_me.h after the host moved the state) */
static int rhs_and_outputs(ModelData *m, double *v, char *msg, size_t n)
{
    if (m->extended) {
        xrhs(m, m->y, m->u, m->F_dist, m->xend);
        if (zero_division(m, msg, n))
            return 1;
    } else {
        rhs(m, m->i, m->w, m->x, m->u * m->V_bat, m->F_dist, m->end);
    }
    write_outputs(m, v);
    return 0;
}

/* ActuatorPlant.__init__: _derive, reset, then outputs() */
int model_init(ModelData *m, double *v, double t0, char *msg, size_t n)
{
    int overflow = 0, k;
    double g1 = v[VR_x_gear1], g2 = v[VR_x_gear2], neutral, dT, kK;
    (void)t0;
    if (n)
        msg[0] = '\0';
    /* _at_ambient: R_a, K_t, K_e at T_amb, times K_factor (x 1.0 is exact) */
    dT = v[VR_T_amb] - v[VR_T_ref];
    kK = v[VR_K_factor] * (1.0 + v[VR_alpha_K] * dT);
    m->R_a = v[VR_R_a] * (1.0 + v[VR_alpha_R] * dT);
    m->L_a = v[VR_L_a];
    m->K_e = v[VR_K_e] * kK;
    m->K_t = v[VR_K_t] * kK;
    m->T_amb = v[VR_T_amb];
    m->B_equ = v[VR_B_equ];
    m->V_bat = v[VR_V_bat];
    m->F_c = v[VR_F_c];
    m->c_v = v[VR_c_v];
    m->v_eps = v[VR_v_eps];
    m->sync_start = v[VR_sync_start];
    m->sync_end = v[VR_sync_end];
    m->x_min = v[VR_x_min];
    m->x_max = v[VR_x_max];
    m->stop.k = v[VR_k_stop];
    m->stop.c = v[VR_c_stop];
    m->stop.r = v[VR_stop_ramp];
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
    m->F_sync = v[VR_F_sync];
    m->dog_push[0] = m->win_dir[0] * v[VR_F_dog];
    m->dog_push[1] = m->win_dir[1] * v[VR_F_dog];
    m->nwin = sync_windows(v);
    m->sync_width = m->sync_start - m->sync_end;
    m->si = 1.0 / 1e-9;
    m->sw = 1.0 / 1e-7;
    m->sx = 1.0 / 1e-12;
    /* every real load off: today's model and integrator, operation for operation */
    m->extended = v[VR_F_s] > 0.0 || v[VR_F_det] > 0.0 || v[VR_backlash] > 0.0
                  || v[VR_J_sync] > 0.0 || v[VR_eta_back] > 0.0 || v[VR_I_max] > 0.0
                  || v[VR_T_c] > 0.0 || v[VR_V_drop] > 0.0 || v[VR_R_th] > 0.0
                  || v[VR_R_bat] > 0.0 || v[VR_J_in] > 0.0 || v[VR_x_pre] > 0.0;
    if (m->extended) {
        derive_extended(m, v);
        if (m->two_mass)
            m->J_t = v[VR_J_equ] + v[VR_J_s]
                     + (v[VR_m] - v[VR_m_fork]) * py_pow(m->lead, 2.0, NULL);
        /* the LuGre bristles: the fork's Coulomb and stiction become its g(v) */
        if (m->stick_fork) {
            lugre_init(&m->lugre_fork, v[VR_F_c], v[VR_F_s], v[VR_v_s], v[VR_x_pre],
                       m->two_mass ? v[VR_m_fork] : m->J_t / (m->lead * m->lead));
            m->F_c = 0.0;
        }
        if (m->stick_motor)
            lugre_init(&m->lugre_motor, v[VR_T_c] / m->lead, 0.0, v[VR_v_s], v[VR_x_pre],
                       m->J_t / (m->lead * m->lead));
    }
    m->x_lo = v[VR_x_min] - v[VR_x_margin];
    m->x_hi = v[VR_x_max] + v[VR_x_margin];
    m->i_bound = v[VR_i_ratio] * v[VR_V_bat] / v[VR_R_a];
    m->x_margin = v[VR_x_margin];
    m->i_ratio = v[VR_i_ratio];
    m->err_for_max_growth = py_pow(0.9 / 5.0, 5.0, NULL);
    m->zero_division = 0;
    m->i = 0.0;
    m->w = 0.0;
    m->x = v[VR_x0];
    m->u = 0.0;
    m->F_dist = 0.0;
    m->h_try = m->max_substep;
    if (m->extended) {
        for (k = 0; k < NS_MAX; k++)
            m->y[k] = 0.0;
        m->y[2] = m->x;
        if (m->two_mass)
            m->y[5] = m->x;
        if (m->thermal)
            m->y[m->i_T] = m->T_amb;
        if (m->housing)
            m->y[m->i_T + 1] = m->T_amb;
        if (m->synchro)
            m->y[m->i_S] = m->dw0;
        /* a gear whose blocker the fork is already past is engaged: synchronised */
        for (k = 0; k < 2; k++)
            m->released[k] = m->win_dir[k] * (m->win_gear[k] - m->x) < m->block_at;
    }
    m->clashes = 0.0;
    m->flying[0] = m->flying[1] = 0;
    m->dog_factors[0] = m->dog_factors[1] = 1.0;
    m->dog_draws = 0.0;
    if (reset_sensors(m, v, msg, n))
        return 1;
    return rhs_and_outputs(m, v, msg, n);
}

/* What model_step indexes with or branches on (the synchroniser windows, the
 * extended state's size, the loads switched on, the sensors' delay line) as
 * model_init sets it from v, and the outputs' state finite. The rhs kept for
 * the outputs may be infinite after an initialization with extreme parameters. */
int model_validate(const ModelData *m, const double *v, char *msg, size_t n)
{
    const int flags[12] = {m->stiction, m->detents, m->blockers, m->screw, m->limit,
                           m->two_mass, m->thermal, m->synchro, m->dogs, m->stick_fork,
                           m->stick_motor, m->presync};
    static const char *const names[12] = {"stiction", "detents", "blockers", "screw", "limit",
                                          "two_mass", "thermal", "synchro", "dogs",
                                          "stick_fork", "stick_motor", "presync"};
    double state[3];
    int k, windows = sync_windows(v);
    state[0] = m->i;   /* the state the outputs are made of (so finite after a step) */
    state[1] = m->w;
    state[2] = m->x;
    if (state_int("nwin", m->nwin, windows, windows, msg, n) ||
        state_flag("extended", m->extended, msg, n) ||
        state_flag("zero_division", m->zero_division, msg, n) ||
        state_finite("state (i, omega, x)", state, 3, msg, n))
        return 1;
    if (m->extended) {
        int i_T = m->two_mass ? 7 : 5, i_S = i_T + m->thermal + m->housing;
        int i_Z = i_S + 2 * m->synchro;
        int ns = i_Z + m->stick_fork + m->stick_motor;
        for (k = 0; k < 12; k++)
            if (state_flag(names[k], flags[k], msg, n))
                return 1;
        if (state_int("housing", m->housing, 0, m->thermal, msg, n) ||   /* needs R_th */
            state_int("presync", m->presync, 0, m->synchro, msg, n))     /* needs J_in */
            return 1;
        if (state_int("i_T", m->i_T, i_T, i_T, msg, n) ||
            state_int("i_S", m->i_S, i_S, i_S, msg, n) ||
            state_int("i_Z", m->i_Z, i_Z, i_Z, msg, n) ||
            state_int("i_M", m->i_M, i_Z + m->stick_fork, i_Z + m->stick_fork, msg, n) ||
            state_int("ns", m->ns, ns, ns, msg, n) ||
            state_flag("released[0]", m->released[0], msg, n) ||
            state_flag("released[1]", m->released[1], msg, n) ||
            state_flag("flying[0]", m->flying[0], msg, n) ||
            state_flag("flying[1]", m->flying[1], msg, n) ||
            state_finite("y", m->y, 3, msg, n) ||
            state_finite("clashes", &m->clashes, 1, msg, n) ||
            state_finite("dog_factors", m->dog_factors, 2, msg, n) ||
            state_finite("dog_draws", &m->dog_draws, 1, msg, n) ||
            (m->two_mass && state_finite("y[5] (x_fork)", &m->y[5], 1, msg, n)))
            return 1;
    }
    return sensors_validate(&m->sensors, v[VR_sensor_delay], v[VR_sensor_latency], msg, n);
}

static int step_budget(double h, char *msg, size_t n)
{
    char rh[32];
    py_repr(h, rh, sizeof rh);
    snprintf(msg, n, "StepBudgetExceeded: the plant needed more than %d internal steps "
             "within one communication step of %s s (stiff parameters?)", MAX_STEPS, rh);
    return 1;
}

/* _internal_step: the budget check, then the next internal step *dt, h_try or the
 * rest of the communication step (*last) */
static int internal_step(long steps, double h, double t, double h_try, double *dt, int *last,
                         char *msg, size_t n)
{
    if (steps > MAX_STEPS)
        return step_budget(h, msg, n);
    *dt = h - t;
    *last = h_try >= *dt * (1.0 - 1e-12);
    if (!*last)
        *dt = h_try;
    return 0;
}

/* _step_factor: 0.9 err^(-1/5), limited to [0.2, 5] */
static double step_factor(const ModelData *m, double err)
{
    double grow;
    if (err <= m->err_for_max_growth)
        return 5.0;
    grow = 0.9 * py_pow(err, -0.2, NULL);
    return grow > 0.2 ? grow : 0.2;
}

/* ActuatorPlant._step_ideal: the idealised model's integrator, (i, w, x) unrolled */
static int step_ideal(ModelData *m, double u, double F_dist, double h, char *msg, size_t n)
{
    double uV, h_max, si = m->si, sw = m->sw, sx = m->sx;
    double i = m->i, w = m->w, x = m->x, t = 0.0, h_try;
    double k1[4], k2[4], k3[4], k4[4], k5[4], k6[4], k7[4], end_rhs[4];
    long steps = 0;
    uV = u * m->V_bat;
    h_max = m->max_substep;
    rhs(m, i, w, x, uV, F_dist, k1);
    h_try = h_max < m->h_try ? h_max : m->h_try;
    for (;;) {
        double dt, ni, nw, nx, err, e, grow;
        int last, c;
        steps += 1;
        if (internal_step(steps, h, t, h_try, &dt, &last, msg, n))
            return 1;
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
        grow = step_factor(m, err);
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
    for (steps = 0; steps < 4; steps++)
        m->end[steps] = end_rhs[steps];
    return 0;
}

/* _combine: y + dt * sum(c k_j) over the tableau row (js, cs), state by state */
static void combine(const ModelData *m, const double *y, double dt, const int *js,
                    const double *cs, int nterms, double ks[7][NS_MAX + 1], double *out)
{
    int s, j;
    for (s = 0; s < m->ns; s++) {
        double acc = cs[0] * ks[js[0]][s];
        for (j = 1; j < nterms; j++)
            acc += cs[j] * ks[js[j]][s];
        out[s] = y[s] + dt * acc;
    }
}

/* ActuatorPlant._sync_landing: 1 and *cut if the step carries an impulse past
 * J_sync + tolerance */
static int sync_landing(const ModelData *m, const double *y, const double *yn, double dt,
                        double *cut)
{
    int g, found = 0;
    double J_sync = m->J_sync, best = 0.0;
    if (m->synchro) {
        double w0 = y[m->i_S], w1 = yn[m->i_S], tol = m->dw_tol;
        if (w0 > tol && w1 < tol - SPEED_TOLERANCE) {
            best = dt * (w0 - tol) / (w0 - w1);
            found = 1;
        }
        *cut = best;
        return found;
    }
    for (g = 0; g < 2; g++) {
        double J0 = y[3 + g], J1 = yn[3 + g];
        if (!m->released[g] && J1 > J_sync + SYNC_TOLERANCE && J0 < J_sync) {
            double d = dt * (J_sync - J0) / (J1 - J0);
            if (!found || d < best)
                best = d;
            found = 1;
        }
    }
    *cut = best;
    return found;
}

/* ActuatorPlant._synchronised: the ring of gear g may index */
static int synchronised(const ModelData *m, const double *y, int g)
{
    if (m->synchro)
        return y[3 + g] > 0.0 && y[m->i_S] <= m->dw_tol + SPEED_TOLERANCE;
    return y[3 + g] >= m->J_sync - SYNC_TOLERANCE;
}

/* ActuatorPlant._count_clashes: a gear in free flight whose sleeve reached dog_at */
static void count_clashes(ModelData *m, const double *yn)
{
    double x1 = m->two_mass ? yn[5] : yn[2];
    int g;
    for (g = 0; g < 2; g++)
        if (m->flying[g] && m->win_dir[g] * (m->win_gear[g] - x1) <= m->dog_at) {
            m->flying[g] = 0;
            if (fabs(yn[m->i_S]) > m->dw_clash)
                m->clashes += 1.0;
        }
}

/* ActuatorPlant._sync_events: release and re-arm; 1 if any changed */
static int sync_events(ModelData *m, double *y)
{
    int g, changed = 0;
    double x_f;
    if (!(m->J_sync > 0.0 || m->synchro))
        return 0;
    x_f = m->two_mass ? y[5] : y[2];
    for (g = 0; g < 2; g++) {
        if (!m->released[g] && synchronised(m, y, g)) {
            m->released[g] = changed = 1;
            m->flying[g] = m->synchro;
            if (m->synchro && m->dog_seed > 0.0) {   /* where the teeth will meet */
                m->dog_factors[g] = dog_phase_factor(m->dog_seed, m->dog_draws);
                m->dog_draws += 1.0;
            }
        } else if (m->win_dir[g] * (m->win_gear[g] - x_f) > m->sync_start
                   && (m->released[g] || y[3 + g] != 0.0)) {
            m->released[g] = 0;
            m->flying[g] = 0;
            y[3 + g] = 0.0;
            if (m->synchro)   /* the next synchronisation starts from dw0 */
                y[m->i_S] = m->dw0;
            changed = 1;
        }
    }
    return changed;
}

/* ActuatorPlant._step_extended: Dormand-Prince 5(4) on the extended state, with
 * the synchroniser events */
static int step_extended(ModelData *m, double u, double F_dist, double h, char *msg,
                         size_t n)
{
    static const int AJ[5][5] = {{0}, {0, 1}, {0, 1, 2}, {0, 1, 2, 3}, {0, 1, 2, 3, 4}};
    static const double AC[5][5] = {{A21}, {A31, A32}, {A41, A42, A43}, {A51, A52, A53, A54},
                                    {A61, A62, A63, A64, A65}};
    static const int BJ[5] = {0, 2, 3, 4, 5};
    static const double BC[5] = {B1, B3, B4, B5, B6};
    static const int EJ[6] = {0, 2, 3, 4, 5, 6};
    static const double EC[6] = {E1, E3, E4, E5, E6, E7};
    static const double ZERO[NS_MAX] = {0.0};
    double h_max = m->max_substep, y[NS_MAX], yn[NS_MAX], tmp[NS_MAX], ks[7][NS_MAX + 1];
    double end[NS_MAX + 1], errs[NS_MAX];
    double t = 0.0, h_try, cut = 0.0;
    int ns = m->ns, have_cut = 0, s;
    long steps = 0;
    for (s = 0; s < NS_MAX; s++)
        y[s] = m->y[s];
    xrhs(m, y, u, F_dist, ks[0]);
    h_try = h_max < m->h_try ? h_max : m->h_try;
    for (;;) {
        double dt, err, grow;
        int last, row;
        steps += 1;
        if (internal_step(steps, h, t, h_try, &dt, &last, msg, n))
            return 1;
        if (have_cut && cut < dt) {
            dt = cut;
            last = 0;
        }
        for (row = 0; row < 5; row++) {
            combine(m, y, dt, AJ[row], AC[row], row + 1, ks, tmp);
            xrhs(m, tmp, u, F_dist, ks[row + 1]);
        }
        combine(m, y, dt, BJ, BC, 5, ks, yn);
        xrhs(m, yn, u, F_dist, end);
        for (s = 0; s <= ns; s++)
            ks[6][s] = end[s];
        if (zero_division(m, msg, n))
            return 1;
        err = 0.0;
        combine(m, ZERO, dt, EJ, EC, 6, ks, errs);
        for (s = 0; s < ns; s++) {
            double e = fabs(errs[s]) * m->xweights[s];
            if (e > err || e != e)
                err = e;
        }
        grow = step_factor(m, err);
        if (err <= 1.0 || err != err || dt < MIN_STEP * h) {
            double h_new, landing;
            if (sync_landing(m, y, yn, dt, &landing)) {
                cut = landing;
                have_cut = 1;
                continue;
            }
            if (m->synchro)
                count_clashes(m, yn);
            for (s = 0; s < ns; s++)
                y[s] = yn[s];
            for (s = 0; s <= ns; s++)
                ks[0][s] = end[s];
            t += dt;
            h_new = dt * grow;
            if ((last || (have_cut && dt == cut)) && !(h_new > h_try))
                h_new = h_try;
            h_try = h_new < h_max ? h_new : h_max;
            have_cut = 0;
            if (sync_events(m, y)) {
                xrhs(m, y, u, F_dist, end);
                for (s = 0; s <= ns; s++)
                    ks[0][s] = end[s];
                if (zero_division(m, msg, n))
                    return 1;
            }
            if (last)
                break;
        } else {
            h_try = dt * grow;
        }
    }
    for (s = 0; s < ns; s++)
        m->y[s] = y[s];
    for (s = 0; s <= ns; s++)
        m->xend[s] = end[s];
    m->h_try = h_try;
    m->i = y[0];
    m->w = y[1];
    m->x = y[2];
    return 0;
}

/* ActuatorPlant._check_plausible: ImplausibleState with Python's text */
static int check_plausible(const ModelData *m, char *msg, size_t n)
{
    char a[32], b[32];
    double x = m->x, i = m->i;
    if ((x < m->x_lo || x > m->x_hi) && x - x == 0.0) {
        py_repr(x, a, sizeof a);
        py_repr(m->x_margin, b, sizeof b);
        snprintf(msg, n, "ImplausibleState: fork position x = %s m left [%.6g, %.6g] m (end "
                 "stops widened by x_margin = %s m)", a, m->x_lo, m->x_hi, b);
        return 1;
    }
    if (fabs(i) > m->i_bound && i - i == 0.0) {
        py_repr(i, a, sizeof a);
        py_repr(m->i_ratio, b, sizeof b);
        snprintf(msg, n, "ImplausibleState: armature current i = %s A exceeds i_ratio = %s "
                 "times the stall current V_bat/R_a (%.6g A)", a, b, m->i_bound);
        return 1;
    }
    return 0;
}

/* the duty cycle the bridge applies: u clipped to [-1, 1] */
static double clip_duty(double u)
{
    return u < -1.0 ? -1.0 : (u > 1.0 ? 1.0 : u);
}

/* ActuatorPlant.step: u clipped and held with F_dist over [t, t + h] */
int model_step(ModelData *m, double *v, double t_comm, double h, char *msg, size_t n)
{
    double u = v[VR_u], F_dist = v[VR_F_dist];
    (void)t_comm;
    if (n)
        msg[0] = '\0';
    u = clip_duty(u);
    m->u = u;
    m->F_dist = F_dist;
    if (m->extended ? step_extended(m, u, F_dist, h, msg, n)
                    : step_ideal(m, u, F_dist, h, msg, n))
        return 1;
    if (check_plausible(m, msg, n))
        return 1;
    if (!m->sensors.exact
        && sensors_sample(&m->sensors, m->extended && m->two_mass ? m->y[5] : m->x, m->i,
                          h, msg, n))
        return 1;
    write_outputs(m, v);
    return 0;
}

#include "plant_me.h"   /* Model Exchange over the same state and right-hand side */
