"""cosim bench: stepping cost of our master vs libcosim vs the bare model code."""

import json
import sys

from ..analysis import bench
from ..errors import UsageError
from ..studies import throughput
from . import _options as opt


def add_parser(sub):
    p = sub.add_parser("bench", description=bench.__doc__.split("\n\n")[1])
    p.add_argument("--reps", type=int, default=5, help="repetitions (default: 5)")
    opt.add_stop_time(p, help="simulated seconds (default: the scenario's 25 s)")
    p.add_argument("--short", action="store_true",
                   help=f"CI mode: {bench.SHORT_STOP:g} s simulated, 1 repetition")
    p.add_argument("--no-libcosim", action="store_true", help="skip (b) and (f)")
    opt.add_fmus(p, default="both", choices=bench.FLAVOURS, help=(
        "which FMUs: python ((a)-(c)), native ((d)-(h)) or both side by side (default)"))
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--studies", action="store_true", help=(
        "measure study throughput instead (cosim.studies.throughput): Monte Carlo runs/s of "
        "the 6 s bench on one native worker at the margin, the stepping limit of the same run, "
        "tune trials/s, and their ratios"))
    p.add_argument("--mc-samples", type=int, nargs=2, default=None, metavar=("FEW", "MANY"),
                   help="--studies: the two Monte Carlo sizes (default "
                   f"{throughput.FEW} {throughput.MANY})")
    p.add_argument("--tune-budgets", type=int, nargs=2, default=None, metavar=("FEW", "MANY"),
                   help="--studies: the two tuning budgets (default "
                   f"{throughput.TUNE_FEW} {throughput.TUNE_MANY}; 0 0: no tuning)")


def run(args):
    if args.reps < 1:
        raise UsageError(f"--reps must be at least 1, got {args.reps}")
    if args.studies:
        return _studies(args)
    reps, stop = (1, bench.SHORT_STOP) if args.short else (args.reps, args.stop_time)
    tty = sys.stderr.isatty()
    report = bench.benchmark(reps, stop, with_libcosim=not args.no_libcosim, fmus=args.fmus,
                             progress=(lambda m: print(f"\r  {m:50}", end="", file=sys.stderr,
                                                       flush=True)) if tty else None)
    if tty:
        print("\r" + " " * 54 + "\r", end="", file=sys.stderr, flush=True)
    print(json.dumps(report, indent=2) if args.json else bench.format_report(report))
    return 0


def _studies(args):
    few, many = args.mc_samples or (throughput.FEW, throughput.MANY)
    if not 1 <= few < many:
        raise UsageError(f"--mc-samples needs 1 <= FEW < MANY, got {few} {many}")
    tune = args.tune_budgets or (throughput.TUNE_FEW, throughput.TUNE_MANY)
    if tune != [0, 0] and not 1 <= tune[0] < tune[1]:
        raise UsageError(f"--tune-budgets needs 1 <= FEW < MANY (or 0 0), got {tune[0]} "
                         f"{tune[1]}")
    report = throughput.measure(few, many, tuple(tune) if tune[1] else None,
                                progress=lambda m: print(f"  {m} ...", file=sys.stderr,
                                                         flush=True),
                                tune_command=_tune_command)
    print(json.dumps(report, indent=2) if args.json else throughput.format_report(report))
    return 0


def _tune_command(argv):
    """``cosim tune ARGV`` in this process (cosim bench --studies times it)."""
    import argparse

    from . import tune
    sub = argparse.ArgumentParser(prog="cosim").add_subparsers(dest="command")
    tune.add_parser(sub)
    return tune.run(sub.choices["tune"].parse_args(argv))
