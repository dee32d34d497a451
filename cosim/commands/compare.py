"""cosim compare: every controller on one scenario; metrics table and overlaid figures."""

from ..analysis import bound_limits, comparison, figures
from ..engine import files, interrupts
from ..setup import actuator as actuator_mod, scenario as scenario_mod
from ..studies import scorecard
from . import _options as opt

SHORT = ("settling_mean", "settling_above_bound", "rise_mean", "overshoot_max", "ss_error_max",
         "IAE", "saturated_fraction", "u_tv_per_s", "hold_at_limit_share", "hold_ripple_max",
         "hold_rattle_max", "shift_time_mean", "engage_speed_max", "peak_force_max",
         "energy_mean", "peak_current_max", "temp_rise_max")


def add_parser(sub):
    p = sub.add_parser("compare", description="Run each controller on the same scenario and "
                       "write a metrics table (metrics.csv, metrics.md) and overlaid figures "
                       "(PNG + SVG).")
    p.add_argument("scenario", help="scenario name or .toml file")
    p.add_argument("--controllers", default=None,
                   help="comma-separated controller names (default on the idealised bench: "
                   f"{','.join(comparison.default_controllers())}; on a real actuator the "
                   f"{comparison.REAL_SET} set made for its --plant in place of the -tuned one, "
                   "and the -paper set only on the paper's plant)")
    opt.add_actuator(p)
    opt.add_stop_time(p)
    opt.add_step(p)
    opt.add_out(p, help=f"output folder (default: {opt.RESULTS}/compare-SCENARIO)")
    opt.add_fmus(p)
    p.add_argument("--no-scorecard", action="store_true", help="only the nominal runs: no "
                   "scorecard (delay, load step, square force, Monte Carlo robustness)")
    p.add_argument("--samples", type=int, default=scorecard.SAMPLES,
                   help="scorecard: Monte Carlo plant variants per controller (default "
                   "%(default)s; 0: none)")
    p.add_argument("--seed", type=int, default=scorecard.SEED,
                   help="scorecard: seed of the variants (default %(default)s; the tuned "
                   "presets were tuned on seed 0, so these are plants they were not tuned on)")
    p.add_argument("--no-worst", action="store_true", help="scorecard: no worst case over "
                   "each controller's tuning variants and corners (the worst_* columns)")
    p.add_argument("--workers", type=int, default=None,
                   help="scorecard: local worker processes of the Monte Carlo study")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="scorecard: run the Monte Carlo study on an existing Dask cluster")


def write(runs, scen, out, stop, bounds):
    """metrics.csv / .md and the figures; ``bounds``: the bound rows (comparison.bounds_of)."""
    out = files.mkdir(out)
    rows = comparison.table(runs, bounds)
    comparison.write_csv(rows, out / "metrics.csv")
    md = comparison.markdown(rows) + "\n\n" + comparison.bound_note(rows, runs)
    files.write_text(out / "metrics.md", f"# {scen.name}: {scen.description}\n\n{md}\n\n"
                     f"{comparison.legend()}\n")
    win = figures.zoom_windows(scen, stop)
    figs = [
        (figures.tracking(runs, f"{scen.name}: tracking", win), "tracking"),
        (figures.tracking_error(runs, f"{scen.name}: tracking error", win), "error"),
        (figures.duty(runs, f"{scen.name}: duty", win), "duty"),
        (figures.force_and_torque(runs, f"{scen.name}: fork force and motor torque", win),
         "force_torque"),
    ]
    pngs = [figures.save(fig, out, stem) for fig, stem in figs]
    return rows, [out / "metrics.csv", out / "metrics.md"] + pngs


def write_scorecard(rows, extra, scen, out):
    """scorecard.csv / .md and the figures of the load step and the delay."""
    shown = scorecard.display(rows)
    comparison.write_csv(shown, out / "scorecard.csv", spec=scorecard.COLUMNS)
    md = comparison.markdown(shown, spec=scorecard.COLUMNS)
    md += "\n\n" + scorecard.best_markdown(rows)
    files.write_text(out / "scorecard.md", f"# {scen.name}: scorecard\n\n{md}\n\n"
                     f"{comparison.legend(scorecard.COLUMNS)}\n")
    written = [out / "scorecard.csv", out / "scorecard.md"]
    load = [r for r in extra["load"] if r.metrics]
    if load:
        t0, t1 = load[0].scenario.data["disturbance"]["time"], load[0].scenario.stop_time
        held = [r.between(t0 - 0.5, t1) for r in load]   # the hold, not the shifts
        written.append(figures.save(figures.tracking_error(
            held, f"{scen.name}: error under a {scorecard.LOAD_FORCE:g} N step load at "
            f"{t0:g} s", [(t0 - 0.05, t0 + 0.5)]), out, "load_step"))
    delay = [r for r in extra["delay"] if r.metrics]
    if delay:
        win = figures.zoom_windows(scen, delay[0].col("time")[-1])
        written.append(figures.save(figures.tracking(
            delay, f"{scen.name}: tracking with one sample of delay", win), out, "delay"))
    return md, written


def run(args):
    scorecard.check_args(args.samples, args.seed, args.workers)
    scen = scenario_mod.load(args.scenario)
    actuator = actuator_mod.from_args(args)
    names = list(comparison.default_controllers(actuator)) if args.controllers is None else \
        [n.strip() for n in args.controllers.split(",") if n.strip()]
    out = files.check_out_dir(args.out or opt.RESULTS / f"compare-{scen.folder_name}"
                                                        f"{actuator.suffix()}")
    with files.claimed(out):   # one process at a time writes there
        return _compare(args, scen, names, actuator, out)


def _compare(args, scen, names, actuator, out):
    runs = comparison.run_cases(scen, comparison.controller_cases(names),
                                stop_time=args.stop_time, step=args.step, flavour=args.fmus,
                                actuator=actuator)
    failed = [r for r in runs if r.status != "ok"]
    stop = scen.stop_time if args.stop_time is None else args.stop_time
    done = [r for r in runs if r.metrics]
    # the bounds' search before the files: a signal during it stops the command at once
    bounds = comparison.bounds_of(done, bound_limits.limits_for(actuator.loads), args.fmus)
    with interrupts.deferred():   # a signal now waits for the files to be complete
        rows, written = write(done, scen, out, stop, bounds)
    print(comparison.markdown(rows, SHORT) + "\n\n" + comparison.bound_note(rows, runs))
    if not args.no_scorecard:
        card, extra = scorecard.collect(scen, runs, stop, out / "robustness", args.samples,
                                        args.seed, flavour=args.fmus, actuator=actuator,
                                        workers=args.workers, scheduler=args.scheduler,
                                        worst_dir=None if args.no_worst else out / "worst")
        with interrupts.deferred():
            md, more = write_scorecard(card, extra, scen, out)
        written += more
        print(f"\nscorecard ({args.samples} Monte Carlo variants, seed {args.seed}"
              + ("" if args.no_worst else "; worst case over each one's tuning variants")
              + f"):\n{md}")
    for path in written:
        print(f"wrote {path}")
    for r in failed:
        print(f"cosim: error: {r.label}: run {r.status}")
    interrupts.check()
    return 1 if failed else 0
