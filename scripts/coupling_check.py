"""Every shipped controller preset on its own nominal plant under Jacobi
coupling (one step of delay, as libcosim couples), judged by its own tuning
limits (cosim.studies.coupling). Prints one Markdown row per preset; exit 1
when one fails.

    python scripts/coupling_check.py [--presets a,b] [--out DIR] [--fmus native]
                                     [--real-loads] [--exit-zero]

``--real-loads`` judges the controllers' defaults (never tuned, offered on the
real loads too) on the paper plant's real loads, with exact state and with
position sensing, by the same limits; ``--exit-zero`` prints the verdicts and
exits 0 (for a page that quotes the table, scripts/refresh_docs.py).

The runs are resumable studies under --out (default results/coupling), one
folder per preset; a rerun reuses the runs that finished.
"""

import argparse
import sys
from pathlib import Path

from cosim.setup.actuator import Actuator
from cosim.setup.registry import registry
from cosim.studies import coupling
from cosim.studies.study import dask_client

# the real loads the controllers' defaults are offered on (docs/cli.md, docs/cascade.md)
REAL_LOADS = (Actuator(loads="real"), Actuator(sensing="position", loads="real"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", default=None,
                    help="comma-separated presets (default: every registered one)")
    ap.add_argument("--out", type=Path, default=Path("results/coupling"))
    ap.add_argument("--fmus", default="native", choices=("python", "native"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--stop-time", type=float, default=None,
                    help="cap each run (default: the tuning record's, else the scenario's)")
    ap.add_argument("--real-loads", action="store_true",
                    help="the controllers' defaults on the paper plant's real loads, exact "
                    "state and position sensing")
    ap.add_argument("--exit-zero", action="store_true", help="exit 0 whatever the verdicts")
    args = ap.parse_args(argv)
    reg = registry()
    if args.real_loads:
        names = args.presets.split(",") if args.presets else [m.base for m in reg.controllers()]
        cases = [(n, a) for n in names for a in REAL_LOADS]
    else:
        cases = [(n, None) for n in (args.presets.split(",") if args.presets else reg.presets)]
    results = []
    with dask_client(args.workers, None) as client:   # one cluster for every check
        for name, actuator in cases:
            print(f"checking {name} ...", file=sys.stderr, flush=True)
            results.append(coupling.check(name, args.out, stop_time=args.stop_time,
                                          flavour=args.fmus, actuator=actuator, client=client))
    print(coupling.table(results))
    return 0 if args.exit_zero or all(r["passed"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
