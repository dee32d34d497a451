"""Studies: many independent co-simulations of one scenario (Monte Carlo
samples or sweep points, times one or more controllers) run on Dask.

- Each run is one task (``run_sample``) with fresh FMU instances. It never
  raises for a model failure: the row carries status and reason.
- The FMUs travel to every worker once, inside a worker plugin, and are
  extracted there once per worker process (also on workers that join or are
  restarted later), so ``--scheduler`` on another machine works unchanged.
- Each finished run is written at once to its own small file under
  ``DIR/runs``; a rerun of the same study skips what is there.
- A worker that dies takes its running task with it; the scheduler reruns it
  on another worker (up to distributed's ``allowed-failures``). ``retries``
  covers tasks that raise (e.g. an FMU file missing on a worker).
"""

import json
import logging
import os
import sys
import uuid
from contextlib import contextmanager
from pathlib import Path

import pandas as pd

from ..engine import files, interrupts
from ..engine.instance import FmuError
from ..errors import UsageError
from ..setup import actuator as actuator_mod, flavours, system as system_mod
from ..setup.experiment import prepare, resolve_fmus
from ..setup.registry import registry
from . import sampling

RETRIES = 2


# ---------------------------------------------------------------- the study

class Study:
    """A scenario, controllers, a table of samples and fixed run settings.

    ``design`` describes how the samples were made (distributions or grid);
    with the settings and scenario it is the study's identity for resuming.
    """

    def __init__(self, kind, scenario, controllers, samples, design, stop_time=None,
                 step=None, algorithm="gauss-seidel", system_file=None, overrides=None,
                 skipped=(), flavour=flavours.DEFAULT, actuator=None):
        self.kind, self.scenario, self.samples, self.design = kind, scenario, samples, design
        self.controllers = list(dict.fromkeys(controllers))
        self.skipped = list(skipped)
        self.actuator = actuator or actuator_mod.IDEAL
        self.settings = {
            "stop_time": scenario.stop_time if stop_time is None else float(stop_time),
            "step": scenario.step if step is None else float(step), "algorithm": algorithm,
            "system": str(Path(system_file).resolve()) if system_file else None,
            "overrides": overrides or {}, "fmus": flavours.check(flavour)}
        if not self.actuator.ideal:   # (an idealised study keeps the identity it had before)
            self.settings["actuator"] = self.actuator.record()
        self.fmu_files = study_fmus(self.controllers, system_file, flavour, self.actuator)
        self.digests = {name: file_sha256(p) for name, p in self.fmu_files.items()}
        if system_file:   # its content, not only its path
            self.settings["system_sha256"] = file_sha256(system_file)

    @property
    def parameters(self):
        return list(self.samples.columns)

    def identity(self):
        """What must be equal for a rerun to resume the study: also each
        controller's resolved preset values (a preset file may have changed)."""
        return {"kind": self.kind, "scenario": self.scenario.data, "design": self.design,
                "settings": self.settings, "fmus": self.digests,
                "controllers": {c: registry().preset(c).entry() for c in self.controllers}}

    def preflight(self, force=False):
        """Check every setting as ``cosim run`` does, on the nominal run of each
        controller (prepared, instantiated and initialized, not stepped), before
        any sample is submitted: a bad --set, stop time or parameter is one
        UsageError here, not N failed samples."""
        from ..analysis.runs import check_size
        s = self.settings
        for c in self.controllers:
            exp = prepare(self.scenario, c, s["system"], s["overrides"], s["stop_time"],
                          s["step"], s["algorithm"], self.fmu_files, s["fmus"])
            with interrupts.deferred():
                sim = exp.simulation()
                try:
                    check_size(exp, len(sim.columns) + 1, force=force, writes_csv=False)
                    sim.initialize(0.0, exp.stop_time)
                except FmuError as exc:
                    raise UsageError(f"the nominal run ({c}) cannot start: {exc}") from None
                finally:
                    sim.close()
            interrupts.check()

    def jobs(self):
        digests = self.digests
        for sample, values in zip(self.samples.index, self.samples.to_dict("records"), strict=True):
            for c in self.controllers:
                yield {"sample": int(sample), "controller": c, "values": values,
                       "preset": registry().preset(c).entry(),
                       "scenario": self.scenario.data, "source": self.scenario.source,
                       "settings": self.settings, "fmus": digests}


