"""Options and output shared by the study commands (sweep, montecarlo)."""

import sys
from pathlib import Path

from ..engine.master import ALGORITHMS
from ..setup import actuator as actuator_mod, flavours
from ..setup.system import CONTROLLERS, controller_arg
from ..studies import report as study_report, study as study_mod


def add_arguments(p):
    p.add_argument("scenario", help="scenario name or .toml file")
    p.add_argument("--controller", action="append", default=None, type=controller_arg,
                   help="controller preset to run on every sample (repeatable: several "
                   "controllers on the same samples give a paired comparison; default: ftac; "
                   "Dask workers know the presets in cosim/presets/, not other .toml files)")
    actuator_mod.add_arguments(p)
    p.add_argument("--stop-time", type=float, default=None, help="s (default: scenario's)")
    p.add_argument("--step", type=float, default=None, help="communication step in s")
    p.add_argument("--algorithm", default="gauss-seidel", choices=ALGORITHMS)
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE",
                   help="fixed parameter override for every run (repeatable)")
    p.add_argument("--system", default=None, help="system description TOML (default: built-in)")
    flavours.add_argument(p)
    p.add_argument("--workers", type=int, default=None,
                   help=f"local worker processes (default: cores = {study_mod.default_workers()})")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 "
                   "(workers need this project installed)")
    p.add_argument("--spec-settle", type=float, default=study_report.SPEC_SETTLE,
                   help="spec: worst settling time in s (default %(default)s)")
    p.add_argument("--spec-overshoot", type=float, default=study_report.SPEC_OVERSHOOT,
                   help="spec: worst overshoot in m (default %(default)s)")
    p.add_argument("--out", default=None, help="study folder, rerun to resume (default: "
                   "results/COMMAND-SCENARIO)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def execute_and_report(study, args, title, best=0):
    out = Path(args.out or f"results/{study.kind}-{study.scenario.name}"
                                f"{study.actuator.suffix()}")
    for name in study.skipped:
        print(f"note: {name} not sampled: scenario {study.scenario.name} has no such field",
              file=sys.stderr)
    try:
        table = study_mod.execute(study, out, workers=args.workers, scheduler=args.scheduler,
                                  progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"\ninterrupted; finished runs are kept in {out}: rerun the same command to "
              "resume", file=sys.stderr)
        return 130
    md = study_report.write(table, out, study.parameters, title, args.spec_settle,
                            args.spec_overshoot, best=best)
    if not args.quiet:
        print(md)
        print(f"results: {out / 'results.parquet'} (+ .csv), summary: {out / 'summary.md'}, "
              f"plots: {out / 'histograms.png'}, {out / 'sensitivity.png'}")
    return 0
