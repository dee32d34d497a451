"""Benchmark of the stepping cost on the 25 s ``bench`` scenario (plant + FTAC).

Measured side by side in one process, repetitions interleaved so a change in
machine load hits every contender alike:

- (a) master:   our fmpy-based master with the two FMUs (cosim.engine.master);
- (b) libcosim: OSP libcosim (libcosimpy) running the same FMUs and
                connections at the same step (cosim.engine.libcosim);
- (c) bare:     the same model code (shiftact) stepped directly in Python, no
                FMI in between (cosim.analysis.oracle): the floor for Python FMUs.

Times exclude start-up (loading, instantiation, initialization). Each is
measured as wall-clock time (what the targets are about) and as this process's
CPU time, which a busy shared machine disturbs far less. The bare loop
reproduces the master's Gauss-Seidel data flow exactly, so its trajectory is
bit-identical to (a)'s, which is checked on every run.

Usage: ``cosim bench [--reps N] [--stop-time S] [--short] [--json]``.
"""

import importlib.util
import json
import os
import platform
import statistics
import sys
import time

from shiftact.ftac import FTACLaw
from shiftact.plant import ActuatorPlant

from ..engine import libcosim
from ..engine.recording import Recorder
from ..errors import UsageError
from ..setup.experiment import prepare
from .oracle import closed_loop

SCENARIO = "bench"
CONTROLLER = "ftac"
SHORT_STOP = 0.5   # s simulated in --short mode
# Targets of issue 5 (docs/performance.md): checked, never enforced here.
TARGET_RTF = 50.0
TARGET_RATIO_BARE = 1.5


def _timed(obj, names, acc, key):
    """Wrap the methods ``names`` of ``obj`` with a timer summing into acc[key]."""
    clock = time.perf_counter
    for name in names:
        fn = getattr(obj, name)

        def call(*args, fn=fn):
            t0 = clock()
            out = fn(*args)
            acc[key] += clock() - t0
            return out
        setattr(obj, name, call)


# ---- (a) our master --------------------------------------------------------
def run_master(setup, instrument=False):
    """((wall, CPU) stepping seconds, trace rows, FMI-call seconds or None, parameters).

    ``setup`` is the bench's Experiment (cosim.setup.experiment)."""
    sim = setup.simulation()
    fmi = {"fmi": 0.0}
    try:
        if instrument:  # every FMU call: the raw doStep, getReal and setReal
            for comp, _, _, _, _ in sim.stages:
                if comp.guid is not None:
                    _timed(comp, ["_doStep", "_getReal", "_setReal"], fmi, "fmi")
        rec = Recorder(sim.columns, None, keep=True)
        res = sim.run(setup.stop_time, setup.step, [rec])
        if res.status != "ok":
            raise RuntimeError(f"master run {res.status}: {res.reason}")
        return ((res.stepping_time, res.stepping_cpu_time), rec.frame(),
                (fmi["fmi"] if instrument else None), res.parameters)
    finally:
        sim.close()


# ---- (c) the model code, no FMI ---------------------------------------------
def run_bare(setup, parameters, timers=None):
    """(wall, CPU) stepping seconds and the plant's x trace of the plain closed
    loop (cosim.analysis.oracle), the master's Gauss-Seidel data flow without FMI.

    With ``timers`` (a dict), time spent in the plant and the controller is
    summed into timers["plant"] and timers["controller"].
    """
    plant = ActuatorPlant(parameters["plant"])
    law = FTACLaw(parameters["controller"])
    if timers is not None:
        timers.update(plant=0.0, controller=0.0)
        _timed(plant, ["step", "outputs"], timers, "plant")
        _timed(law, ["compute", "adapt"], timers, "controller")
    xs = []
    record = xs.append
    clock = time.perf_counter
    t0, cpu0 = clock(), time.process_time()
    closed_loop(setup.scenario, plant, law, setup.steps, setup.step,
                lambda t, out: record(out["x"]))
    return (clock() - t0, time.process_time() - cpu0), xs


# ---- (b) libcosim --------------------------------------------------------------
def run_libcosim(setup, parameters):
    """(wall, CPU) stepping seconds (first step, which initializes, excluded), the
    number of steps timed, and the final plant.x.

    The sources enter as libcosim overrides, re-applied only when they change
    (the bench reference is piecewise constant). libcosim's fixed-step
    algorithm is Jacobi-type (all components step from the same values), so its
    trajectory is close to, not identical with, the Gauss-Seidel one of (a).
    """
    run = libcosim.Execution(setup.fmu_files(), setup.scenario.components(),
                             setup.system.connections, parameters, setup.step)
    try:
        h, n = setup.step, setup.steps
        # Runs of steps with unchanged sources: one override and one multi-step call each.
        runs, last = [], None
        for k in range(n):
            cur = run.source_values(k * h)
            if cur != last:
                runs.append([k, 0])
                last = cur
            runs[-1][1] += 1
        run.apply_sources(0.0)
        run.step(1, 0.0)
        runs[0][0] += 1
        runs[0][1] -= 1
        t0, cpu0 = time.perf_counter(), time.process_time()
        for k, count in runs:
            if count:
                run.apply_sources(k * h)
                run.step(count, k * h)
        elapsed = (time.perf_counter() - t0, time.process_time() - cpu0)
        return elapsed, (n - 1), run.outputs("plant", ["x"])[0]
    finally:
        run.close()


