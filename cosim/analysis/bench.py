"""Benchmark of the stepping cost on the 25 s ``bench`` scenario (plant + FTAC).

Measured side by side in one process, repetitions interleaved so a change in
machine load hits every contender alike:

- (a) master:   our fmpy-based master with the two FMUs (cosim.engine.master);
- (b) libcosim: OSP libcosim (libcosimpy) running the same FMUs and
                connections at the same step (cosim.engine.libcosim);
- (c) bare:     the same model code (shiftact) stepped directly in Python, no
                FMI in between (cosim.analysis.oracle): the floor for Python FMUs;

and over their native C twins (--fmus native; both flavours by default):

- (d) master:   the same master over the native FMUs, stepping in the native
                kernel (cosim.engine.kernel; the default with native FMUs);
- (d0) Py loop: the same master stepping in its Python loop (--loop python);
- (e) lean:     a lean ctypes loop over them, the floor for a Python master
                (cosim.analysis.native_loops);
- (f) libcosim: libcosim over them;
- (g) C loop:   fmu_sources/hosts/loop.c, compiled here, calling them directly:
                the floor for this model;
- (h) run:      ``cosim run bench --fmus native`` end to end in this process
                (prepare, step, CSV + JSON, summary), against (d)'s stepping;
- (i) parquet:  the same with ``--format parquet``;
- (j) CSV:      writing (d)'s trace as the CSV (write_rows), what (h) adds to
                (d) at most.

Times exclude start-up (loading, instantiation, initialization). Each is
measured as wall-clock time (what the targets are about) and as this process's
CPU time, which a busy shared machine disturbs far less. The bare loop
reproduces the master's Gauss-Seidel data flow exactly, so its trajectory is
bit-identical to (a)'s, and (d), (d0), (e) and (g) give (a)'s whole trace bit
for bit: both are checked on every repetition. The ``rtf_*_native`` keys of
``--json`` are CPU-time based (``rtf_master``, ``rtf_libcosim`` and
``rtf_bare`` stay wall-clock, as before; ``cpu_rtf_*`` has every contender).

Usage: ``cosim bench [--reps N] [--stop-time S] [--short] [--fmus F] [--json]``.
"""

import importlib.util
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ..engine import files, libcosim
from ..engine.recording import Recorder, write_rows
from ..errors import UsageError
from ..setup import kernel_build
from ..setup.experiment import prepare
from ..setup.registry import registry
from . import native_loops
from .oracle import closed_loop
from .runs import run_scenario

SCENARIO = "bench"
CONTROLLER = registry().default_controller()
SHORT_STOP = 0.5   # s simulated in --short mode
# Targets of issue 5 (docs/performance.md): checked, never enforced here.
TARGET_RTF = 50.0
TARGET_RATIO_BARE = 1.5
# Targets of issue 10 (CPU-time based): master over native FMUs, its ratio to
# the lean ctypes loop, and cosim run --fmus native end to end over (d)'s stepping.
TARGET_RTF_NATIVE = 150.0
TARGET_RATIO_LEAN = 1.5
TARGET_RATIO_RUN = 2.0
TARGET_RATIO_C = 2.0          # issue 22: the master (kernel) within 2x of the C loop (CPU)
TARGET_RATIO_PARQUET = 2.0    # cosim run --format parquet within 2x of (d)'s stepping
TARGET_RATIO_CSV = 1.5        # the CSV run's cost over (d) within 1.5x of writing the CSV
CSV_CHUNK = 5000              # rows per write, as the Recorder
FLAVOURS = ("python", "native", "both")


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
def run_master(setup, instrument=False, kernel=None):
    """((wall, CPU) stepping seconds, trace rows, FMI-call seconds or None, parameters).

    ``setup`` is the bench's Experiment (cosim.setup.experiment); ``kernel``
    steps in C (cosim.engine.kernel), else the Python loop does."""
    sim = setup.simulation()
    fmi = {"fmi": 0.0}
    try:
        if instrument:  # every FMU call: the raw doStep, getReal and setReal
            for comp, _, _, _, _ in sim.stages:
                if comp.guid is not None:
                    _timed(comp, ["_doStep", "_getReal", "_setReal"], fmi, "fmi")
        rec = Recorder(sim.columns, None, keep=True)
        res = sim.run(setup.stop_time, setup.step, [rec], kernel=kernel)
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
    plant = registry().one("plant").core(parameters["plant"])
    law = registry().preset_model(CONTROLLER).core(parameters["controller"])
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


