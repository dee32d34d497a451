"""The synchroniser's drag in cold oil: the bench's first two shifts (up into gear 2,
then down into gear 1) with the default FTAC preset on the catalogue motor and the
real loads (native FMUs) at oil temperatures from -40 to 80 degC, once with the
default exponent of the viscosity ratio and once with Palmgren's 2/3. Prints two
Markdown tables, which docs/model.md quotes (python scripts/refresh_docs.py
rewrites them there).

    python scripts/oil_drag_study.py

Each row is one 12 s run: the drag T_drag (nu(T_oil)/nu(T_oil_ref))^drag_exp, each
shift's 2 % settling time ("stalls": never settled, the ring did not index), the
downshift's cone work W_sync and electrical energy, and the clashes of both shifts.
A stalled downshift's W_sync is starred: the model has no absolute input-shaft speed,
so its speed difference and cone work grow on past the shaft's standstill.
"""

import argparse
import math
import sys

from cosim.analysis.runs import run_scenario
from cosim.setup.actuator import Actuator
from shiftact import loads
from shiftact.plant import INTERFACE, SYNC_LOADS

TEMPERATURES = (-40.0, -20.0, 0.0, 20.0, 40.0, 80.0)   # degC
EXPONENTS = (INTERFACE.parameters({})["drag_exp"], 2.0 / 3.0)
STOP = 12.0          # s: the upshift at 5 s and the downshift at 10 s
HEADER = ("| T_oil [degC] | drag [N m] | upshift settles [s] | downshift settles [s] "
          "| downshift W_sync [J] | downshift energy [J] | clashes |\n"
          "|---|---|---|---|---|---|---|")


def _settle(t):
    return "stalls" if math.isnan(t) else f"{t:.3f}"


def row(T_oil, drag_exp):
    """One run's row of the table."""
    start = INTERFACE.parameters({})
    drag = SYNC_LOADS["T_drag"] * loads.oil_drag_factor(
        start["oil_nu_hot"], start["oil_nu_cold"], T_oil, start["T_oil_ref"], drag_exp)
    result, frame, summary, _ = run_scenario(
        "bench", stop_time=STOP, overrides={"plant": {"T_oil": T_oil, "drag_exp": drag_exp}},
        flavour="native", actuator=Actuator(loads="real", plant="catalogue"))
    if result.status != "ok":
        raise SystemExit(f"T_oil = {T_oil} degC: the run ended {result.status}")
    up, down = summary["steps"]
    stalled = "*" if math.isnan(down["settling_time"]) else ""   # past the shaft's standstill
    return (f"| {T_oil:.0f} | {drag:.3g} | {_settle(up['settling_time'])} | "
            f"{_settle(down['settling_time'])} | {down['sync_work']:.1f}{stalled} | "
            f"{down['energy']:.2f} | {frame['plant.clashes'].iloc[-1]:.0f} |")


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    for n, drag_exp in enumerate(EXPONENTS):
        print(f"{'' if n == 0 else chr(10)}drag_exp = {drag_exp:.3g}:\n")
        print(HEADER)
        for T_oil in TEMPERATURES:
            print(f"measuring T_oil = {T_oil} degC, drag_exp = {drag_exp:.3g} ...",
                  file=sys.stderr, flush=True)
            print(row(T_oil, drag_exp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
