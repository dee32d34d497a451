"""cosim compare: every controller on one scenario; metrics table and overlaid figures."""

from pathlib import Path

from ..analysis import comparison, figures
from ..analysis.runs import check_out_dir
from ..engine import interrupts
from ..setup import actuator as actuator_mod, flavours, scenario as scenario_mod

SHORT = ("settling_mean", "rise_mean", "overshoot_max", "ss_error_max", "IAE",
         "saturated_fraction", "u_tv_per_s", "hold_at_limit_share", "hold_ripple_max")


def add_parser(sub):
    p = sub.add_parser("compare", description="Run each controller on the same scenario and write a "
                       "metrics table (metrics.csv, metrics.md) and overlaid figures (PNG + SVG).")
    p.add_argument("scenario", help="scenario name or .toml file")
    p.add_argument("--controllers", default=",".join(comparison.DEFAULT_CONTROLLERS),
                   help="comma-separated controller names (default: %(default)s)")
    actuator_mod.add_arguments(p)
    p.add_argument("--stop-time", type=float, default=None, help="s (default: scenario's)")
    p.add_argument("--step", type=float, default=None, help="communication step in s")
    p.add_argument("--out", default=None, help="output folder (default: results/compare-SCENARIO)")
    flavours.add_argument(p)


def write(runs, scen, out, stop):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = comparison.table(runs)
    comparison.write_csv(rows, out / "metrics.csv")
    md = comparison.markdown(rows)
    (out / "metrics.md").write_text(f"# {scen.name}: {scen.description}\n\n{md}\n\n"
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


def run(args):
    scen = scenario_mod.load(args.scenario)
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    actuator = actuator_mod.from_args(args)
    out = check_out_dir(args.out or f"results/compare-{scen.name}{actuator.suffix()}")
    runs = comparison.run_cases(scen, comparison.controller_cases(names),
                                stop_time=args.stop_time, step=args.step, flavour=args.fmus,
                                actuator=actuator)
    failed = [r for r in runs if r.status != "ok"]
    stop = scen.stop_time if args.stop_time is None else args.stop_time
    with interrupts.deferred():   # a signal now waits for the files to be complete
        rows, files = write([r for r in runs if r.metrics], scen, out, stop)
    print(comparison.markdown(rows, SHORT))
    for path in files:
        print(f"wrote {path}")
    for r in failed:
        print(f"cosim: error: {r.label}: run {r.status}")
    interrupts.check()
    return 1 if failed else 0
