"""cosim report: the paper-vs-measured results page (one self-contained HTML)."""

import shlex
import sys

from ..analysis import report
from ..analysis.runs import check_out_dir
from ..setup import flavours


def add_parser(sub):
    p = sub.add_parser("report", description="Run every controller on slope, square and bench, the beta "
                       "and s1 sweeps, and write OUT/report.html (figures embedded; PNG and SVG "
                       "copies in OUT/figures) with metrics and the paper's claims vs measured.")
    p.add_argument("--out", default="results/report", help="output folder (default: %(default)s)")
    p.add_argument("--stop-time", type=float, default=None,
                   help="cap every run at this many seconds (for quick checks; the claims "
                   "then cover less)")
    flavours.add_argument(p)


def run(args):
    cmd = "cosim report" + (f" --stop-time {args.stop_time:g}" if args.stop_time else "") \
        + (f" --fmus {args.fmus}" if args.fmus else "") + (f" --out {shlex.quote(args.out)}")
    check_out_dir(args.out)
    page = report.write(args.out, args.stop_time, command=cmd, log=sys.stderr, flavour=args.fmus)
    print(f"wrote {page}")
    return 0