def file_sha256(path):
    """Hex sha256 of a file's bytes."""
    import hashlib
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def study_fmus(controllers, system_file=None, flavour=flavours.DEFAULT, actuator=None):
    """{FMU name: path} of every FMU any of the controllers' systems uses, in the
    flavour (built if stale): what the workers receive."""
    system_file = (actuator or actuator_mod.IDEAL).system_file(system_file)
    return resolve_fmus([system_mod.load(system_file, c) for c in controllers], flavour)


def nominal_values(names, scenario, controllers, system_file=None, overrides=None,
                   flavour=flavours.DEFAULT, actuator=None):
    """Nominal value of each name that applies (scenario table field, else the
    run's parameter value: --set, scenario, controller preset, FMU start value).

    Unknown instances or FMU parameters raise; a scenario field the scenario does
    not have is left out (the caller decides whether that is an error).
    """
    out = {}
    for c in controllers:
        exp = prepare(scenario, c, system_file, overrides, flavour=flavour, actuator=actuator)
        components = exp.system.components
        for name in names:
            inst, param = name.split(".", 1)
            if inst in sampling.SCENARIO_SECTIONS:
                value = scenario.data.get(inst, {}).get(param)
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    out.setdefault(name, float(value))
                continue
            if inst not in components:
                have = list(components) + list(sampling.SCENARIO_SECTIONS)
                raise UsageError(f"{name}: no instance {inst!r} (have: {', '.join(have)})")
            if param not in exp.parameters[inst]:
                raise UsageError(f"{name}: {components[inst]} (controller {c!r}) has no "
                                 f"parameter {param!r}")
            out.setdefault(name, exp.parameters[inst][param])
    return out


def draw_variants(controllers, scenario, samples, seed, uncertainty=None, system_file=None,
                  flavour=flavours.DEFAULT, actuator=None, overrides=None):
    """(table of ``samples`` plant variants, their distributions, skipped names):
    the same draws as ``cosim montecarlo --samples M --seed S`` of these
    controllers (with position sensing, the same sensor-noise seeds too)."""
    entries = sampling.load_uncertainty(uncertainty)
    nominal = nominal_values(list(entries), scenario, controllers, system_file, overrides,
                             flavour=flavour, actuator=actuator)
    dists, skipped = sampling.resolve(entries, nominal)
    noise = actuator is not None and actuator.sensing == "position"
    return sampling.draw(dists, samples, seed, noise_seed=noise), dists, skipped


# ---------------------------------------------------------------- result store

# The files of a study folder (cosim.studies.report adds the tables and plots).
MANIFEST = "study.json"   # what the study is: its identity
STATE = "state.json"      # how the last execution ended and how far it got
RUNS = "runs"             # one <sample>-<controller>.json per finished run

