"""The two floors under the master over native FMUs in ``cosim bench``: a lean
ctypes loop and a C loop (fmu_sources/hosts/loop.c), both Gauss-Seidel in the
master's order over the same native FMUs, and both checked to give the
master's trace bit for bit.

- lean: the least Python per step that still calls each FMU's fmi2SetReal,
  fmi2DoStep and fmi2GetReal through ctypes: the wiring is resolved before the
  loop into fixed buffers, the sources are evaluated as the master does, and
  fmi2GetReal writes the outputs straight into a preallocated trace.
- C: loop.c compiled at bench time (the system cc, else zig cc of the ziglang
  package), the scenario's signals coming from the native ReferenceSource FMU
  (stepped last, as the master's sources). It times its own stepping loop.
"""

import ctypes
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import CosimError
from ..setup import compilers, loop_args
from ..setup.paths import HOSTS

LOOP_SOURCE = HOSTS / "loop.c"


# ---- the lean ctypes loop -------------------------------------------------------
def run_lean(setup):
    """((wall, CPU) stepping seconds, trace array) of ``setup`` (an Experiment
    over native FMUs, a controller and a plant fed by the two sources, as the
    bench), columns as the master's."""
    sim = setup.simulation()
    try:
        sim.initialize(0.0, setup.stop_time)
        return _lean(sim, setup.steps, setup.step)
    finally:
        sim.close()


def _lean(sim, n, h):
    D = ctypes.c_double
    (c, c_in, c_idx, c_out, c_base), (p, p_in, p_idx, p_out, p_base), \
        (ref, _, _, _, r_base), (dist, _, _, _, d_base) = sim.stages
    width = len(sim.columns) + 1                     # the time first
    trace = (D * ((n + 1) * width))()
    cin, pin = (D * len(c_idx))(), (D * len(p_idx))()
    # The bench's wiring, which the loop below is written for: the controller reads
    # the reference (slots 0-2) and the plant's x, v, a; the plant reads u and F.
    if (r_base, d_base) != (0, 3) or c_idx != [0, 1, 2, p_base, p_base + 1, p_base + 2] or \
            p_idx != [c_base, d_base]:
        raise CosimError("the lean loop is written for the bench's wiring")
    cset, cstep, cget = c._setReal, c._doStep, c._getReal
    pset, pstep, pget = p._setReal, p._doStep, p._getReal
    cc, pc = c._component, p._component
    cvr, cn, covr, con = c_in.vrs, c_in._n, c_out.vrs, c_out._n
    pvr, pn, povr, pon = p_in.vrs, p_in._n, p_out.vrs, p_out._n
    signal, force = ref.signal, dist.signal
    byref = ctypes.byref
    size = ctypes.sizeof(D)
    c_at, p_at = (c_base + 1) * size, (p_base + 1) * size    # byte offsets in a row
    trace[1:5] = list(signal(0.0)) + list(force(0.0))
    cget(cc, covr, con, byref(trace, c_at))
    pget(pc, povr, pon, byref(trace, p_at))
    T, H = D(), D(h)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(n):
        row, nxt = k * width, (k + 1) * width
        T.value = k * h
        cin[:] = trace[row + 1:row + 4] + trace[row + 1 + p_base:row + 4 + p_base]
        if cset(cc, cvr, cn, cin) > 1 or cstep(cc, T, H, 1) > 1 or \
                cget(cc, covr, con, byref(trace, nxt * size + c_at)) > 1:
            raise CosimError(f"lean loop: the controller failed at step {k}")
        pin[0], pin[1] = trace[nxt + 1 + c_base], trace[row + 4]
        if pset(pc, pvr, pn, pin) > 1 or pstep(pc, T, H, 1) > 1 or \
                pget(pc, povr, pon, byref(trace, nxt * size + p_at)) > 1:
            raise CosimError(f"lean loop: the plant failed at step {k}")
        t = k * h + h                    # where the master's sources step to
        trace[nxt] = (k + 1) * h
        trace[nxt + 1:nxt + 5] = signal(t) + force(t)
    elapsed = (time.perf_counter() - wall0, time.process_time() - cpu0)
    return elapsed, np.frombuffer(trace, dtype=float).reshape(n + 1, width).copy()


# ---- the C loop -----------------------------------------------------------------
def build_loop(folder):
    """Compile loop.c into ``folder``; returns the executable."""
    cc = compilers.find()   # this machine's (cosim.setup.compilers)
    if cc is None:
        raise CosimError("no C compiler for the C loop (install cc, or pip install ziglang)")
    exe = Path(folder) / "loop"
    libs = [] if sys.platform == "win32" else ["-ldl"]
    proc = subprocess.run(cc + ["-std=c11", "-O2", "-o", str(exe), str(LOOP_SOURCE)] + libs,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"compiling {LOOP_SOURCE.name} failed: {proc.stderr.strip()}")
    return exe


def loop_arguments(setup):
    """(argv after the executable, trace columns) of loop.c for ``setup``
    (cosim.setup.loop_args: the master's order, then a native ReferenceSource
    carrying the scenario's signals; every parameter value; every output
    printed), timed (-t), Gauss-Seidel (-g)."""
    args = loop_args.arguments(setup)
    return (["-g", "-t", repr(setup.stop_time), repr(setup.step)] + args.fmus + ["--"]
            + args.specs, ["time"] + args.columns)


def run_loop(exe, argv):
    """((wall, CPU) stepping seconds as loop.c measured them, its trace array)."""
    proc = subprocess.run([str(exe)] + argv, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"the C loop failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    line = next(x for x in proc.stderr.splitlines() if x.startswith("stepping: "))
    cpu, wall = (float(v) for v in line.split()[1:])
    rows = np.loadtxt(proc.stdout.splitlines(), delimiter=",", ndmin=2)
    return (wall, cpu), rows
