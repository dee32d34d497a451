"""Soak test (a script, not in CI): one hour of simulated time (3.6 M steps at
1 ms) of the bench gear-shift cycle, results streamed to CSV in chunks, the
resident memory sampled at every chunk. Prints the memory trend and exits 1 if
the memory after warm-up grows by more than --max-growth MiB.

    python scripts/soak.py [--stop-time 3600] [--out results/soak]
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.engine.recording import Recorder, publish, write_sidecar  # noqa: E402
from cosim.setup.experiment import prepare  # noqa: E402


def rss_mib():
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    import os
    return pages * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


class SampledRecorder(Recorder):
    """A streaming recorder that notes (simulated time, RSS) at each chunk."""

    def __init__(self, *args, stop_time, **kwargs):
        super().__init__(*args, **kwargs)
        self.samples = []
        self.stop_time = stop_time
        self.t_wall = time.perf_counter()

    def flush(self):
        t = self._pending[-1][0] if self._pending else None
        super().flush()
        if t is not None:
            self.samples.append((t, rss_mib()))
            if len(self.samples) % 20 == 0:
                rate = t / (time.perf_counter() - self.t_wall)
                print(f"  t = {t:7.0f} s of {self.stop_time:.0f} s"
                      f"  RSS {self.samples[-1][1]:7.1f} MiB"
                      f"  ({rate:.2f} s simulated per s)", file=sys.stderr, flush=True)


def trend(samples, warmup):
    """Least-squares slope of RSS over simulated time after ``warmup`` [MiB per hour]."""
    pts = [(t, m) for t, m in samples if t >= warmup]
    if len(pts) < 2:
        return float("nan")
    n = len(pts)
    mt = sum(t for t, _ in pts) / n
    mm = sum(m for _, m in pts) / n
    num = sum((t - mt) * (m - mm) for t, m in pts)
    den = sum((t - mt) ** 2 for t, _ in pts)
    return num / den * 3600.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="bench")
    ap.add_argument("--stop-time", type=float, default=3600.0, help="s (default 3600)")
    ap.add_argument("--out", type=Path, default=Path("results/soak"))
    ap.add_argument("--chunk", type=int, default=5000, help="rows per CSV write")
    ap.add_argument("--max-growth", type=float, default=5.0,
                    help="MiB allowed between the end of warm-up (10 %%) and the end")
    args = ap.parse_args(argv)

    exp = prepare(args.scenario, "ftac", stop_time=args.stop_time)
    scen = exp.scenario
    sim = exp.simulation()
    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / f"{scen.name}.csv"
    rec = SampledRecorder(sim.columns, csv, keep=False, chunk=args.chunk,
                          stop_time=args.stop_time)
    print(f"soak: {args.stop_time:.0f} s of '{scen.name}' at {scen.step * 1e3:g} ms -> {csv}",
          file=sys.stderr)
    try:
        result = sim.run(args.stop_time, scen.step, [rec])
    finally:
        rec.close()
        sim.close()
    publish(csv)
    warmup = 0.1 * args.stop_time
    after = [m for t, m in rec.samples if t >= warmup]
    growth = after[-1] - after[0] if after else float("nan")
    report = {"status": result.status, "reason": result.reason, "steps": result.steps_done,
              "wall_s": round(result.wall_time, 1), "rows": rec.rows,
              "csv_bytes": csv.stat().st_size, "rss_start_mib": round(rec.samples[0][1], 1),
              "rss_after_warmup_mib": round(after[0], 1) if after else None,
              "rss_end_mib": round(rec.samples[-1][1], 1),
              "growth_after_warmup_mib": round(growth, 2),
              "trend_mib_per_simulated_hour": round(trend(rec.samples, warmup), 3)}
    write_sidecar(args.out / f"{scen.name}.json", result, scenario=scen.name, soak=report,
                  rss_samples=[[t, round(m, 2)] for t, m in rec.samples])
    publish(args.out / f"{scen.name}.json")
    print(json.dumps(report, indent=2))
    ok = result.status == "ok" and growth <= args.max_growth
    print(f"soak: {'PASS' if ok else 'FAIL'}: memory growth after warm-up {growth:.2f} MiB "
          f"(limit {args.max_growth:g} MiB)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
