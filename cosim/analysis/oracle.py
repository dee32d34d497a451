"""The plain closed loop: a plant and an FTAC-type law stepped in Python with
the master's data flow and no FMI in between.

One loop serves three purposes: with the plant's own integrator it is the
benchmark's floor (cosim.analysis.bench) and the test oracle of the master's
wiring, whose traces it must equal bit for bit; with the plant ODE integrated
by solve_ivp it is the validation reference (cosim.analysis.reference).

Data flow as the master's (cosim.engine.master): at t_k the law samples the
sources and the plant outputs of t_k; the plant then holds the duty over
[t_k, t_k+1] (Gauss-Seidel), or the previous duty (``delay``: Jacobi).
"""


def closed_loop(scenario, plant, law, steps, h, record, t0=0.0, delay=False):
    """Run ``steps`` steps of ``h`` from ``t0``; ``record(t, outputs)`` gets the
    plant outputs at t0 and after each step (``law.out`` holds the law's).

    ``plant`` has step(u, F_dist, h) and outputs() (a dict with x, v, a);
    ``law`` has step(x_ref, x_ref_dot, x_ref_ddot, x, v, a, h) -> u (shiftact.ftac.FTACLaw).
    """
    reference, disturbance = scenario.reference, scenario.disturbance
    out = plant.outputs()
    record(t0, out)
    u_prev = 0.0
    for k in range(steps):
        t = t0 + k * h
        xr, xr1, xr2 = reference(t)
        u = law.step(xr, xr1, xr2, out["x"], out["v"], out["a"], h)
        plant.step(u_prev if delay else u, disturbance(t), h)
        u_prev = u
        out = plant.outputs()
        record(t0 + (k + 1) * h, out)
