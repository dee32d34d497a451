"""cosim report: the paper-vs-measured results page (one self-contained HTML)."""

import shlex
import sys

from ..analysis import report
from ..engine import files
from ..setup import actuator as actuator_mod, scenario as scenario_mod
from ..setup.registry import PRESET_DIR
from ..studies import scorecard
from ..studies.tuning import searches
from . import _options as opt


def add_parser(sub):
    p = sub.add_parser("report", description="Run every controller on slope, square and bench, "
                       "the beta and s1 sweeps, and the scorecard (load step, delay, Monte Carlo "
                       "robustness) on the bench; write OUT/report.html (figures embedded; PNG and "
                       "SVG copies in OUT/figures) with metrics and the paper's claims vs "
                       "measured.")
    opt.add_out(p, default=str(opt.RESULTS / "report"), help="output folder (default: %(default)s)")
    opt.add_stop_time(p, help="cap every run at this many seconds (for quick checks; the claims "
                      "then cover less)")
    opt.add_fmus(p)
    p.add_argument("--plant", default="paper", choices=actuator_mod.PLANTS,
                   help="the plant parameter set of every run: paper (default), catalogue "
                   "or ironless (docs/model.md)")
    p.add_argument("--samples", type=int, default=scorecard.SAMPLES,
                   help="Monte Carlo plant variants per controller (default %(default)s; 0: none)")
    p.add_argument("--seed", type=int, default=scorecard.SEED,
                   help="seed of the variants (default %(default)s)")
    p.add_argument("--no-worst", action="store_true", help="no worst case over each "
                   "controller's tuning variants and corners (the worst_* columns)")


def run(args):
    scorecard.check_args(args.samples, args.seed)
    cmd = "cosim report" + (f" --stop-time {args.stop_time:g}" if args.stop_time else "") \
        + (f" --fmus {args.fmus}" if args.fmus else "") \
        + (f" --plant {args.plant}" if args.plant != "paper" else "") \
        + (f" --samples {args.samples}" if args.samples != scorecard.SAMPLES else "") \
        + (f" --seed {args.seed}" if args.seed != scorecard.SEED else "") \
        + (" --no-worst" if args.no_worst else "") \
        + f" --out {shlex.quote(args.out)}"
    out = files.check_out_dir(args.out)
    with files.claimed(out):   # one process at a time writes there
        return _report(args, cmd, out)


def _report(args, cmd, out):
    data = report.collect(args.stop_time, log=sys.stderr, flavour=args.fmus, plant=args.plant)
    bench = scenario_mod.load("bench")
    stop = bench.stop_time if args.stop_time is None else min(args.stop_time, bench.stop_time)
    card, _ = scorecard.collect(bench, data.runs["bench"], stop, out / "robustness",
                                args.samples, args.seed, flavour=args.fmus, log=sys.stderr,
                                actuator=actuator_mod.Actuator(plant=args.plant),
                                square=data.runs["square"],
                                worst_dir=None if args.no_worst else out / "worst")
    records = {n: searches.tuning_record(PRESET_DIR / f"{n}.toml")
               for n in report.verdict_presets()}
    page = report.write(out, data, command=cmd,
                        scorecard_html=scorecard.html_section(card, args.samples, args.seed),
                        log=sys.stderr, records=searches.verdict_rows(records, bench.step))
    print(f"wrote {page}")
    return 0