def _same(name, trace, reference):
    if not np.array_equal(trace, reference):
        raise RuntimeError(f"{name} and the master over the Python FMUs disagree: a native "
                           "FMU or a loop changed a result")


def run_end_to_end(stop_time, out_dir, trace_format="csv"):
    """(wall, CPU) seconds of ``cosim run bench --fmus native [--format F]`` in
    this process: prepare, instantiate, step, trace + JSON, summary
    (interpreter start excluded)."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    result, _, _, _ = run_scenario(SCENARIO, CONTROLLER, stop_time=stop_time, out_dir=out_dir,
                                   flavour="native", keep=False, trace_format=trace_format)
    if result.status != "ok":
        raise RuntimeError(f"cosim run --fmus native {result.status}: {result.reason}")
    return time.perf_counter() - t0, time.process_time() - cpu0


class _Native:
    """The native contenders (d)-(h) of one benchmark, set up once (the C loop
    compiled into ``scratch``)."""

    def __init__(self, stop_time, with_libcosim, scratch):
        self.setup = prepare(SCENARIO, CONTROLLER, stop_time=stop_time, flavour="native")
        self.with_libcosim, self.scratch = with_libcosim, scratch
        self.kernel = kernel_build.kernel()
        self.loop = native_loops.build_loop(scratch)
        self.loop_argv, self.loop_columns = native_loops.loop_arguments(self.setup)

    def repetition(self, times, say, r, reps, reference):
        """Run (d)-(h) once, appending to ``times``; ``reference``: (a)'s trace
        array, which (d)'s must equal, or None."""
        setup, n = self.setup, self.setup.steps
        say(f"repetition {r + 1}/{reps}: master, native FMUs, stepping kernel")
        t_d, frame, _, params = run_master(setup, kernel=self.kernel)
        times["master_native"].append(t_d)
        ours = frame.to_numpy()
        if reference is not None:
            _same("the master over the native FMUs", ours, reference)
        say(f"repetition {r + 1}/{reps}: master, native FMUs, Python loop")
        t_p, py_frame, _, _ = run_master(setup)
        times["master_python_native"].append(t_p)
        _same("the Python loop over the native FMUs", py_frame.to_numpy(), ours)
        say(f"repetition {r + 1}/{reps}: lean ctypes loop")
        t_e, lean = native_loops.run_lean(setup)
        times["lean_native"].append(t_e)
        _same("the lean ctypes loop", lean, ours)
        say(f"repetition {r + 1}/{reps}: C loop")
        t_g, rows = native_loops.run_loop(self.loop, self.loop_argv)
        times["c_native"].append(t_g)
        _same("the C loop", rows[:, [self.loop_columns.index(c) for c in frame.columns]], ours)
        if self.with_libcosim:
            say(f"repetition {r + 1}/{reps}: libcosim, native FMUs")
            t_f, n_f, _ = run_libcosim(setup, params)
            times["libcosim_native"].append(tuple(t * n / n_f for t in t_f))
        say(f"repetition {r + 1}/{reps}: cosim run --fmus native")
        times["run_native"].append(run_end_to_end(setup.stop_time, self.scratch / f"run{r}"))
        say(f"repetition {r + 1}/{reps}: cosim run --fmus native --format parquet")
        times["run_parquet_native"].append(
            run_end_to_end(setup.stop_time, self.scratch / f"parquet{r}", "parquet"))
        times["csv_write"].append(_csv_write(frame.to_numpy(), self.scratch / "write.csv"))

    def breakdown(self, stats):
        """CPU us per step of the Python loop (d0): the master's own Python and
        the FMI calls (ctypes and the FMUs' work), shares of one instrumented
        run; and of the kernel (d): what it adds to the C loop (g)."""
        (t_instr, _), _, t_fmi, _ = run_master(self.setup, instrument=True)
        total = stats["master_python_native"]["cpu_us_per_step"]
        calls = t_fmi / t_instr * total
        floor = stats["c_native"]["cpu_us_per_step"]
        kernel = stats["master_native"]["cpu_us_per_step"]
        return ({"master (loop, sources, recording)": total - calls,
                 "FMI calls through ctypes": calls - floor,
                 "the FMUs' own work (C loop (g))": floor,
                 "total (CPU, median of (d0))": total},
                {"kernel (chunks, source tables, recording)": kernel - floor,
                 "the FMUs' own work (C loop (g))": floor,
                 "total (CPU, median of (d))": kernel})