class ResultStore:
    """DIR/study.json (what the study is) + DIR/runs/<sample>-<controller>.json,
    one file per finished run, written atomically."""

    def __init__(self, out_dir, identity, force=False):
        self.dir = Path(out_dir)
        self.runs = self.dir / RUNS
        manifest = self.dir / MANIFEST
        if self.dir.exists() and not self.dir.is_dir():
            raise UsageError(f"--out {self.dir}: exists and is not a folder")
        if manifest.exists() and not force:
            try:
                old = json.loads(manifest.read_text())
            except ValueError:
                raise UsageError(f"{manifest} is not a study manifest (not JSON); use another "
                                 "--out, or --force to start over") from None
            if isinstance(old.get("settings"), dict):   # a study from before --fmus
                old["settings"].setdefault("fmus", flavours.LEGACY)
            # other settings (a flavour, a seed) first: then the same study, other files
            for key in (k for k in identity if k != "fmus"):
                if _canonical(old.get(key)) != _canonical(identity[key]):
                    raise UsageError(f"{self.dir} holds a different study ({key} differs); "
                                     "use another --out, or --force to start over")
            changed = [n for n in sorted(set(old.get("fmus") or {}) | set(identity["fmus"]))
                       if (old.get("fmus") or {}).get(n) != identity["fmus"].get(n)]
            if changed:
                raise UsageError(f"{self.dir} holds a study run with other FMUs ("
                                 f"{', '.join(changed)} changed since); resuming would mix two "
                                 "models: use another --out, or --force to start over")
        self.identity, self.force = identity, force

    def open(self):
        """Create the folder and manifest (clearing an earlier study with force)."""
        manifest = self.dir / MANIFEST
        try:
            if self.force and manifest.exists():
                self._clear()
            self.runs.mkdir(parents=True, exist_ok=True)
            if not manifest.exists():
                files.write_text(manifest, json.dumps(self.identity, indent=1, sort_keys=True)
                                 + "\n")
        except OSError as exc:
            raise UsageError(f"--out {self.dir}: cannot write there ({exc.strerror or exc})") \
                from None

    def _clear(self):
        for path in self.runs.glob("*.json"):
            path.unlink()
        for name in (MANIFEST, STATE):
            (self.dir / name).unlink(missing_ok=True)
        self.force = False

    def record_state(self, status, study, reason=None):
        """DIR/state.json: how the last execution ended and how far it got, in
        runs of this execution's study (a rerun with fewer samples than an
        earlier one counts its own)."""
        if not (self.dir / MANIFEST).exists():
            return   # stopped before it began: nothing to resume
        runs = [(s, c) for s in study.samples.index for c in study.controllers]
        done = sum(self._path(s, c).exists() for s, c in runs)
        doc = {"status": status, "finished_runs": done, "total_runs": len(runs),
               "reason": reason}
        files.write_text(self.dir / STATE, json.dumps(doc, indent=1) + "\n")

    def _path(self, sample, controller):
        return self.runs / f"{sample:06d}-{controller}.json"

    def done(self, sample, controller):
        return not self.force and self._path(sample, controller).exists()

    def add(self, row):
        files.write_text(self._path(row["sample"], row["controller"]), json.dumps(row))

    def table(self, study):
        """Rows of this study's samples and controllers that have finished."""
        rows = [json.loads(self._path(s, c).read_text())
                for s in study.samples.index for c in study.controllers if self.done(s, c)]
        from .worker import METRICS
        cols = ["sample", "controller"] + study.parameters + list(METRICS) + \
            ["status", "error", "wall_time"]
        table = pd.DataFrame(rows, columns=cols)
        table["error"] = table["error"].astype("string")
        return table


def _canonical(value):
    return json.dumps(value, sort_keys=True)


# ---------------------------------------------------------------- engine

def default_workers():
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


@contextmanager
def dask_client(workers=None, scheduler=None):
    """A Client on an existing scheduler, or on a LocalCluster of single-threaded
    worker processes on loopback TCP that lives as long as the context."""
    from distributed import Client
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            yield client
        return
    n = workers or default_workers()
    if n < 1:
        raise UsageError(f"--workers must be >= 1, got {n}")
    with local_cluster(n) as cluster, Client(cluster) as client:
        yield client


