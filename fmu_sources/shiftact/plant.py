"""Shift actuator physics: brushed DC motor -> ball screw -> nut -> shift fork.

    L_a di/dt = u V_bat - R_a i - K_e w
    J_t dw/dt = K_t i - B_equ w - T_load,     J_t = J_equ + J_s + m (h/2pi)^2
    dx/dt     = (h/2pi) w,                    T_load = F_fork h / (2 pi eta)

F_fork is the axial load on the nut, positive when it resists motion in +x:
smooth Coulomb + viscous friction, a synchroniser force window on the neutral
side of each gear position (resisting motion towards that gear only), travel
end stops (spring-damper) and the external disturbance F_dist (positive pushes
the fork in +x). The paper's sliding-screw torque F d tan(beta+phi)/2 reduces
to the ball-screw form above; its reflected mass term m L/2pi is replaced by
the dimensionally correct m (h/2pi)^2 (docs/deviations.md).

Standard library only: this module ships inside the FMU's resources.
"""

import math

from .interface import INPUT, OUTPUT, PARAMETER, Interface, Var

TWO_PI = 2.0 * math.pi
STOP_DAMPING_RAMP = 1e-4  # m of penetration over which end-stop contact fades in
# Local error bounds per internal step on (i [A], omega [rad/s], x [m]). Against a
# tight solve_ivp reference the fork position then stays within ~1e-10 m over
# 1 s of an aggressive duty sequence (tests/test_integrator.py, docs/performance.md).
ERROR_BOUNDS = (1e-9, 1e-7, 1e-12)

# Dormand-Prince 5(4) tableau: stages A, 5th-order weights B (B2 = 0, B7 = 0),
# error weights E = B - B* of the embedded 4th-order solution.
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = (71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525,
                          -1 / 40)
_ERR_FOR_MAX_GROWTH = (0.9 / 5.0) ** 5   # below this error 0.9 err^(-1/5) exceeds 5
_MIN_STEP = 1e-9                         # smallest internal step, as a fraction of h
MAX_STEPS = 20000                        # internal steps allowed in one communication step


class StepBudgetExceeded(ArithmeticError):
    """The ODE needs more internal steps than MAX_STEPS: parameters too stiff."""

INTERFACE = Interface("ShiftActuatorPlant", (
    "AMT gear-shift actuator: brushed DC motor driving a ball screw that pushes "
    "the shift fork. States: armature current, motor speed, fork position."), [
    Var("u", INPUT, 0.0, "1", "PWM duty cycle, clipped to [-1, 1]; armature voltage u*V_bat",
        lo=-1.0, hi=1.0),
    Var("F_dist", INPUT, 0.0, "N", "External force on the fork, positive in +x"),
    Var("x", OUTPUT, unit="m", description="Fork (nut) position"),
    Var("v", OUTPUT, unit="m/s", description="Fork velocity"),
    Var("a", OUTPUT, unit="m/s2", description="Fork acceleration (held input, end of step)"),
    Var("i", OUTPUT, unit="A", description="Armature current"),
    Var("omega", OUTPUT, unit="rad/s", description="Motor (screw) angular velocity"),
    Var("F_fork", OUTPUT, unit="N", description="Axial load on the nut (resists +x motion)"),
    Var("R_a", PARAMETER, 0.4933, "Ohm", "Armature resistance (Table 1)", lo=0.0, lo_open=True),
    Var("L_a", PARAMETER, 0.005, "H", "Armature inductance (Table 1)", lo=0.0, lo_open=True),
    Var("K_e", PARAMETER, 0.0189, "V.s/rad", "Back-EMF constant (Table 1)", lo=0.0, lo_open=True),
    Var("K_t", PARAMETER, 0.0187, "N.m/A", "Torque constant (Table 1)", lo=0.0, lo_open=True),
    Var("J_equ", PARAMETER, 2.5e-5, "kg.m2", "Motor + coupling inertia (Table 1)", lo=0.0, lo_open=True),
    Var("B_equ", PARAMETER, 0.0012, "N.m.s/rad", "Equivalent viscous damping (Table 1)", lo=0.0),
    Var("h", PARAMETER, 0.004, "m", "Ball-screw lead (Table 1)", lo=0.0, lo_open=True),
    Var("V_bat", PARAMETER, 24.0, "V", "Supply voltage (not in the paper; 24 V commercial-vehicle AMT)",
        lo=0.0, lo_open=True),
    Var("J_s", PARAMETER, 2e-6, "kg.m2", "Ball-screw inertia (not in the paper; 12 mm x 100 mm steel screw)",
        lo=0.0),
    Var("m", PARAMETER, 0.5, "kg", "Nut + fork + sleeve mass (not in the paper)", lo=0.0),
    Var("eta", PARAMETER, 0.9, "1", "Ball-screw efficiency (not in the paper)", lo=0.0, hi=1.0,
        lo_open=True),
    Var("F_c", PARAMETER, 20.0, "N", "Coulomb friction force on the fork", lo=0.0),
    Var("c_v", PARAMETER, 50.0, "N.s/m", "Viscous friction coefficient on the fork", lo=0.0),
    Var("v_eps", PARAMETER, 1e-3, "m/s", "Velocity scale of the tanh friction regularisation",
        lo=0.0, lo_open=True),
    Var("x_gear1", PARAMETER, 0.0164, "m", "Gear 1 position (bench)"),
    Var("x_gear2", PARAMETER, 0.0466, "m", "Gear 2 position (bench)"),
    Var("F_sync", PARAMETER, 250.0, "N", "Peak synchroniser force", lo=0.0),
    Var("sync_start", PARAMETER, 0.006, "m", "Synchroniser window begins this far before a gear",
        lo=0.0, lo_open=True),
    Var("sync_end", PARAMETER, 0.002, "m", "Synchroniser window ends this far before a gear", lo=0.0),
    Var("x_min", PARAMETER, 0.0144, "m", "Lower travel end stop"),
    Var("x_max", PARAMETER, 0.0486, "m", "Upper travel end stop"),
    Var("k_stop", PARAMETER, 1e6, "N/m", "End-stop stiffness", lo=0.0),
    Var("c_stop", PARAMETER, 2000.0, "N.s/m", "End-stop damping", lo=0.0),
    Var("x0", PARAMETER, 0.0164, "m", "Initial position (default: gear 1)"),
    Var("max_substep", PARAMETER, 1e-3, "s",
        "Largest internal step of the adaptive Runge-Kutta integrator", lo=0.0, lo_open=True),
])


