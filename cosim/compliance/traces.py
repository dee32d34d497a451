"""Second-importer probe: the FMU's DefaultExperiment run by fmpy's
simulate_fmu and by the plain C host (fmu_sources/hosts/host.c, a separate
process without Python) give the same Real outputs at every communication
point."""

import numpy as np

from . import FAIL, NA, PASS, probe
from .loading import binary, host_trace

MAX_STEPS = 5000     # a long default experiment is compared over its first 5000 steps
RTOL = 1e-12


@probe("trace-fmpy-vs-c-host", "FMI 2.0 §4.2 (same calls, same results, any importer)")
def fmpy_vs_c_host(ctx):
    """fmpy and the C host agree on every Real output over the DefaultExperiment."""
    from fmpy import simulate_fmu
    f = ctx.fmu
    if not f.outputs:
        return NA, "no Real outputs"
    if not binary(f).is_file():
        return NA, "no binary for this platform"
    if f.start != 0.0:
        return NA, "the C host starts at t = 0"
    steps = min(MAX_STEPS, max(1, round((f.stop - f.start) / f.step)))
    ran = host_trace(ctx, steps)
    if ran is None:
        return NA, "no C compiler (gcc, cc or the ziglang package)"
    code, out, err = ran
    if code != 0:
        return FAIL, f"the C host failed (exit {code}): {(err.strip().splitlines() or [''])[-1]}"
    host = np.loadtxt(out.strip().splitlines(), delimiter=",", ndmin=2)
    names = [v.name for v in f.outputs]
    res = simulate_fmu(f.unzipdir, start_time=f.start, stop_time=f.start + steps * f.step,
                       step_size=f.step, output_interval=f.step, output=names,
                       fmi_type="CoSimulation")
    ours = np.column_stack([res["time"]] + [res[n].astype(float) for n in names])
    if ours.shape != host.shape:
        return FAIL, f"fmpy gives {ours.shape[0]} rows, the C host {host.shape[0]}"
    scale = np.maximum(np.max(np.abs(ours), axis=0), 1e-300)
    worst = np.max(np.abs(ours - host), axis=0) / scale
    bad = [f"{c} (relative {worst[j]:.2g})" for j, c in enumerate(["time"] + names)
           if worst[j] > RTOL or not np.all(np.isfinite(host[:, j]) == np.isfinite(ours[:, j]))]
    if bad:
        return FAIL, "differ: " + ", ".join(bad)
    return PASS, f"{steps} steps, {len(names)} outputs within {RTOL:g}"
