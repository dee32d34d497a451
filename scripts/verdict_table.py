"""The README verdict's table: one bench shift of each law on the real actuator,
from the scorecard of one `cosim compare` (COMMAND), and the worst over the
plant variants and corners each was tuned on, from its preset's [tuning]
record; laws as columns, the time-optimal bound within the same limits as the
last, the best law of each row in bold (a settling row: every law no other law
is faster than by more than two communication steps and the seed spreads). README.md
quotes it (python scripts/refresh_docs.py rewrites it there, after a re-tune:
the lead's one command).

    python scripts/verdict_table.py

Figures are rounded half up from the printed digits (the scorecard's, the
record's repr), so the table says what they say at a reader's precision.
"""

import argparse
import re
import shlex
import subprocess
import sys
import tempfile
from decimal import ROUND_HALF_UP, Decimal

from cosim.setup.registry import PRESET_DIR
from cosim.studies.tuning.searches import seed_spread, tuning_record

# the laws the verdict compares, as the README names them: each -real preset was tuned on
# the iron-core catalogue real actuator with position sensing, the plant COMMAND runs
LAWS = (("ftac-tuned-real", "FTAC"), ("adaptive-tuned-real", "conventional adaptive"),
        ("pid-tuned-real", "PID"), ("cascade-tuned-real", "cascade"))
COMMAND = ("cosim compare bench --plant catalogue --loads real --sensing position --fmus native "
           f"--controllers {','.join(p for p, _ in LAWS)} --no-worst --samples 0")
BOUND = "time-optimal bound within limits"   # its row in the first table, a column here
STEP = 0.001   # s, the communication step: settling within two of them ties
# (row label, source, column, scale to the unit shown, unit, places or significant digits):
# "nominal" is COMMAND's scorecard (the bound's figure from its first table), "worst" the
# preset's [tuning] record: the largest over the variants and corners it was tuned on, with
# and without one step of delay (tests/test_presets.py replays it)
ROWS = (("settling time (2 %)", "nominal", "settling_mean", 1, "s", ("places", 3)),
        ("worst tuning variant: settling", "worst", "settling_max_ideal", 1, "s", ("places", 3)),
        ("sleeve speed at engagement", "nominal", "engage_speed_max", 1, "m/s", ("places", 3)),
        ("peak axial force", "nominal", "peak_force_max", Decimal("0.001"), "kN", ("places", 2)),
        ("worst tuning variant: peak force", "worst", "peak_force_max", Decimal("0.001"), "kN",
         ("places", 2)),
        ("energy per shift", "nominal", "energy_mean", 1, "J", ("places", 1)))
SETTLING = {"settling_mean", "settling_max_ideal"}   # ranked with the tie rule


def tables(output):
    """[{first cell: {column: printed figure}}] of the output's Markdown tables."""
    out = []
    for block in re.findall(r"(?:^\|.*\n?)+", output, re.M):
        lines = block.splitlines()
        names = [c.strip().split(" [")[0] for c in lines[0].strip().strip("|").split("|")]
        rows = ([c.strip() for c in line.strip().strip("|").split("|")] for line in lines[2:])
        out.append({row[0]: dict(zip(names, row, strict=True)) for row in rows})
    return out


def rounded(figure, scale, precision):
    """The printed ``figure`` times ``scale``, rounded half up as ``precision`` says."""
    x = Decimal(figure) * Decimal(scale)
    kind, n = precision
    if kind == "digits":                      # significant digits
        n = n - 1 - x.adjusted()
    return x.quantize(Decimal(1).scaleb(-n), rounding=ROUND_HALF_UP)


def best_cells(column, figures, records):
    """The indices of the laws bold in a row: the lowest; on a settling row every law
    no other law beats (a law is slower only by a gap beyond both two communication
    steps and the larger of the two laws' seed spreads, cosim.studies.tuning.searches.tied)."""
    if column not in SETTLING:
        return {i for i, f in enumerate(figures) if f == min(figures)}

    def beats(j, i):   # (on the printed decimals: a gap of exactly two steps ties)
        margin = max(2 * STEP, seed_spread(records[i]), seed_spread(records[j]))
        return float(figures[i] - figures[j]) > margin + 1e-12
    return {i for i in range(len(figures)) if not any(beats(j, i) for j in range(len(figures)))}


def table(cards, bound, records):
    """The verdict's table: the laws and the bound within limits as columns."""
    lines = ["| | " + " | ".join(label for _, label in LAWS) + " | bound within limits |",
             "|---|" + "---|" * (len(LAWS) + 1)]
    for label, source, column, scale, unit, precision in ROWS:
        if source == "nominal":
            printed = [cards[preset][column] for preset, _ in LAWS]
            limit = bound.get(column, "n/a")
        else:
            printed = [repr(float(records[i][column])) for i in range(len(LAWS))]
            limit = "n/a"
        figures = [rounded(f, scale, precision) for f in printed]
        bold = best_cells(column, figures, records)
        cells = [f"**{f} {unit}**" if i in bold else f"{f} {unit}" for i, f in enumerate(figures)]
        cells.append("-" if limit == "n/a" else f"{rounded(limit, scale, precision)} {unit}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def records():
    """The [tuning] record of each law's preset, in LAWS order."""
    return [tuning_record(PRESET_DIR / f"{preset}.toml") for preset, _ in LAWS]


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    print(f"running {COMMAND} ...", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as scratch:   # its results/ folder is thrown away
        proc = subprocess.run([sys.executable, "-m", "cosim", *shlex.split(COMMAND)[1:]],
                              capture_output=True, text=True, cwd=scratch, timeout=3600)
    if proc.returncode != 0:
        print(proc.stderr, file=sys.stderr)
        return proc.returncode
    found = tables(proc.stdout)
    print(table(found[1], found[0][BOUND], records()), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
