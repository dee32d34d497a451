"""The catalogue plant's cost against the paper plant's: `cosim run bench
--plant catalogue --loads real` beside `--plant paper`, timed side by side
(alternating, best of --reps), and the plant's internal Dormand-Prince steps per
1 ms communication step, counted by replaying each run's recorded duty and
disturbance through the Python plant (the last column: how far the replayed
positions came from the recorded ones, so how closely the counts are those of
the run itself).

    python benchmarks/plant_stiffness.py --reps 3 --fmus native

Prints wall time per run and the ratio to the paper plant, then the internal
steps per ms over the whole run, during the shifts (|v| > 1 mm/s) and while
holding.
"""

import argparse
import time

import numpy as np

from cosim.analysis.runs import run_scenario
from cosim.setup.actuator import PLANTS, Actuator
from shiftact import plant as plant_mod

H = 1e-3


def timed_runs(args):
    """{plant: (best wall seconds, last run's frame, its plant parameters)}."""
    out = {}
    for _ in range(args.reps):
        for name in PLANTS:   # alternating: both plants see the same machine load
            actuator = Actuator(args.sensing, "real", plant=name)
            t0 = time.perf_counter()
            result, frame, _, _ = run_scenario(args.scenario, args.controller,
                                               stop_time=args.stop_time, flavour=args.fmus,
                                               actuator=actuator)
            wall = time.perf_counter() - t0
            best = min(wall, out[name][0]) if name in out else wall
            out[name] = (best, frame, result.parameters["plant"])
    return out


def internal_steps(frame, params):
    """Internal steps of each communication step, replaying the held u and F_dist."""
    counts = []
    original = plant_mod._internal_step

    def counting(steps, h, t, h_try):
        counts[-1] += 1
        return original(steps, h, t, h_try)

    plant_mod._internal_step = counting
    try:
        p = plant_mod.ActuatorPlant(params)
        u = frame["controller.u"].to_numpy()
        F = frame["disturbance.F"].to_numpy() if "disturbance.F" in frame else np.zeros(len(u))
        xs = []
        for k in range(len(frame) - 1):
            counts.append(0)
            p.step(float(u[k]), float(F[k]), H)
            xs.append(p.x)
    finally:
        plant_mod._internal_step = original
    drift = float(np.max(np.abs(np.array(xs) - frame["plant.x"].to_numpy()[1:])))
    return np.array(counts), drift


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="bench")
    ap.add_argument("--controller", default="ftac")
    ap.add_argument("--sensing", default="ideal", choices=["ideal", "position"])
    ap.add_argument("--stop-time", type=float, default=None)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--fmus", default="native", choices=["python", "native"])
    args = ap.parse_args(argv)
    runs = timed_runs(args)
    base = runs["paper"][0]
    print(f"cosim run {args.scenario} --controller {args.controller} --loads real "
          f"--sensing {args.sensing} --fmus {args.fmus}, best of {args.reps}")
    print(f"{'plant':10s} {'wall s':>8s} {'x paper':>8s} {'steps/ms':>9s} {'shifting':>9s} "
          f"{'holding':>8s} {'max':>5s} {'replay |dx| m':>14s}")
    for name, (wall, frame, params) in runs.items():
        counts, drift = internal_steps(frame, params)
        moving = np.abs(frame["plant.v"].to_numpy()[1:]) > 1e-3
        print(f"{name:10s} {wall:8.2f} {wall / base:8.2f} {counts.mean():9.2f} "
              f"{counts[moving].mean():9.2f} {counts[~moving].mean():8.2f} "
              f"{counts.max():5d} {drift:14.1e}")


if __name__ == "__main__":
    main()