def check_geometry(p):
    """Cross-parameter consistency the per-variable ranges cannot express."""
    problems = []
    if p["sync_end"] >= p["sync_start"]:
        problems.append(f"parameter sync_end = {p['sync_end']!r} must be smaller than "
                        f"sync_start = {p['sync_start']!r}")
    if p["x_min"] >= p["x_max"]:
        problems.append(f"parameter x_min = {p['x_min']!r} must be smaller than "
                        f"x_max = {p['x_max']!r}")
    if p["x_gear1"] >= p["x_gear2"]:
        problems.append(f"parameter x_gear1 = {p['x_gear1']!r} must be smaller than "
                        f"x_gear2 = {p['x_gear2']!r}")
    return problems


def _force_function(p, gears, sync_width):
    """fork_force(x, v, F_dist): axial load on the nut [N], positive when resisting
    motion in +x. A closure over the parameters: the integrator calls it 40 times
    per 1 ms step, so no dictionary look-ups on that path."""
    F_c, c_v, veps, F_sync = p["F_c"], p["c_v"], p["v_eps"], p["F_sync"]
    sync_start, sync_end, x_min, x_max = p["sync_start"], p["sync_end"], p["x_min"], p["x_max"]
    tanh, cos = math.tanh, math.cos
    # (gear, direction, direction * F_sync); no windows without a synchroniser force
    windows = tuple((g, d, d * F_sync) for g, d in gears) if F_sync > 0.0 else ()
    stop_push = _stop_function(p["k_stop"], p["c_stop"])

    def fork_force(x, v, F_dist):
        F = F_c * tanh(v / veps) + c_v * v - F_dist
        for gear, direction, push in windows:
            d = direction * (gear - x)          # distance before the gear, neutral side > 0
            if sync_end < d < sync_start:
                # tanh(s)(1 + tanh(s))/2: smooth, -> 1 towards the gear, -> 0 away
                # from it, same sign as the velocity (dissipative) everywhere.
                s = tanh(direction * v / veps)
                shape = 0.5 * (1.0 - cos(TWO_PI * (d - sync_end) / sync_width))
                F += push * shape * s * 0.5 * (1.0 + s)
        if x < x_min:
            F -= stop_push(x_min - x, -v)
        if x > x_max:
            F += stop_push(x - x_max, v)
        return F

    return fork_force