def _csv_write(rows, path):
    """(wall, CPU) seconds of writing ``rows`` as the CSV trace (write_rows in
    chunks of the Recorder's size): the cost a CSV run adds to its stepping."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    with files.scratch_open(path, "w") as fh:
        for i in range(0, len(rows), CSV_CHUNK):
            write_rows(fh, rows[i:i + CSV_CHUNK])
    return time.perf_counter() - t0, time.process_time() - cpu0


def benchmark(reps=5, stop_time=None, with_libcosim=True, progress=None, fmus="both"):
    """Run the contenders of ``fmus`` (python: (a)-(c), native: (d)-(h), both)
    interleaved ``reps`` times; returns the report dict."""
    say = progress or (lambda msg: None)
    if fmus not in FLAVOURS:
        raise UsageError(f"--fmus must be one of {', '.join(FLAVOURS)}, got {fmus!r}")
    if with_libcosim and importlib.util.find_spec("libcosimpy") is None:
        raise UsageError("libcosimpy is not installed (the test extra has it): "
                         "pip install libcosimpy, or run with --no-libcosim")
    python, native = fmus in ("python", "both"), fmus in ("native", "both")
    with tempfile.TemporaryDirectory(prefix="bench_", dir=files.scratch()) as scratch:
        setup = prepare(SCENARIO, CONTROLLER, stop_time=stop_time) if python else None
        nat = _Native(stop_time, with_libcosim, Path(scratch)) if native else None
        sim_time, n = (setup or nat.setup).stop_time, (setup or nat.setup).steps
        times = {k: [] for k in ("master", "libcosim", "bare", "master_native",
                                 "master_python_native", "lean_native", "libcosim_native",
                                 "c_native", "run_native", "run_parquet_native", "csv_write")}
        x_lib = frame = None
        for r in range(reps):
            if python:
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
                    times["libcosim"].append(tuple(t * n / n_b for t in t_b))  # per n steps
            if native:
                nat.repetition(times, say, r, reps, frame.to_numpy() if python else None)
        say("breakdown")
        stats = {k: _stats(v, sim_time, n) for k, v in times.items() if v}
        report = {
            "scenario": SCENARIO, "controller": CONTROLLER, "simulated_s": sim_time, "steps": n,
            "step_s": (setup or nat.setup).step, "reps": reps, "fmus": fmus,
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
        }
        report.update({f"rtf_{k}": s["rtf"] for k, s in stats.items()})
        report.update({f"cpu_rtf_{k}": s["cpu_rtf"] for k, s in stats.items()})
        report["contenders"] = stats
        report["targets"] = {}
        if python:
            report.update(_python_figures(setup, params, stats, frame, x_lib))
        if native:
            report.update(_native_figures(nat, stats))
        if python and native:
            report["targets"]["native traces == Python trace (bit-identical)"] = True
    return report


def _python_figures(setup, params, stats, frame, x_lib):
    """Ratios, breakdown, call floor and targets of (a)-(c)."""
    (t_instr, _), _, t_fmi, _ = run_master(setup, instrument=True)
    parts = {}
    (t_bare_timed, _), _ = run_bare(setup, params, timers=parts)
    out = {"rtf_libcosim": stats["libcosim"]["rtf"] if "libcosim" in stats else None,
           "us_per_step_master": stats["master"]["us_per_step"]}
    a, c = stats["master"]["us_per_step"], stats["bare"]["us_per_step"]
    out["ratio_master_over_bare"] = a / c
    # best of the repetitions: the least load-disturbed figure on a shared machine
    out["ratio_master_over_bare_best"] = (stats["master"]["us_per_step_min"]
                                          / stats["bare"]["us_per_step_min"])
    out["ratio_master_over_bare_cpu"] = (stats["master"]["cpu_us_per_step"]
                                         / stats["bare"]["cpu_us_per_step"])
    out["ratio_libcosim_over_master"] = (stats["libcosim"]["us_per_step"] / a
                                         if "libcosim" in stats else None)
    # Shares of wall time in one timed run each (preemption on a busy machine
    # falls on every part in proportion), scaled to the median CPU time per step.
    a_cpu, c_cpu = stats["master"]["cpu_us_per_step"], stats["bare"]["cpu_us_per_step"]
    fmi_calls = t_fmi / t_instr * a_cpu
    plant = parts["plant"] / t_bare_timed * c_cpu
    ctrl = parts["controller"] / t_bare_timed * c_cpu
    out["breakdown_us_per_step"] = {
        "master (loop, sources, recording)": a_cpu - fmi_calls,
        "FMI layer (ctypes, pythonfmu, glue)": fmi_calls - plant - ctrl,
        "plant model": plant, "controller model": ctrl,
        "total (CPU, median of (a))": a_cpu,
    }
    out["fmi2GetReal_us"] = call_floor(setup)
    out["libcosim_final_x_minus_master"] = (x_lib - float(frame["plant.x"].iloc[-1])
                                            if x_lib is not None else None)
    out["targets"] = {
        "rtf_master >= 50": stats["master"]["rtf"] >= TARGET_RTF,
        "master/bare <= 1.5": a / c <= TARGET_RATIO_BARE,
        "master faster than libcosim": (out["ratio_libcosim_over_master"] > 1.0
                                        if "libcosim" in stats else None),
        "master trace == bare trace (bit-identical)": True,
    }
    return out


def _native_figures(nat, stats):
    """CPU-based RTFs, ratios, breakdown and targets of (d)-(i)."""
    cpu = {k: stats[k]["cpu_us_per_step"] for k in stats if k.endswith("_native")}
    out = {f"rtf_{k}": stats[k]["cpu_rtf"] for k in cpu}   # x real time, CPU-time based
    out["ratio_master_native_over_lean_cpu"] = cpu["master_native"] / cpu["lean_native"]
    out["ratio_master_native_over_c_cpu"] = cpu["master_native"] / cpu["c_native"]
    out["ratio_python_loop_over_kernel_cpu"] = cpu["master_python_native"] / cpu["master_native"]
    for run in ("run_native", "run_parquet_native"):
        out[f"ratio_{run}_over_master_native"] = (stats[run]["us_per_step"]
                                                  / stats["master_native"]["us_per_step"])
        out[f"ratio_{run}_over_master_native_cpu"] = cpu[run] / cpu["master_native"]
    # what a CSV run adds to its stepping, against writing the same rows with write_rows
    write = stats["csv_write"]["cpu_us_per_step"]
    out["csv_write_us_per_step_cpu"] = write
    out["ratio_csv_run_overhead_over_csv_write_cpu"] = (cpu["run_native"]
                                                        - cpu["master_native"]) / write
    out["breakdown_native_us_per_step"], out["breakdown_kernel_us_per_step"] = \
        nat.breakdown(stats)
    targets = {
        "rtf_master_native >= 150 (CPU)": out["rtf_master_native"] >= TARGET_RTF_NATIVE,
        "rtf_master_native >= 0.5 x rtf_c_native (CPU)":
            out["ratio_master_native_over_c_cpu"] <= TARGET_RATIO_C,
        "run --format parquet <= 2 x (d) (CPU)":
            out["ratio_run_parquet_native_over_master_native_cpu"] <= TARGET_RATIO_PARQUET,
        "CSV run - (d) <= 1.5 x writing the CSV (CPU)":
            out["ratio_csv_run_overhead_over_csv_write_cpu"] <= TARGET_RATIO_CSV,
        "master native == lean == C loop (bit-identical)": True,
        "kernel == Python loop (bit-identical)": True,
    }
    out["targets"] = targets
    return out


_LABELS = {"master": "(a) master, Python FMUs", "libcosim": "(b) libcosim, Python FMUs",
           "bare": "(c) model code, no FMI", "master_native": "(d) master, native, kernel",
           "master_python_native": "(d0) master, native, Py loop",
           "lean_native": "(e) lean ctypes loop, native", "libcosim_native":
           "(f) libcosim, native FMUs", "c_native": "(g) C loop, native FMUs",
           "run_native": "(h) cosim run --fmus native",
           "run_parquet_native": "(i) run --format parquet",
           "csv_write": "(j) writing (d)'s CSV"}


def format_report(r):
    lines = [f"{r['scenario']} scenario, {r['simulated_s']:g} s simulated = {r['steps']} steps of "
             f"{r['step_s'] * 1e3:g} ms; {r['reps']} repetitions (median [min-max]); "
             f"{r['machine']['cpus']} CPUs, load {r['machine']['load_average'][0]:.2f}",
             f"{'':30} {'RTF':>8} {'us/step':>9} {'range us/step':>16} {'CPU us/step':>12} "
             f"{'CPU RTF':>8}"]
    for key, label in _LABELS.items():
        s = r["contenders"].get(key)
        if s:
            lines.append(f"{label:30} {s['rtf']:8.1f} {s['us_per_step']:9.2f} "
                         f"{s['us_per_step_min']:7.2f}-{s['us_per_step_max']:<8.2f} "
                         f"{s['cpu_us_per_step']:12.2f} {s['cpu_rtf']:8.1f}")
    if "ratio_master_over_bare" in r:
        lines += _format_python(r)
    if "ratio_master_native_over_lean_cpu" in r:
        lines.append(f"(d)/(g) = {r['ratio_master_native_over_c_cpu']:.2f} CPU, "
                     f"(d0)/(d) = {r['ratio_python_loop_over_kernel_cpu']:.1f} CPU, "
                     f"(d)/(e) = {r['ratio_master_native_over_lean_cpu']:.2f} CPU, "
                     f"(i)/(d) = {r['ratio_run_parquet_native_over_master_native_cpu']:.2f} CPU, "
                     f"(h)/(d) = {r['ratio_run_native_over_master_native_cpu']:.2f} CPU, "
                     f"((h)-(d))/(j) = {r['ratio_csv_run_overhead_over_csv_write_cpu']:.2f} CPU")
        lines.append("where (d0) and (d) spend their time, CPU us per step (share of the FMI "
                     "calls from one timed run of (d0)):")
        for key in ("breakdown_native_us_per_step", "breakdown_kernel_us_per_step"):
            for part, us in r[key].items():
                lines.append(f"  {part:42} {us:7.2f}")
    lines.append("targets: " + "; ".join(f"{k}: {'met' if v else 'NOT met'}"
                                          for k, v in r["targets"].items() if v is not None))
    return "\n".join(lines)


def _format_python(r):
    lines = [f"(a)/(c) = {r['ratio_master_over_bare']:.2f} "
             f"(best of {r['reps']}: {r['ratio_master_over_bare_best']:.2f}, "
             f"CPU: {r['ratio_master_over_bare_cpu']:.2f})"
             + (f"   (b)/(a) = {r['ratio_libcosim_over_master']:.2f}"
                if r["ratio_libcosim_over_master"] is not None else "")]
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
    return lines
