"""Monolithic reference of the closed loop, independent of FMI and of the plant's
RK4: the plant ODE integrated by scipy's solve_ivp (DOP853, rtol 1e-10) with
the duty and the disturbance held over each step, the FTAC law of
``shiftact.ftac`` sampled exactly as the Gauss-Seidel master samples it.

Row k, like the master's trace, holds the sources at t_k and the outputs
readable at t_k: the plant state at t_k, its acceleration with the inputs held
over [t_{k-1}, t_k], and the duty u_{k-1} computed at t_{k-1}.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

from shiftact import ftac, plant as plant_mod

from .scenario import SOURCE_SIGNALS

RTOL = 1e-10
# Absolute tolerances of (i [A], omega [rad/s], x [m]): 1e-12 of their typical size.
ATOL = (1e-11, 1e-10, 1e-14)
PLANT_OUTPUTS = [v.name for v in plant_mod.INTERFACE.variables if v.causality == "output"]
CONTROLLER_OUTPUTS = [v.name for v in ftac.INTERFACE.variables if v.causality == "output"]
# The FMU whose law this reference implements.
CONTROLLER_FMU = ftac.INTERFACE.model_name


class ReferenceError_(ValueError):
    """The reference cannot represent the requested system."""


def columns():
    return (["time"] + list(SOURCE_SIGNALS) + [f"controller.{n}" for n in CONTROLLER_OUTPUTS]
            + [f"plant.{n}" for n in PLANT_OUTPUTS])


def units():
    """'instance.variable' -> unit of every output column."""
    out = {f"controller.{v.name}": v.unit for v in ftac.INTERFACE.variables}
    out.update({f"plant.{v.name}": v.unit for v in plant_mod.INTERFACE.variables})
    return out


def simulate(scenario, plant_params, controller_params, stop_time, step, start_time=0.0,
             rtol=RTOL, atol=ATOL):
    """The reference trace as an array with ``columns()``; one row per step."""
    n = round((stop_time - start_time) / step)
    plant = plant_mod.ActuatorPlant(plant_params)
    if plant.extended or not plant.sensors.exact:
        raise ReferenceError_("the reference models the idealised plant with exact sensors "
                              "(every real load and sensor parameter 0)")
    law = ftac.FTACLaw(controller_params)
    y = np.array([plant.i, plant.w, plant.x], dtype=float)
    u = F = 0.0   # inputs held over the previous step (the plant's start values)

    def rhs(t, s, u, F):
        return plant.derivatives(s[0], s[1], s[2], u, F)

    def row(t, src, y, u, F):
        i, w, x = (float(c) for c in y)
        v = plant.lead * w
        _, dw, _ = plant.derivatives(i, w, x, u, F)
        outs = {"x": x, "v": v, "a": plant.lead * dw, "i": i, "omega": w,
                "F_fork": plant.fork_force(x, v, F), "x_fork": x, "x_meas": x, "i_meas": i}
        return ([t] + list(src.values()) + [law.out[c] for c in CONTROLLER_OUTPUTS]
                + [outs[c] for c in PLANT_OUTPUTS]), outs

    out = np.empty((n + 1, len(columns())))
    src = scenario.sources(start_time)
    out[0], meas = row(start_time, src, y, u, F)
    first_step = None
    for k in range(n):
        t = start_time + k * step
        law.compute(src["reference.x_ref"], src["reference.x_ref_dot"],
                    src["reference.x_ref_ddot"], meas["x"], meas["v"], meas["a"])
        law.adapt(step)
        duty = law.out["u"]
        u = -1.0 if duty < -1.0 else (1.0 if duty > 1.0 else duty)
        F = src["disturbance.F"]
        sol = solve_ivp(rhs, (t, t + step), y, method="DOP853", rtol=rtol, atol=atol,
                        args=(u, F), first_step=first_step)
        if not sol.success:
            raise ReferenceError_(f"solve_ivp failed at t = {t:.6g} s: {sol.message}")
        y = sol.y[:, -1]
        if len(sol.t) > 1:
            first_step = min(step, sol.t[-1] - sol.t[-2])
        t_next = start_time + (k + 1) * step
        src = scenario.sources(t_next)
        out[k + 1], meas = row(t_next, src, y, u, F)
    return out


def compare(cosim_frame, ref, cols=None):
    """{column: (max |d|, RMS d)} over the rows both traces hold."""
    names = columns()
    cols = cols or [c for c in names[1:] if c in cosim_frame and not c.startswith(
        ("reference.", "disturbance."))]
    m = min(len(cosim_frame), len(ref))
    if m and not np.array_equal(cosim_frame["time"].to_numpy()[:m], ref[:m, 0]):
        raise ReferenceError_("the co-simulation and the reference sample different times")
    stats = {}
    for c in cols:
        d = cosim_frame[c].to_numpy()[:m] - ref[:m, names.index(c)]
        stats[c] = (float(np.max(np.abs(d))), float(math.sqrt(np.mean(d * d))))
    return stats
