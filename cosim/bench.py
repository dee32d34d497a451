"""Benchmark of the stepping cost on the 25 s ``bench`` scenario (plant + FTAC).

Measured side by side in one process, repetitions interleaved so a change in
machine load hits every contender alike:

- (a) master:   our fmpy-based master with the two FMUs (cosim.master);
- (b) libcosim: OSP libcosim (libcosimpy) running the same FMUs and
                connections at the same step;
- (c) bare:     the same model code (shiftact) stepped directly in Python, no
                FMI in between: the floor for Python FMUs.

Times exclude start-up (loading, instantiation, initialization). Each is
measured as wall-clock time (what the targets are about) and as this process's
CPU time, which a busy shared machine disturbs far less. The bare loop
reproduces the master's Gauss-Seidel data flow exactly, so its trajectory is
bit-identical to (a)'s, which is checked on every run.

Usage: ``cosim bench [--reps N] [--stop-time S] [--short] [--json]``
(or ``python -m cosim.bench ...``).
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

from . import fmus, scenario as scenario_mod, system as system_mod
from .master import CoSimulation, steps_for
from .results import Recorder
from .runner import merge

SCENARIO = "bench"
CONTROLLER = "ftac"
SHORT_STOP = 0.5   # s simulated in --short mode
# Targets of issue 5 (docs/performance.md): checked, never enforced here.
TARGET_RTF = 50.0
TARGET_RATIO_BARE = 1.5


class Setup:
    """The bench scenario, system, parameters and built FMUs, resolved once."""

    def __init__(self, stop_time=None):
        self.scenario = scenario_mod.load(SCENARIO)
        self.system = system_mod.load(None, CONTROLLER)
        preset = {"controller": system_mod.CONTROLLERS[CONTROLLER][1]}
        self.params = merge(preset, self.scenario.parameters)
        self.stop = self.scenario.stop_time if stop_time is None else float(stop_time)
        self.step = self.scenario.step
        self.n = steps_for(0.0, self.stop, self.step)
        self.paths = fmus.ensure(sorted(set(self.system.components.values())))

    def simulation(self):
        return CoSimulation(self.system, self.paths, self.scenario, self.params)


# ---- (a) our master --------------------------------------------------------
def run_master(setup, instrument=False):
    """((wall, CPU) stepping seconds, trace rows, FMI-call seconds or None, parameters)."""
    sim = setup.simulation()
    fmi = [0.0] if instrument else None
    try:
        if instrument:
            _instrument(sim, fmi)
        rec = Recorder(sim.columns, None, keep=True)
        res = sim.run(setup.stop, setup.step, rec)
        if res.status != "ok":
            raise RuntimeError(f"master run {res.status}: {res.reason}")
        return ((res.stepping_time, res.stepping_cpu_time), rec.frame(),
                (fmi[0] if fmi else None), res.parameters)
    finally:
        sim.close()


def _instrument(sim, acc):
    """Wrap each instance's doStep and each port's get/set with a timer summing into acc[0]."""
    clock = time.perf_counter

    def timed(fn):
        def call(*args):
            t0 = clock()
            out = fn(*args)
            acc[0] += clock() - t0
            return out
        return call

    for fi in sim.instances.values():
        fi.do_step = timed(fi.do_step)
    for _, port, _ in sim.out_ports:
        port.get = timed(port.get)
    for _, port, _ in sim.in_ports:
        if port:
            port.set = timed(port.set)


# ---- (c) the model code, no FMI ---------------------------------------------
def run_bare(setup, parameters, timers=None):
    """(wall, CPU) stepping seconds and the plant's x trace of the Gauss-Seidel loop
    without FMI.

    Same data flow as the master: the controller samples the plant outputs and
    the sources at t_k, the plant then holds the duty over [t_k, t_k+1]. With
    ``timers`` (a dict), time spent in the plant and the controller is summed
    into timers["plant"] and timers["controller"].
    """
    scen, h, n = setup.scenario, setup.step, setup.n
    plant = ActuatorPlant(parameters["plant"])
    law = FTACLaw(parameters["controller"])
    reference, disturbance = scen.reference, scen.disturbance
    out = plant.outputs()
    xs = [out["x"]]
    clock = time.perf_counter
    t0, cpu0 = clock(), time.process_time()
    if timers is None:
        for k in range(n):
            t = k * h
            xr, xr1, xr2 = reference(t)
            u = law.compute(xr, xr1, xr2, out["x"], out["v"], out["a"])
            law.adapt(h)
            plant.step(u, disturbance(t), h)
            out = plant.outputs()
            xs.append(out["x"])
    else:
        tp = tc = 0.0
        for k in range(n):
            t = k * h
            xr, xr1, xr2 = reference(t)
            c0 = clock()
            u = law.compute(xr, xr1, xr2, out["x"], out["v"], out["a"])
            law.adapt(h)
            c1 = clock()
            plant.step(u, disturbance(t), h)
            out = plant.outputs()
            tp += clock() - c1
            tc += c1 - c0
            xs.append(out["x"])
        timers["plant"], timers["controller"] = tp, tc
    return (clock() - t0, time.process_time() - cpu0), xs


# ---- (b) libcosim --------------------------------------------------------------
def run_libcosim(setup, parameters):
    """(wall, CPU) stepping seconds (first step, which initializes, excluded), the
    number of steps timed, and the final plant.x.

    The master's sources enter as libcosim overrides, re-applied only when
    they change (the bench reference is piecewise constant). libcosim's fixed-step
    algorithm is Jacobi-type (all components step from the same values), so its
    trajectory is close to, not identical with, the Gauss-Seidel one of (a).
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    h_ns = round(setup.step * 1e9)
    ex = CosimExecution.from_step_size(h_ns)
    index, vrs = {}, {}
    for inst, fmu in setup.system.components.items():
        index[inst] = ex.add_local_slave(CosimLocalSlave(str(setup.paths[fmu]), inst))
        vrs[inst] = {v.name.decode(): v.reference for v in ex.slave_variables(index[inst])}
    for inst, values in parameters.items():
        for name, value in values.items():
            ex.real_initial_value(index[inst], vrs[inst][name], float(value))
    feeds = []   # (source signal, slave index, value reference)
    for src, dst in setup.system.connections:
        d_inst, d_var = dst.split(".", 1)
        if src in scenario_mod.SOURCE_SIGNALS:
            feeds.append((src, index[d_inst], vrs[d_inst][d_var]))
        else:
            s_inst, s_var = src.split(".", 1)
            ex.connect_real_variables(index[s_inst], vrs[s_inst][s_var], index[d_inst],
                                      vrs[d_inst][d_var])
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    ex.add_manipulator(manipulator)
    ex.add_observer(observer)

    def apply_sources(t):
        values = setup.scenario.sources(t)
        for src, slave, vr in feeds:
            manipulator.slave_real_values(slave, [vr], [values[src]])

    # Runs of steps with unchanged sources: one override and one multi-step call each.
    runs, last = [], None
    for k in range(setup.n):
        cur = tuple(setup.scenario.sources(k * setup.step).values())
        if cur != last:
            runs.append([k, 0])
            last = cur
        runs[-1][1] += 1
    apply_sources(0.0)
    if not ex.step(1):
        raise RuntimeError("libcosim: the first step failed")
    runs[0][0] += 1
    runs[0][1] -= 1
    t0, cpu0 = time.perf_counter(), time.process_time()
    for k, count in runs:
        if count:
            apply_sources(k * setup.step)
            if not ex.step(count):
                raise RuntimeError(f"libcosim: stepping failed after t = {k * setup.step} s")
    elapsed = (time.perf_counter() - t0, time.process_time() - cpu0)
    x_final = observer.last_real_values(index["plant"], [vrs["plant"]["x"]])[0]
    return elapsed, (setup.n - 1), x_final


# ---- the FMI call floor -----------------------------------------------------------
def call_floor(setup, calls=20000):
    """CPU microseconds per fmi2GetReal of one output and of all outputs of the
    controller FMU (the pythonfmu C++ -> Python round trip, our glue's get_real
    included): the floor under each of the master's 6 FMI calls per step."""
    sim = setup.simulation()
    try:
        for inst, fi in sim.instances.items():
            fi.initialize(0.0, setup.stop, sim.parameters[inst])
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
        from .errors import UsageError
        raise UsageError("libcosimpy is not installed (the test extra has it): "
                         "pip install libcosimpy, or run with --no-libcosim")
    setup = Setup(stop_time)
    sim_time, n = setup.stop, setup.n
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
        from .errors import UsageError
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


def main(argv=None):
    """``python -m cosim.bench ARGS`` is ``cosim bench ARGS`` (same errors and exit codes)."""
    from .cli import main as cli_main
    return cli_main(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
