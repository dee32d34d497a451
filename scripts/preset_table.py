"""The table docs/tuning.md quotes of a shipped set of tuned presets: per law
its gains and what its preset's [tuning] record says of the search, read from
the preset files (no simulation: tests/test_presets.py shows the records come
back when the gains are run again).

    python scripts/preset_table.py {tuned,tuned-real}

Columns: the gains (4 significant digits, SI), the mean settling over the
tuning variants (the objective) with the worst variant's and the mean with one
step of delay, each search's best (ms) and the spread across them, the
feasible trials of each search's finished ones, how the searches stopped and
how many better trials the nominal plant's check rejected.
"""

import argparse
import math
import sys

from cosim.setup.registry import PRESET_DIR, registry
from cosim.studies.tuning.searches import seed_spread, tuning_record


def _ms(value):
    return "n/a" if not math.isfinite(value) else f"{value * 1e3:.2f}"


def row(name):
    preset = registry().presets[name]
    rec = tuning_record(PRESET_DIR / f"{name}.toml")
    gains = ", ".join(f"{k} = {v:.4g}" for k, v in preset.parameters.items())
    searches = " / ".join(_ms(b) for b in rec["seed_best"])
    feasible = " / ".join(f"{f} of {t}" for f, t in zip(rec["seed_feasible"], rec["seed_trials"],
                                                       strict=True))
    stops = sorted(set(rec["seed_stopped"]))
    stopped = rec["stopped"] if len(stops) == 1 else ", ".join(
        f"{s} {rec['seed_stopped'].count(s)}" for s in stops)
    return (f"| `{name}` | {gains} | {_ms(rec['settling_mean'])} "
            f"({_ms(rec['settling_max_ideal'])}; {_ms(rec['settling_mean_delay'])}) "
            f"| {searches} ({_ms(seed_spread(rec))}) | {feasible} | {stopped} "
            f"| {rec.get('nominal_rejected', 0)} |")


def table(suffix):
    names = registry().preset_sets(suffix)
    if not names:
        raise SystemExit(f"no presets *{suffix}")
    head = ("| preset | gains | mean settling [ms] over the variants (worst; with delay) "
            "| best of each search [ms] (spread) | feasible trials per search | stopped "
            "| rejected on the nominal plant |")
    return "\n".join([head, "|" + "---|" * 7, *(row(n) for n in names)]) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("set", choices=["tuned", "tuned-real"],
                        help="the presets <law>-tuned or <law>-tuned-real")
    print(table("-" + parser.parse_args(argv).set), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
