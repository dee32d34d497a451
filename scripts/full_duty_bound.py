"""A lower bound on the settling time of each Monte Carlo variant: how long the
plant itself needs to carry the fork from gear 1 into the 2 % band of gear 2
at full duty (u = +1 from rest, no controller). No law with |u| <= 1 settles
sooner, as the fork must at least get into the band.

    python scripts/full_duty_bound.py STUDY_DIR [--spec 0.25]

STUDY_DIR is a `cosim montecarlo` folder of a scenario that shifts up from
gear 1 first (e.g. bench); the plant of each sample is rebuilt from
study.json (actuator loads, scenario parameters, --set) and the sample's
values. Prints, for the runs slower than --spec, their settling time and the
bound, and how many variants have a bound above the spec.
"""

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from shiftact.plant import REAL_LOADS, ActuatorPlant

GEAR_1, GEAR_2 = 0.0164, 0.0466


def bound(params, step=1e-3, limit=1.0):
    """Seconds at full duty until the fork is within 2 % of the shift of gear 2."""
    plant = ActuatorPlant(dict(params, x0=GEAR_1))
    band = GEAR_2 - 0.02 * (GEAR_2 - GEAR_1)
    for k in range(1, round(limit / step) + 1):
        plant.step(1.0, 0.0, step)
        if plant.outputs()["x_fork"] >= band:
            return k * step
    return float("inf")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--spec", type=float, default=0.25, help="settling spec in s")
    args = ap.parse_args(argv)
    ident = json.loads((args.study / "study.json").read_text())
    settings = ident["settings"]
    base = dict(REAL_LOADS if settings.get("actuator", {}).get("loads") == "real" else {},
                **ident["scenario"].get("parameters", {}).get("plant", {}),
                **settings["overrides"].get("plant", {}))
    table = pd.read_parquet(args.study / "results.parquet")
    names = [c for c in table.columns if c.startswith("plant.")]
    bounds = {}
    for sample, row in table.drop_duplicates("sample").set_index("sample").iterrows():
        params = dict(base, **{n[len("plant."):]: float(row[n]) for n in names})
        bounds[sample] = bound(params)
    table["full_duty_bound"] = table["sample"].map(bounds)
    slow = table[table["settling_time_max"] > args.spec]
    print(f"{len(table)} runs; {len(slow)} settle slower than {args.spec:g} s; "
          f"{sum(b > args.spec for b in bounds.values())} of {len(bounds)} variants cannot "
          f"reach the band within {args.spec:g} s even at full duty")
    for _, r in slow.sort_values("settling_time_max").iterrows():
        print(f"  sample {int(r['sample']):4d} {r['controller']}: settles in "
              f"{r['settling_time_max']:.3f} s, full-duty bound {r['full_duty_bound']:.3f} s")
    print(f"bound p50 / max over the variants: {pd.Series(bounds).median():.3f} / "
          f"{max(bounds.values()):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
