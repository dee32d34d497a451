"""Study throughput on a LocalCluster with 1 and with 2 (or --workers ...)
worker processes, measured side by side on the same samples.

    python benchmarks/study_throughput.py --samples 12 --stop-time 6.5

Prints runs per second with the cluster start-up excluded (and shown apart),
the speed-up against the first worker count, and checks that every worker
count gives the same table.
"""

import argparse
import tempfile
import time

import pandas as pd
from distributed import Client

from cosim.setup import scenario as scenario_mod
from cosim.studies import sampling
from cosim.studies.study import Study, execute, local_cluster, nominal_values


def make_study(scenario, n, seed, stop_time, controller):
    scen = scenario_mod.load(scenario)
    entries = sampling.load_uncertainty()
    dists, _ = sampling.resolve(entries, nominal_values(list(entries), scen, [controller]))
    return Study("montecarlo", scen, [controller], sampling.draw(dists, n, seed),
                 {"seed": seed, "distributions": [d.describe() for d in dists]},
                 stop_time=stop_time)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="bench")
    ap.add_argument("--samples", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stop-time", type=float, default=6.5)
    ap.add_argument("--controller", default="ftac")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    study = make_study(args.scenario, args.samples, args.seed, args.stop_time, args.controller)
    results, tables = [], []
    for w in args.workers:
        t0 = time.perf_counter()
        with local_cluster(w) as cluster, Client(cluster) as client:
            startup = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as out:
                t1 = time.perf_counter()
                table = execute(study, out, client=client, progress=False)
                wall = time.perf_counter() - t1
        tables.append(table.drop(columns=["wall_time"]))
        results.append((w, startup, wall, len(table) / wall, table["wall_time"].mean()))
    base = results[0][3]
    print(f"{args.samples} samples of {args.scenario}, stop {args.stop_time:g} s, "
          f"controller {args.controller}")
    print(f"{'workers':>7} {'start-up [s]':>12} {'study [s]':>9} {'runs/s':>7} "
          f"{'speed-up':>8} {'mean run [s]':>12}")
    for w, startup, wall, rate, mean_run in results:
        print(f"{w:7d} {startup:12.2f} {wall:9.2f} {rate:7.3f} {rate / base:8.2f} "
              f"{mean_run:12.2f}")
    for t in tables[1:]:
        pd.testing.assert_frame_equal(tables[0], t)
    print("tables identical across worker counts: yes")


if __name__ == "__main__":
    main()