def _stop_function(k_stop, c_stop):
    """Contact force of an end stop at penetration pen > 0, moving inwards at v_in.

    Spring and damper fade in over STOP_DAMPING_RAMP (quadratic spring onset,
    smoothstep damping) so the force is C1 in the state and the integrator keeps its order;
    a contact pushes, never pulls.
    """
    r = STOP_DAMPING_RAMP

    def stop_push(pen, v_in):
        if pen < r:
            s = pen / r
            spring = k_stop * pen * pen / (2.0 * r)
            damper = c_stop * v_in * s * s * (3.0 - 2.0 * s)
        else:
            spring = k_stop * (pen - 0.5 * r)
            damper = c_stop * v_in
        push = spring + damper
        return push if push > 0.0 else 0.0

    return stop_push


def _rhs_function(p, lead, torque_per_force, J_t, fork_force):
    """rhs(i, w, x, u V_bat, F_dist) -> (di/dt, dw/dt, dx/dt, F_fork)."""
    R_a, K_e, L_a, K_t, B_equ = p["R_a"], p["K_e"], p["L_a"], p["K_t"], p["B_equ"]

    def rhs(i, w, x, uV, F_dist):
        v = lead * w
        F = fork_force(x, v, F_dist)
        return ((uV - R_a * i - K_e * w) / L_a,
                (K_t * i - B_equ * w - F * torque_per_force) / J_t, v, F)

    return rhs


