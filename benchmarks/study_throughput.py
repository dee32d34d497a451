"""Study throughput on a LocalCluster with 1 and with 2 (or --workers ...)
worker processes, with the Python and/or native FMUs (--fmus), and with one
run a Dask task against batches (--batch: the most runs a task carries; 0:
the default, about cosim.studies.batching.BATCH_SECONDS of work), measured
side by side on the same samples.

    python benchmarks/study_throughput.py --fmus native --samples 400 --stop-time 6
    python benchmarks/study_throughput.py --fmus python native --workers 2 --batch 1 0

Prints runs per second with the cluster start-up excluded (and shown apart),
the speed-up against the first row, the stepping limit of the same run
(cosim.studies.throughput.stepping_seconds: one over the stepping time of the
nominal run, native only) and each row's share of it, and checks that every
row gives the same table. On a shared machine wall-clock rates move with the
load: the workers' and this process's CPU seconds give runs per CPU second
too, which the load disturbs far less (and their inverse, the CPU
milliseconds a run: the run itself, Dask's handling of its task and this
process's collection of its row). The rows are measured in turn, so
compare ratios of one invocation, not figures of two.
"""

import argparse
import tempfile
import time

import pandas as pd
from distributed import Client

from cosim.studies.study import execute, local_cluster
from cosim.studies.throughput import mc_study, stepping_seconds


def _cpu():
    return time.process_time()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stop-time", type=float, default=6.0)
    ap.add_argument("--controller", default="ftac")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--fmus", nargs="+", default=["native"], choices=["python", "native"],
                    help="FMU flavours to measure (default: native)")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 0],
                    help="most runs a task (default: 1 and 0, the default batches)")
    args = ap.parse_args(argv)
    results, tables = [], []
    rows = [(f, w, b) for f in args.fmus for w in args.workers for b in args.batch]
    for flavour, w, batch in rows:
        study = mc_study(args.samples, args.seed, args.stop_time, flavour, args.controller)
        t0 = time.perf_counter()
        with local_cluster(w) as cluster, Client(cluster) as client:
            startup = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as out:
                cpu0, own0 = client.run(_cpu), time.process_time()
                t1 = time.perf_counter()
                table = execute(study, out, client=client, progress=False, batch=batch or None)
                wall = time.perf_counter() - t1
                cpu1, own1 = client.run(_cpu), time.process_time()
        cpu = sum(cpu1[k] - cpu0[k] for k in cpu1) + own1 - own0
        tables.append(table.drop(columns=["wall_time"]))
        results.append((flavour, w, batch, startup, len(table) / wall, len(table) / cpu))
    limit = None
    if "native" in args.fmus:
        limit = 1.0 / stepping_seconds(mc_study(2, args.seed, args.stop_time, "native",
                                                args.controller))[0]
    base = results[0][4]
    print(f"{args.samples} samples of bench, stop {args.stop_time:g} s, controller "
          f"{args.controller}" + (f"; stepping limit (native) {limit:.1f} runs/s" if limit
                                  else ""))
    print(f"{'FMUs':>6} {'workers':>7} {'batch':>5} {'start-up [s]':>12} {'runs/s':>8} "
          f"{'speed-up':>8} {'of limit':>8} {'runs/CPU s':>10} {'CPU ms/run':>10}")
    for flavour, w, batch, startup, rate, per_cpu in results:
        share = f"{rate / limit:8.3f}" if limit and flavour == "native" else f"{'':8}"
        print(f"{flavour:>6} {w:7d} {batch or 'auto':>5} {startup:12.2f} {rate:8.2f} "
              f"{rate / base:8.2f} {share} {per_cpu:10.1f} {1e3 / per_cpu:10.2f}")
    for t in tables[1:]:
        pd.testing.assert_frame_equal(tables[0], t)
    print("tables identical across rows (workers, flavours, batches): yes")


if __name__ == "__main__":
    main()