def local_cluster(n_workers):
    """A LocalCluster of single-threaded worker processes (FMU instances are not
    shared between threads) that listens on loopback TCP only: no dashboard, and
    the scheduler's HTTP endpoint on a free loopback port.

    The worker processes start with SIGINT ignored: a Ctrl-C at the terminal
    reaches the whole process group, and it is this process that cancels the
    study and closes the cluster (cosim.engine.interrupts), not each worker
    with a traceback of its own (or a nanny that fails to start)."""
    from distributed import LocalCluster
    with interrupts.sigint_ignored_by_children():
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            protocol="tcp", host="127.0.0.1", dashboard_address=None,
                            scheduler_kwargs={"dashboard": False,
                                              "dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.ERROR)


def execute(study, out_dir, workers=None, scheduler=None, client=None, progress=True,
            on_row=None, force=False, held=False):
    """Run every (sample, controller) not yet in ``out_dir``; returns the table.

    ``client``: an existing distributed Client (tests share one); otherwise
    ``dask_client(workers, scheduler)`` is opened for the duration, with at
    most one worker per run to do. ``force`` starts the study over. On a
    signal (cosim.engine.interrupts.Interrupted) the pending runs are
    cancelled, the finished ones stay, state.json says so and a rerun resumes.
    The study holds its folder (cosim.engine.files.claimed) while it runs, unless the
    caller does (``held``: it writes there after the study too).
    """
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be >= 1, got {workers}")
    if held:
        return _execute(study, out_dir, workers, scheduler, client, progress, on_row, force)
    with files.claimed(files.check_out_dir(out_dir)):   # one process per study folder
        return _execute(study, out_dir, workers, scheduler, client, progress, on_row, force)


def _execute(study, out_dir, workers, scheduler, client, progress, on_row, force):
    store = ResultStore(out_dir, study.identity(), force=force)
    for name in study.skipped:
        print(f"note: {name} not sampled: scenario {study.scenario.name} has no such field",
              file=sys.stderr)
    jobs = [j for j in study.jobs() if not store.done(j["sample"], j["controller"])]
    total = len(study.samples) * len(study.controllers)
    if progress:
        print(f"{study.kind}: {total} runs ({len(study.samples)} samples x "
              f"{len(study.controllers)} controller(s)); {total - len(jobs)} already in "
              f"{store.dir}", file=sys.stderr)
    try:
        if jobs and client is None:
            n = min(workers or default_workers(), len(jobs))
            with dask_client(n, scheduler) as own:
                store.open()
                _submit_and_collect(own, study, jobs, store, progress, on_row)
        elif jobs:
            store.open()
            _submit_and_collect(client, study, jobs, store, progress, on_row)
        else:
            store.open()
    except interrupts.Interrupted as exc:
        store.record_state("interrupted", study, str(exc))
        raise
    store.record_state("complete", study)
    return store.table(study)


def _submit_and_collect(client, study, jobs, store, progress, on_row):
    from distributed import as_completed
    from tqdm import tqdm

    from .worker import FmuShipment, empty_row, run_sample
    blobs = {file_sha256(p): (name, Path(p).read_bytes()) for name, p in study.fmu_files.items()}
    client.register_plugin(FmuShipment(blobs), name="cosim-fmus-" + "-".join(
        sorted(d[:12] for d in blobs)))
    token = uuid.uuid4().hex[:8]
    keys = [f"cosim-{j['sample']}-{j['controller']}-{token}" for j in jobs]
    by_key = dict(zip(keys, jobs, strict=True))
    futures = client.map(run_sample, jobs, key=keys, retries=RETRIES, pure=False)
    failed = 0
    bar = tqdm(total=len(jobs), unit="run", file=sys.stderr, dynamic_ncols=True,
               disable=None if progress else True)  # None: only on a terminal
    try:
        for fut in as_completed(futures):
            if fut.status == "finished":
                row = fut.result()
            else:  # worker died too often, or a task kept raising
                exc = fut.exception()
                row = empty_row(by_key[fut.key], "crashed", f"{type(exc).__name__}: {exc}")
            fut.release()
            store.add(row)
            failed += row["status"] != "ok"
            bar.set_postfix(failed=failed, refresh=False)
            bar.update()
            if on_row:
                on_row(row)
    except BaseException:
        with interrupts.deferred():   # a second Ctrl-C must not break the clean-up
            client.cancel(futures)
        raise
    finally:
        bar.close()