# ---- the FMI call floor -----------------------------------------------------------
def call_floor(setup, calls=20000):
    """CPU microseconds per fmi2GetReal of one output and of all outputs of the
    controller FMU (the pythonfmu C++ -> Python round trip, our glue's get_real
    included): the floor under each of the master's 6 FMI calls per step."""
    sim = setup.simulation()
    try:
        sim.initialize(0.0, setup.stop_time)
        fi = sim.instances["controller"]
        out = {}
        for label, names in (("get_1", fi.names("output")[:1]), ("get_all", fi.names("output"))):
            port = fi.port(names)
            get = port.get
            t0 = time.process_time()
            for _ in range(calls):
                get()
            out[label] = (time.process_time() - t0) / calls * 1e6
        out["get_all_n"] = len(fi.names("output"))
        return out
    finally:
        sim.close()


# ---- the benchmark ------------------------------------------------------------------
def _stats(runs, sim_time, steps):
    """runs: [(wall, CPU) seconds] of one contender, all scaled to ``steps`` steps."""
    wall = [w for w, _ in runs]
    cpu = [c for _, c in runs]
    med = statistics.median(wall)
    return {"rtf": sim_time / med, "us_per_step": med / steps * 1e6,
            "us_per_step_min": min(wall) / steps * 1e6,
            "us_per_step_max": max(wall) / steps * 1e6,
            "cpu_rtf": sim_time / statistics.median(cpu),
            "cpu_us_per_step": statistics.median(cpu) / steps * 1e6,
            "wall_s": wall, "cpu_s": cpu}


def benchmark(reps=5, stop_time=None, with_libcosim=True, progress=None):
    """Run (a), (b), (c) interleaved ``reps`` times; returns the report dict."""
    say = progress or (lambda msg: None)
    if with_libcosim and importlib.util.find_spec("libcosimpy") is None:
        raise UsageError("libcosimpy is not installed (the test extra has it): "
                         "pip install libcosimpy, or run with --no-libcosim")
    setup = prepare(SCENARIO, CONTROLLER, stop_time=stop_time)
    sim_time, n = setup.stop_time, setup.steps
    times = {"master": [], "libcosim": [], "bare": []}
    x_lib = None
    for r in range(reps):
        say(f"repetition {r + 1}/{reps}: master")
        t_a, frame, _, params = run_master(setup)
        times["master"].append(t_a)
        say(f"repetition {r + 1}/{reps}: bare model loop")
        t_c, xs = run_bare(setup, params)
        times["bare"].append(t_c)
        if list(frame["plant.x"]) != xs:
            raise RuntimeError("the bare model loop and the master disagree on plant.x: "
                               "the FMI path changed a result")
        if with_libcosim:
            say(f"repetition {r + 1}/{reps}: libcosim")
            t_b, n_b, x_lib = run_libcosim(setup, params)
            times["libcosim"].append(tuple(t * n / n_b for t in t_b))  # per n steps, as (a), (c)
    say("breakdown")
    (t_instr, _), _, t_fmi, _ = run_master(setup, instrument=True)
    parts = {}
    (t_bare_timed, _), _ = run_bare(setup, params, timers=parts)
    floor = call_floor(setup)
    report = {
        "scenario": SCENARIO, "controller": CONTROLLER, "simulated_s": sim_time, "steps": n,
        "step_s": setup.step, "reps": reps,
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
    }
    stats = {k: _stats(v, sim_time, n) for k, v in times.items() if v}
    report.update({f"rtf_{k}": s["rtf"] for k, s in stats.items()})
    report["rtf_libcosim"] = stats["libcosim"]["rtf"] if "libcosim" in stats else None
    report["us_per_step_master"] = stats["master"]["us_per_step"]
    report.update({f"cpu_rtf_{k}": s["cpu_rtf"] for k, s in stats.items()})
    report["contenders"] = stats
    a, c = stats["master"]["us_per_step"], stats["bare"]["us_per_step"]
    report["ratio_master_over_bare"] = a / c
    # best of the repetitions: the least load-disturbed figure on a shared machine
    report["ratio_master_over_bare_best"] = (stats["master"]["us_per_step_min"]
                                             / stats["bare"]["us_per_step_min"])
    report["ratio_master_over_bare_cpu"] = (stats["master"]["cpu_us_per_step"]
                                            / stats["bare"]["cpu_us_per_step"])
    report["ratio_libcosim_over_master"] = (stats["libcosim"]["us_per_step"] / a
                                            if "libcosim" in stats else None)
    # Shares of wall time in one timed run each (preemption on a busy machine
    # falls on every part in proportion), scaled to the median CPU time per step.
    a_cpu, c_cpu = stats["master"]["cpu_us_per_step"], stats["bare"]["cpu_us_per_step"]
    fmi_calls = t_fmi / t_instr * a_cpu
    plant = parts["plant"] / t_bare_timed * c_cpu
    ctrl = parts["controller"] / t_bare_timed * c_cpu
    report["breakdown_us_per_step"] = {
        "master (loop, sources, recording)": a_cpu - fmi_calls,
        "FMI layer (ctypes, pythonfmu, glue)": fmi_calls - plant - ctrl,
        "plant model": plant, "controller model": ctrl,
        "total (CPU, median of (a))": a_cpu,
    }
    report["fmi2GetReal_us"] = floor
    report["libcosim_final_x_minus_master"] = (x_lib - float(frame["plant.x"].iloc[-1])
                                               if x_lib is not None else None)
    report["targets"] = {
        "rtf_master >= 50": stats["master"]["rtf"] >= TARGET_RTF,
        "master/bare <= 1.5": a / c <= TARGET_RATIO_BARE,
        "master faster than libcosim": (report["ratio_libcosim_over_master"] > 1.0
                                        if "libcosim" in stats else None),
        "master trace == bare trace (bit-identical)": True,
    }
    return report


