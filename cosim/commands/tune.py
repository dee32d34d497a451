"""cosim tune: equal-effort black-box tuning of a controller's gains on Dask."""

import math
import re
import shlex
import sys
from contextlib import ExitStack
from pathlib import Path

from ..analysis.runs import MAX_STEPS
from ..engine import files
from ..engine.interrupts import Interrupted
from ..engine.master import steps_for
from ..engine.progress import BEAT, Meter
from ..errors import UsageError
from ..setup import actuator as actuator_mod, flavours, scenario as scenario_mod
from ..setup.registry import Preset, registry
from ..studies import study as study_mod
from ..studies.tuning import (
    engine,
    nominal,
    objective as objective_mod,
    outputs,
    searches,
    variants as variants_mod,
)
from ..studies.tuning.space import controller_space
from . import _options as opt

PATIENCE = 50   # trials without improvement: converged
SEEDS = 3       # independent searches


def add_parser(sub):
    p = sub.add_parser(
        "tune", help="tune a controller's gains: constrained black-box search on Dask",
        description="Search the controller's declared gains (bounds and scales next to its "
        "interface table) with Optuna's TPE sampler. Objective: mean 2 % settling time over "
        "M plant variants drawn from the uncertainty file (the same variants for every "
        "controller with the same seed). Hard constraints on every variant, with and without "
        "one sample of delay: overshoot <= 0.5 mm, < 1 % of hold samples at the duty limit, "
        "steady error under a 100 N load <= 0.1 mm (--max-steady-error), every run ok and "
        "every shift settled. "
        "Rerunning the same command continues the run in --out (docs/tuning.md).")
    p.add_argument("controller", help="controller preset to start from "
                   f"({', '.join(registry().presets)})")
    opt.add_actuator(p)
    p.add_argument("scenario", help="scenario name or .toml file")
    p.add_argument("--budget", type=int, default=60,
                   help="trials to finish per search, earlier runs in --out included (default "
                   "%(default)s)")
    p.add_argument("--patience", type=int, default=PATIENCE,
                   help="a search has converged, and stops, when its best feasible trial has "
                   "not improved for this many trials (default %(default)s)")
    p.add_argument("--seeds", type=int, default=SEEDS,
                   help="independent searches, each with a sampler of its own seed, on the same "
                   "variants (default %(default)s; --budget counts per search)")
    p.add_argument("--no-prune", action="store_true",
                   help="run every run of every trial (default: a trial stops at the first "
                   "shift that breaks a hard constraint: the same feasible trials, cheaper)")
    p.add_argument("--no-recentre", action="store_true",
                   help="never re-centre a search (default: when fewer than 10 %% of its "
                   "trials are feasible, a batch is drawn around its best trial)")
    p.add_argument("--samples", type=int, default=variants_mod.SAMPLES,
                   help="plant variants M per trial (default %(default)s)")
    p.add_argument("--seed", type=int, default=variants_mod.SEED,
                   help="seed of the variants and of the sampler (default %(default)s)")
    p.add_argument("--batch", type=int, default=4,
                   help="trials proposed and evaluated together (default %(default)s; part "
                   "of the run's identity, not tied to --workers)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"local worker processes (default: cores = {study_mod.default_workers()})")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    opt.add_stop_time(p)
    p.add_argument("--uncertainty", default=None, metavar="TOML",
                   help="plant variant distributions (default: cosim/uncertainty/default.toml)")
    opt.add_system(p)
    opt.add_fmus(p)
    p.add_argument("--name", default=None,
                   help="name of the preset written (default: CONTROLLER-tuned-SCENARIO, e.g. "
                   "ftac-tuned-bench; CONTROLLER-tuned are the shipped presets)")
    opt.add_out(p, help="tuning folder; rerun to continue "
                f"(default: {opt.RESULTS}/tune-CONTROLLER-SCENARIO)")
    p.add_argument("--force", action="store_true",
                   help="start over in --out even if it holds a run with other settings")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary")
    for name, (_metric, unit) in objective_mod.SHIFT_CONSTRAINTS.items():
        p.add_argument(f"--max-{name.replace('_', '-')}", type=float, default=None,
                       metavar=unit.upper().replace("/", "_"),
                       help=f"hard constraint: {name.replace('_', ' ')} of every shift, "
                       f"every variant, with and without the delay, at most this many {unit} "
                       "(cosim.analysis.shift; default: not constrained)")
    p.add_argument("--max-steady-error", type=float, default=None, metavar="M",
                   help="hard constraint: mean position error over the last 0.5 s of each "
                   f"shift under a {objective_mod.LOAD_FORCE:g} N load, every variant, with and "
                   "without the delay, at most this many m (default "
                   f"{objective_mod.STEADY_ERROR:g}: the idealised bench's stiffness bar)")
    p.add_argument("--seed-from", default=None, metavar="PRESET", type=_seed_arg,
                   help="also try this preset's (name or .toml file) gains first, after the "
                   "controller's own (a conventional preset seeds an FTAC with beta = 1, the "
                   "same law), so the result is never worse than it on this objective; "
                   "default for an FTAC: adaptive-tuned (adaptive-tuned-real off the idealised "
                   "bench) if registered; 'none': no seed")


def _seed_arg(value):
    """--seed-from: 'none', a preset name or a preset .toml file (as --controller)."""
    return value if value == "none" else opt.controller_arg(value)


def _check(args):
    for flag, value in (("--budget", args.budget), ("--samples", args.samples),
                        ("--batch", args.batch), ("--workers", args.workers),
                        ("--patience", args.patience), ("--seeds", args.seeds)):
        if value is not None and value < 1:
            raise UsageError(f"{flag} must be >= 1, got {value}")
    actuator_mod.from_args(args)
    if args.stop_time is not None and not args.stop_time > 0:
        raise UsageError(f"--stop-time must be > 0, got {args.stop_time}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", args.name):
        raise UsageError(f"--name {args.name!r}: use letters, digits, '.', '_' and '-'")
    for name in ("steady_error", *objective_mod.SHIFT_CONSTRAINTS):
        value = getattr(args, f"max_{name}")
        if value is not None and not (value > 0 and math.isfinite(value)):   # nan, inf: no bound
            raise UsageError(f"--max-{name.replace('_', '-')} must be > 0 and finite, "
                             f"got {value}")


def shift_bounds(args):
    """{constraint name: bound} of the --max-* options given."""
    return {name: getattr(args, f"max_{name}") for name in objective_mod.SHIFT_CONSTRAINTS
            if getattr(args, f"max_{name}") is not None}


def _clear(out):
    """--force: remove what an earlier tuning run left in ``out`` (only the
    files a run writes, and only in a folder that holds one)."""
    if not (out / engine.STATE_FILE).exists():
        return
    files.remove_tree(out / "evals")
    files.remove_tree(out / nominal.FOLDER)
    files.remove(out / outputs.TRIALS_FILE, out / outputs.PLOT_FILE,
                 *(p for p in out.glob("*.toml") if "\n[tuning]\n" in p.read_text()))


def run(args):
    _check(args)
    actuator = actuator_mod.from_args(args)
    space, fmu, preset, start = controller_space(args.controller)
    seed = seed_gains(args.seed_from, fmu, space, preset, actuator)
    scen = scenario_mod.load(args.scenario)
    stop = scen.stop_time if args.stop_time is None else args.stop_time
    if steps_for(0.0, stop, scen.step) > MAX_STEPS:   # before the edges up to stop are listed
        raise UsageError(f"--stop-time {stop:g}: more than {MAX_STEPS:.0e} steps of "
                         f"{scen.step:g} s in each trial's runs")
    objective_mod.check_scenario(scen, stop)
    variants, dists, skipped, corners = tuning_variants(args, scen, actuator)
    out = Path(args.out or opt.RESULTS / f"tune-{args.controller}-{scen.folder_name}"
                           f"{actuator.suffix()}")
    settings = {"controller": args.controller, "fmu": fmu, "preset": preset,
                "scenario": scen.data, "stop_time": stop, "samples": args.samples,
                "variants": [d.describe() for d in dists], "sensing": actuator.sensing,
                "load_force": objective_mod.LOAD_FORCE, "algorithms": objective_mod.ALGORITHMS,
                "system": str(Path(args.system).resolve()) if args.system else None,
                "fmus": flavours.check(args.fmus)}
    if corners:   # (a file without [corners] keeps the identity it had before)
        settings["corners"] = corners
    if args.system:   # its content, not only its path
        settings["system_sha256"] = study_mod.file_sha256(args.system)
    if not actuator.ideal:   # (an idealised run keeps the identity it had before)
        settings.update(actuator.record())
    starts = [g for g in (start, seed and seed[1]) if g and space.contains(g)]
    if seed:
        settings["seed_from"] = seed[0]
    if not args.no_prune:   # (an unpruned run keeps the identity it had before)
        settings["prune"] = True
    constraints = objective_mod.constraints(args.max_steady_error, **shift_bounds(args))

    def tuner(k):
        return engine.Tuner(searches.search_dir(out, k), space, objective_mod.OBJECTIVE,
                            constraints, seed=searches.search_seed(args.seed, k),
                            batch=args.batch, settings=settings,
                            start=(starts[0] if len(starts) == 1 else (starts or None))
                            if k == 0 else None,
                            force=args.force, recentre=not args.no_recentre)

    with tuner(0) as first, ExitStack() as held:
        if args.force:
            _clear(out)
        tuners = [first]
        for k in range(1, args.seeds):
            tuners.append(held.enter_context(tuner(k)))
        return _tune(args, tuners, scen, variants, skipped, stop, out, actuator,
                     len(variants) - args.samples)


def tuning_variants(args, scen, actuator):
    """(variants, dists, skipped names, corners) of the run's options
    (cosim.studies.tuning.variants.draw)."""
    return variants_mod.draw([args.controller], scen, args.samples, args.seed, args.uncertainty,
                             args.system, flavour=args.fmus, actuator=actuator)


def _seeding(fmu):
    """The models whose law is ``fmu``'s with some parameters fixed (MODEL
    law_of, cosim.setup.registry): their presets may seed its search."""
    return {m.fmu: m for m in registry().controllers() if m.law_of and m.law_of[0] == fmu}


def default_seed(fmu, actuator):
    """The conventional optimum a search starts from: the tuned preset
    (``<base>-tuned``, ``-tuned-real`` off the idealised bench) of the model
    whose law is ``fmu``'s with parameters fixed (the FTAC's: the adaptive
    controller's), if registered and made for the plant being tuned; None for
    other controllers. A preset tuned on another motor is no optimum here: the
    -tuned-real gains once tuned on the ironless motor held the iron-core
    catalogue plant at the duty limit for 63 % of each hold under one step of
    delay."""
    suffix = "-tuned" if actuator.ideal else "-tuned-real"
    presets = registry().presets
    names = [m.base + suffix for m in _seeding(fmu).values()
             if m.base + suffix in presets and presets[m.base + suffix].plant == actuator.plant]
    return names[0] if names else None


def seed_gains(name, fmu, space, preset, actuator):
    """(preset name, gains) of --seed-from (or its default), None without one.
    The seed's values of the searched gains; a preset of a model whose law is
    this one's with parameters fixed (a conventional preset seeding an FTAC
    with beta = 1) is the same law. Refused when the seed preset's other
    parameters differ from the tuned preset's: the seed would then not be
    that preset's law."""
    name = default_seed(fmu, actuator) if name is None else name
    if name in (None, "none"):
        return None
    reg = registry()
    if name not in reg.presets and not isinstance(name, Preset):
        raise UsageError(f"--seed-from: unknown preset {name!r} (have: {', '.join(reg.presets)})")
    seed = reg.preset(name)
    seeding = _seeding(fmu)
    if seed.fmu != fmu and seed.fmu not in seeding:
        raise UsageError(f"--seed-from {name}: a {seed.fmu} preset cannot seed a {fmu} search")
    own = reg.model(fmu).interface.parameters(preset)
    fixed = seeding[seed.fmu].law_of[1] if seed.fmu != fmu else {}
    theirs = dict(own, **fixed)
    theirs.update(reg.model(seed.fmu).interface.parameters(seed.parameters))
    gains = {g: theirs[g] for g in space.names}
    # parameters of this law that the seed's has neither as its own nor fixed
    unused = set(own) - set(reg.model(seed.fmu).interface.names("parameter")) - set(fixed)
    differ = [k for k in own if k not in space.names and k not in unused and own[k] != theirs[k]]
    if differ:
        raise UsageError(f"--seed-from {name}: its {', '.join(sorted(differ))} differ from "
                         f"{fmu}'s preset here, so its gains would not be its law")
    if not space.contains(gains):
        raise UsageError(f"--seed-from {name}: its gains {gains} lie outside the search space")
    return name, gains


def _finished(tuner):
    """(finished, interrupted) trials of a search."""
    records = tuner.records()
    return (sum(r["state"] in ("COMPLETE", "FAIL") for r in records),
            sum(r["state"] == "RUNNING" for r in records))


def _tune(args, tuners, scen, variants, skipped, stop, out, actuator, n_corners):
    space = tuners[0].space
    for name in skipped:
        print(f"note: {name} not varied: scenario {scen.name} has no such field", file=sys.stderr)
    per_trial = 2 * len(objective_mod.ALGORITHMS) * len(variants)
    corner_text = f"{n_corners} corners + " if n_corners else ""
    done = [_finished(t) for t in tuners]
    if not args.quiet:
        unfinished = sum(u for _, u in done)
        print(f"tune {args.controller} on {scen.name}: {len(space.names)} gains "
              f"({', '.join(space.names)}), {len(tuners)} search(es) of at most {args.budget} "
              f"trials (converged after {args.patience} without improvement) of {per_trial} "
              f"runs ({corner_text}{args.samples} variants x load off/on x delay off/on, "
              f"{stop:g} s each{'' if args.no_prune else '; a trial stops at a broken limit'}); "
              f"{sum(f for f, _ in done)} trials already in {out}"
              + (f", {unfinished} interrupted ones to evaluate again" if unfinished else ""),
              file=sys.stderr)
    with study_mod.shared_client(args.workers, args.scheduler) as shared:
        code = _search(args, tuners, scen, variants, stop, out, per_trial, actuator, shared)
        try:
            report = _report(args, tuners, scen, out, stop, actuator, n_corners, shared,
                             interrupted=bool(code))
        except (KeyboardInterrupt, Interrupted) as exc:
            print(f"\ninterrupted; the trials and the nominal check's runs are kept in {out}: "
                  "rerun the same command to continue", file=sys.stderr)
            return getattr(exc, "exit_code", 130)
    return code or report


def _search(args, tuners, scen, variants, stop, out, per_trial, actuator, shared):
    """Run each search to its budget or convergence, on one Dask client;
    a search already there only says why it stopped (Tuner.run)."""
    constraints = tuners[0].constraints
    todo = []
    for tuner in tuners:   # (a search at its end only says why it stopped)
        finished, unfinished = _finished(tuner)
        if unfinished or (finished < args.budget and not engine.converged(tuner.records(),
                                                                           args.patience)):
            todo.append(tuner)
        else:
            tuner.run(budget=args.budget, patience=args.patience)
    if not todo:
        return 0
    try:
        client = shared.get(not args.quiet)
        for tuner in todo:
            k = tuners.index(tuner)
            finished, _ = _finished(tuner)
            bar = Meter(f"tune, search {k + 1}/{len(tuners)}" if len(tuners) > 1 else "tune",
                        max(0, args.budget - finished) * per_trial,
                        enabled=not args.quiet and finished < args.budget,
                        beat=BEAT).__enter__()   # (the heartbeat: asks, tells, set-up)
            try:
                obj = objective_mod.CosimObjective(
                    args.controller, scen, variants, out, client, stop_time=stop,
                    system_file=args.system, meter=bar, flavour=args.fmus,
                    actuator=actuator, constraints=None if args.no_prune else constraints)
                tuner.run(evaluate_many=obj.evaluate_many, budget=args.budget,
                          patience=args.patience, on_trial=_progress(args, tuner, bar))
            finally:
                bar.close()
    except (KeyboardInterrupt, Interrupted) as exc:
        print(f"\ninterrupted; finished trials and runs are kept in {out}: rerun the same "
              "command to continue", file=sys.stderr)
        return getattr(exc, "exit_code", 130)
    return 0


def _progress(args, tuner, bar):
    """The on_trial of a search: one line a trial above the Meter."""
    def on_trial(rec, best, n, budget):
        if args.quiet:
            return
        bad = [c.name for c in tuner.constraints if rec[f"violation_{c.name}"] > 0]
        best_text = f"{best['objective'] * 1e3:.1f} ms (trial {best['trial']})" if best else "none"
        settle = "pruned" if rec["pruned"] else f"settle {rec['objective'] * 1e3:7.1f} ms"
        bar.note(f"trial {rec['trial']:4d} ({n}/{budget}): {settle}, "
                 f"{'meets every constraint' if not bad else 'violates ' + ', '.join(bad)}"
                 f"{' (re-centred)' if rec['recentred_on'] >= 0 else ''}; best {best_text}")
    return on_trial


def preset_values(settings, gains):
    """(base controller, parameters) of the preset a run writes: the searched
    gains over the start preset's parameters, on the model's base preset, so a
    search started from a preset (``adaptive-tuned``) writes a preset file the
    registry reads (one that names a base, not another preset) and keeps the
    start preset's values of what it did not search."""
    return registry().model(settings["fmu"]).base, dict(settings["preset"], **gains)


def _nominal(args, tuner, per_search, scen, out, stop, actuator, shared):
    """(k, record, rejected) of the best feasible trial that also meets the
    constraints on the nominal plant (cosim.studies.tuning.nominal); its runs
    are kept in ``out``/nominal."""
    obj = objective_mod.CosimObjective(
        args.controller, scen, nominal.frame(), out / nominal.FOLDER, shared, stop_time=stop,
        system_file=args.system, flavour=args.fmus, actuator=actuator,
        constraints=None if args.no_prune else tuner.constraints)
    return nominal.choose(per_search, tuner.space.names, obj.evaluate_many, tuner.constraints,
                          args.batch)


def _report(args, tuners, scen, out, stop, actuator, n_corners, shared, interrupted=False):
    tuner = tuners[0]
    per_search = [t.records() for t in tuners]
    records = [dict(r, search=k) for k, recs in enumerate(per_search) for r in recs]
    files = [outputs.write_trials(records, out)]
    files.append(outputs.plot_convergence(
        records, out, f"cosim tune {args.controller} {scen.name}: {args.samples} variants, "
        f"seed {args.seed}, {len(tuners)} search(es)"))
    best_search, best = searches.overall_best(per_search)
    done = sum(r["state"] == "COMPLETE" for r in records)
    if best is None:
        if not interrupted:
            print(f"cosim: error: none of the {done} trials meets every constraint; no preset "
                  f"written (trials: {files[0]})", file=sys.stderr)
        return 1
    rejected = []
    if not interrupted:   # (an interrupted run's preset is its best so far)
        best_search, best, rejected = _nominal(args, tuner, per_search, scen, out, stop,
                                               actuator, shared)
        if best is None:
            print(f"cosim: error: none of the best {len(rejected)} feasible trials meets every "
                  f"constraint on the nominal plant; no preset written (trials: {files[0]}; "
                  f"they break: {nominal.note(rejected)[0]})", file=sys.stderr)
            return 1
    # not CONTROLLER-tuned: the shipped presets (cosim/presets/) own those names
    name = args.name or f"{args.controller}-tuned-{scen.name}{actuator.suffix()}"
    gains = {g: best[g] for g in tuner.space.names}
    record = {"scenario": scen.name, "stop_time": stop, "budget": args.budget,
              "trials": done, "seed": args.seed, "samples": args.samples,
              **({"corners": n_corners} if n_corners else {}), "batch": args.batch,
              **actuator.record(), "fmus": flavours.check(args.fmus), "best_trial": best["trial"]}
    record.update({k: best[k] for k in (
        "settling_mean", "settling_max_ideal", "settling_mean_delay", "overshoot_max",
        "hold_at_limit_max", "steady_error_max")})
    record.update({m: best[m] for m, _ in objective_mod.SHIFT_CONSTRAINTS.values()
                   if math.isfinite(best.get(m, math.nan))})
    record.update(best_search=best_search, nominal_rejected=len(rejected),
                  patience=args.patience,
                  pruned=not args.no_prune, recentre=not args.no_recentre,
                  **searches.record(per_search, [t.stopped for t in tuners]))
    if "seed_from" in tuner.identity["settings"]:
        record["seed_from"] = tuner.identity["settings"]["seed_from"]
    command = ["cosim", "tune", args.controller, args.scenario, "--budget", str(args.budget),
               "--samples", str(args.samples), "--seed", str(args.seed), "--batch",
               str(args.batch), "--seeds", str(args.seeds), "--patience", str(args.patience),
               "--sensing", args.sensing, "--loads", args.loads]
    command += [f for f, off in (("--no-prune", args.no_prune),
                                 ("--no-recentre", args.no_recentre)) if off]
    command += ["--estimator", args.estimator] if args.sensing == "position" else []
    command += ["--plant", args.plant] if args.plant != "paper" else []
    command += ["--out", str(out)]
    command += ["--stop-time", f"{stop:g}"] if args.stop_time is not None else []
    for flag, value in (("--uncertainty", args.uncertainty), ("--system", args.system),
                        ("--name", name), ("--fmus", args.fmus), ("--seed-from", args.seed_from)):
        command += [flag, value] if value else []
    bounds = dict(shift_bounds(args), steady_error=args.max_steady_error)
    for key, bound in bounds.items():
        command += [f"--max-{key.replace('_', '-')}", f"{bound:g}"] if bound is not None else []
    base, values = preset_values(tuner.identity["settings"], gains)
    preset_path = outputs.write_preset(
        out / f"{name}.toml", name, base, values, record,
        [f"{base} gains found by cosim tune (docs/tuning.md); SI units.",
         "Reproduce: " + shlex.join(command), *_recentred_note(record), *nominal.note(rejected),
         "Use: --controller THIS_FILE, or copy it into cosim/presets/ for --controller "
         f"{name}."], plant=actuator.plant)
    files.append(preset_path)
    if not args.quiet:
        for k, recs in enumerate(per_search):
            b = engine.best(recs)
            print(f"search {k}: {record['seed_feasible'][k]} of {record['seed_trials'][k]} "
                  f"trials feasible ({record['seed_pruned'][k]} pruned), stopped: "
                  f"{record['seed_stopped'][k]}; best "
                  + (f"{b['objective'] * 1e3:.2f} ms (trial {b['trial']})" if b else "none"))
        for line in nominal.note(rejected):
            print(line)
        print(f"best: search {best_search}, trial {best['trial']} of {done}: mean settling "
              f"{best['settling_mean'] * 1e3:.1f} ms (worst variant "
              f"{best['settling_max_ideal'] * 1e3:.1f} ms; with one sample of delay "
              f"{best['settling_mean_delay'] * 1e3:.1f} ms), "
              f"overshoot {best['overshoot_max'] * 1e3:.3f} mm, hold at limit "
              f"{best['hold_at_limit_max'] * 100:.2f} %, steady error under "
              f"{objective_mod.LOAD_FORCE:g} N {best['steady_error_max'] * 1e3:.4f} mm")
        print("gains: " + ", ".join(f"{k} = {v:.6g}" for k, v in gains.items()))
        print("files: " + ", ".join(str(f) for f in files))
    return 0


def _recentred_note(record):
    """The preset header's line on the searches that re-centred (none: no line)."""
    moved = [f"search {k}: {n} trials" for k, n in enumerate(record["seed_recentred"]) if n]
    if not moved:
        return []
    return [f"Re-centred (fewer than {engine.RECENTRE_SHARE:.0%} of the trials feasible, trials "
            f"drawn within +-{engine.RECENTRE_SPREAD:.0%} of each range around the best one): "
            + ", ".join(moved) + "."]