class ActuatorPlant:
    """The actuator ODE with an adaptive Runge-Kutta integrator holding (u, F_dist)."""

    def __init__(self, params=None):
        self.params = INTERFACE.parameters(params)
        self._derive()
        self.reset()

    def _derive(self):
        p = self.params
        self.lead = p["h"] / TWO_PI                    # m per rad
        self.J_t = p["J_equ"] + p["J_s"] + p["m"] * self.lead ** 2
        self.torque_per_force = self.lead / p["eta"]   # N*m per N of axial load
        g1, g2 = p["x_gear1"], p["x_gear2"]
        neutral = 0.5 * (g1 + g2)
        # (gear position, direction of travel towards it from neutral)
        self.gears = ((g1, -1.0 if g1 < neutral else 1.0), (g2, 1.0 if g2 > neutral else -1.0))
        self.sync_width = p["sync_start"] - p["sync_end"]
        self.fork_force = _force_function(p, self.gears, self.sync_width)
        self._rhs = _rhs_function(p, self.lead, self.torque_per_force, self.J_t, self.fork_force)
        self._error_weights = tuple(1.0 / e for e in ERROR_BOUNDS)

    def reset(self):
        self.i = 0.0
        self.w = 0.0
        self.x = self.params["x0"]
        self.u = 0.0
        self.F_dist = 0.0
        self.h_try = self.params["max_substep"]   # next internal step to try
        self._end = None   # (i, w, x, u, F_dist, rhs there) left by the last step

    def derivatives(self, i, w, x, u, F_dist):
        """(di/dt, dw/dt, dx/dt) for duty u (already clipped) and disturbance F_dist."""
        return self._rhs(i, w, x, u * self.params["V_bat"], F_dist)[:3]

    def step(self, u, F_dist, h):
        """Advance by h with u (clipped to [-1, 1]) and F_dist held constant.

        Adaptive Dormand-Prince 5(4) (local extrapolation, FSAL) under the
        absolute error bounds ERROR_BOUNDS, internal steps <= max_substep; the
        proposed next internal step carries over to the next call (it is part
        of the state, so a restored state continues identically).
        """
        u = -1.0 if u < -1.0 else (1.0 if u > 1.0 else u)
        self.u, self.F_dist = u, F_dist
        f = self._rhs
        uV = u * self.params["V_bat"]
        h_max = self.params["max_substep"]
        si, sw, sx = self._error_weights
        i, w, x = self.i, self.w, self.x
        k1i, k1w, k1x, _ = f(i, w, x, uV, F_dist)
        t = 0.0
        steps = 0
        # min()/max() builtins cost ~0.4 us a call here: plain comparisons, same results
        h_try = h_max if h_max < self.h_try else self.h_try
        while True:
            steps += 1
            if steps > MAX_STEPS:
                raise StepBudgetExceeded(
                    f"the plant needed more than {MAX_STEPS} internal steps within one "
                    f"communication step of {h!r} s (stiff parameters?)")
            dt = h - t
            last = h_try >= dt * (1.0 - 1e-12)
            if not last:
                dt = h_try
            k2i, k2w, k2x, _ = f(i + dt * (A21 * k1i), w + dt * (A21 * k1w), x + dt * (A21 * k1x),
                                 uV, F_dist)
            k3i, k3w, k3x, _ = f(i + dt * (A31 * k1i + A32 * k2i), w + dt * (A31 * k1w + A32 * k2w),
                                 x + dt * (A31 * k1x + A32 * k2x), uV, F_dist)
            k4i, k4w, k4x, _ = f(i + dt * (A41 * k1i + A42 * k2i + A43 * k3i),
                                 w + dt * (A41 * k1w + A42 * k2w + A43 * k3w),
                                 x + dt * (A41 * k1x + A42 * k2x + A43 * k3x), uV, F_dist)
            k5i, k5w, k5x, _ = f(i + dt * (A51 * k1i + A52 * k2i + A53 * k3i + A54 * k4i),
                                 w + dt * (A51 * k1w + A52 * k2w + A53 * k3w + A54 * k4w),
                                 x + dt * (A51 * k1x + A52 * k2x + A53 * k3x + A54 * k4x), uV, F_dist)
            k6i, k6w, k6x, _ = f(i + dt * (A61 * k1i + A62 * k2i + A63 * k3i + A64 * k4i + A65 * k5i),
                                 w + dt * (A61 * k1w + A62 * k2w + A63 * k3w + A64 * k4w + A65 * k5w),
                                 x + dt * (A61 * k1x + A62 * k2x + A63 * k3x + A64 * k4x + A65 * k5x),
                                 uV, F_dist)
            ni = i + dt * (B1 * k1i + B3 * k3i + B4 * k4i + B5 * k5i + B6 * k6i)
            nw = w + dt * (B1 * k1w + B3 * k3w + B4 * k4w + B5 * k5w + B6 * k6w)
            nx = x + dt * (B1 * k1x + B3 * k3x + B4 * k4x + B5 * k5x + B6 * k6x)
            r7 = f(ni, nw, nx, uV, F_dist)
            k7i, k7w, k7x, _ = r7
            err = abs(dt * (E1 * k1i + E3 * k3i + E4 * k4i + E5 * k5i + E6 * k6i + E7 * k7i)) * si
            e = abs(dt * (E1 * k1w + E3 * k3w + E4 * k4w + E5 * k5w + E6 * k6w + E7 * k7w)) * sw
            if e > err:
                err = e
            e = abs(dt * (E1 * k1x + E3 * k3x + E4 * k4x + E5 * k5x + E6 * k6x + E7 * k7x)) * sx
            if e > err:
                err = e
            # step-size factor 0.9 err^(-1/5), limited to [0.2, 5]
            if err <= _ERR_FOR_MAX_GROWTH:
                grow = 5.0
            else:
                grow = 0.9 * err ** -0.2
                grow = grow if grow > 0.2 else 0.2
            # NaN (overflow) or a vanishing step: accept, the FMU then reports the
            # non-finite outputs instead of looping here
            if err <= 1.0 or err != err or dt < _MIN_STEP * h:
                i, w, x, end_rhs = ni, nw, nx, r7
                k1i, k1w, k1x = k7i, k7w, k7x
                t += dt
                # a last step shortened to land on h says nothing against h_try
                h_new = dt * grow
                if last and not h_new > h_try:
                    h_new = h_try
                h_try = h_new if h_new < h_max else h_max
                if last:
                    break
            else:
                h_try = dt * grow
        self.i, self.w, self.x, self.h_try = i, w, x, h_try
        self._end = (i, w, x, u, F_dist, end_rhs)   # FSAL: outputs() needs this evaluation

    def outputs(self):
        """Output values (INTERFACE order) at the current state and held inputs."""
        e = self._end
        if (e and e[0] is self.i and e[1] is self.w and e[2] is self.x and e[3] is self.u
                and e[4] is self.F_dist):   # the very objects the last step left: its rhs holds
            _, dw, v, F = e[5]
        else:
            _, dw, v, F = self._rhs(self.i, self.w, self.x, self.u * self.params["V_bat"],
                                    self.F_dist)
        return {"x": self.x, "v": v, "a": self.lead * dw, "i": self.i, "omega": self.w,
                "F_fork": F}

    def get_state(self):
        return [self.i, self.w, self.x, self.u, self.F_dist, self.h_try]

    def set_state(self, state):
        self.i, self.w, self.x, self.u, self.F_dist, self.h_try = state
