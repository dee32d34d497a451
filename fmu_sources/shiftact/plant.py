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
    Var("max_substep", PARAMETER, 1e-4, "s", "Largest internal RK4 step", lo=0.0, lo_open=True),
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
    smoothstep damping) so the force is C1 in the state and RK4 keeps its order;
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
        return max(0.0, spring + damper)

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
    """The actuator ODE with a fixed-step RK4 integrator holding (u, F_dist)."""

    def __init__(self, params=None):
        p = INTERFACE.defaults()
        if params:
            unknown = set(params) - set(p)
            if unknown:
                raise KeyError(f"unknown plant parameter(s): {', '.join(sorted(unknown))}")
            p.update(params)
        self.params = p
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
        self._substeps = {}   # h -> (n, dt, dt/2, dt/6)

    def reset(self):
        self.i = 0.0
        self.w = 0.0
        self.x = self.params["x0"]
        self.u = 0.0
        self.F_dist = 0.0

    def derivatives(self, i, w, x, u, F_dist):
        """(di/dt, dw/dt, dx/dt) for duty u (already clipped) and disturbance F_dist."""
        return self._rhs(i, w, x, u * self.params["V_bat"], F_dist)[:3]

    def _substep(self, h):
        n = max(1, math.ceil(h / self.params["max_substep"] - 1e-9))
        dt = h / n
        return n, dt, 0.5 * dt, dt / 6.0

    def step(self, u, F_dist, h):
        """Advance by h with u (clipped to [-1, 1]) and F_dist held constant."""
        u = -1.0 if u < -1.0 else (1.0 if u > 1.0 else u)
        self.u, self.F_dist = u, F_dist
        sub = self._substeps.get(h)
        if sub is None:
            sub = self._substeps[h] = self._substep(h)
        n, dt, dt2, dt6 = sub
        f = self._rhs
        uV = u * self.params["V_bat"]
        i, w, x = self.i, self.w, self.x
        for _ in range(n):
            k1i, k1w, k1x, _F = f(i, w, x, uV, F_dist)
            k2i, k2w, k2x, _F = f(i + dt2 * k1i, w + dt2 * k1w, x + dt2 * k1x, uV, F_dist)
            k3i, k3w, k3x, _F = f(i + dt2 * k2i, w + dt2 * k2w, x + dt2 * k2x, uV, F_dist)
            k4i, k4w, k4x, _F = f(i + dt * k3i, w + dt * k3w, x + dt * k3x, uV, F_dist)
            i += dt6 * (k1i + 2.0 * k2i + 2.0 * k3i + k4i)
            w += dt6 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
            x += dt6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        self.i, self.w, self.x = i, w, x

    def outputs(self):
        """Output values (INTERFACE order) at the current state and held inputs."""
        _, dw, v, F = self._rhs(self.i, self.w, self.x, self.u * self.params["V_bat"], self.F_dist)
        return {"x": self.x, "v": v, "a": self.lead * dw, "i": self.i, "omega": self.w,
                "F_fork": F}

    def get_state(self):
        return [self.i, self.w, self.x, self.u, self.F_dist]

    def set_state(self, state):
        self.i, self.w, self.x, self.u, self.F_dist = state