def format_report(r):
    lines = [f"{r['scenario']} scenario, {r['simulated_s']:g} s simulated = {r['steps']} steps of "
             f"{r['step_s'] * 1e3:g} ms; {r['reps']} repetitions (median [min-max]); "
             f"{r['machine']['cpus']} CPUs, load {r['machine']['load_average'][0]:.2f}",
             f"{'':24} {'RTF':>8} {'us/step':>9} {'range us/step':>16} {'CPU us/step':>12}"]
    names = {"master": "(a) master (fmpy, FMUs)", "libcosim": "(b) libcosim (FMUs)",
             "bare": "(c) model code, no FMI"}
    for key, label in names.items():
        s = r["contenders"].get(key)
        if s:
            lines.append(f"{label:24} {s['rtf']:8.1f} {s['us_per_step']:9.1f} "
                         f"{s['us_per_step_min']:7.1f}-{s['us_per_step_max']:<8.1f} "
                         f"{s['cpu_us_per_step']:12.1f}")
    lines.append(f"(a)/(c) = {r['ratio_master_over_bare']:.2f} "
                 f"(best of {r['reps']}: {r['ratio_master_over_bare_best']:.2f}, "
                 f"CPU: {r['ratio_master_over_bare_cpu']:.2f})"
                 + (f"   (b)/(a) = {r['ratio_libcosim_over_master']:.2f}"
                    if r["ratio_libcosim_over_master"] is not None else ""))
    lines.append("where (a) spends its time, CPU us per step (shares from one timed run of "
                 "(a) and of (c)):")
    for part, us in r["breakdown_us_per_step"].items():
        lines.append(f"  {part:38} {us:7.1f}")
    f = r["fmi2GetReal_us"]
    lines.append(f"fmi2GetReal round trip (controller FMU, CPU): {f['get_1']:.1f} us for 1 value, "
                 f"{f['get_all']:.1f} us for {f['get_all_n']}")
    if r["libcosim_final_x_minus_master"] is not None:
        lines.append(f"libcosim final plant.x - master final plant.x: "
                     f"{r['libcosim_final_x_minus_master']:.3e} m (Jacobi vs Gauss-Seidel)")
    lines.append("targets: " + "; ".join(f"{k}: {'met' if v else 'NOT met'}"
                                          for k, v in r["targets"].items() if v is not None))
    return "\n".join(lines)


def add_arguments(p):
    p.add_argument("--reps", type=int, default=5, help="repetitions (default: 5)")
    p.add_argument("--stop-time", type=float, default=None,
                   help="simulated seconds (default: the scenario's 25 s)")
    p.add_argument("--short", action="store_true",
                   help=f"CI mode: {SHORT_STOP:g} s simulated, 1 repetition")
    p.add_argument("--no-libcosim", action="store_true", help="skip (b)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args):
    if args.reps < 1:
        raise UsageError(f"--reps must be at least 1, got {args.reps}")
    reps, stop = (1, SHORT_STOP) if args.short else (args.reps, args.stop_time)
    tty = sys.stderr.isatty()
    report = benchmark(reps, stop, with_libcosim=not args.no_libcosim,
                       progress=(lambda m: print(f"\r  {m:50}", end="", file=sys.stderr,
                                                 flush=True)) if tty else None)
    if tty:
        print("\r" + " " * 54 + "\r", end="", file=sys.stderr, flush=True)
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0
