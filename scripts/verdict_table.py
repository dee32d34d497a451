"""The README verdict's table: one bench shift of each law on the real actuator,
from the scorecard of one `cosim compare` (COMMAND), laws as columns, the best
of each row in bold. README.md quotes it (python scripts/refresh_docs.py
rewrites it there, after a re-tune: the lead's one command).

    python scripts/verdict_table.py

Figures are rounded half up from the scorecard's printed digits, so the table
says what the scorecard says at a reader's precision.
"""

import argparse
import re
import shlex
import subprocess
import sys
import tempfile
from decimal import ROUND_HALF_UP, Decimal

# the laws the verdict compares, as the README names them: each -real preset was tuned on
# the iron-core catalogue real actuator with position sensing, the plant COMMAND runs
LAWS = (("ftac-tuned-real", "FTAC"), ("adaptive-tuned-real", "conventional adaptive"),
        ("pid-tuned-real", "PID"), ("cascade-tuned-real", "cascade"))
COMMAND = ("cosim compare bench --plant catalogue --loads real --sensing position --fmus native "
           f"--controllers {','.join(p for p, _ in LAWS)} --no-worst --samples 0")
# (row label, scorecard column, scale to the unit shown, unit, places or significant digits)
ROWS = (("settling time (2 %)", "settling_mean", 1, "s", ("places", 3)),
        ("sleeve speed at engagement", "engage_speed_max", 1, "m/s", ("places", 3)),
        ("peak axial force", "peak_force_max", Decimal("0.001"), "kN", ("places", 2)),
        ("energy per shift", "energy_mean", 1, "J", ("places", 1)),
        ("offset under a 100 N load", "load_offset", 1, "mm", ("digits", 2)))


def scorecard(output):
    """{preset: {column: printed figure}} of the scorecard, the output's second table."""
    tables = re.findall(r"(?:^\|.*\n?)+", output, re.M)
    lines = tables[1].splitlines()
    names = [c.strip().split(" [")[0] for c in lines[0].strip().strip("|").split("|")]
    rows = ([c.strip() for c in line.strip().strip("|").split("|")] for line in lines[2:])
    return {row[0]: dict(zip(names, row, strict=True)) for row in rows}


def rounded(figure, scale, precision):
    """The printed ``figure`` times ``scale``, rounded half up as ``precision`` says."""
    x = Decimal(figure) * Decimal(scale)
    kind, n = precision
    if kind == "digits":                      # significant digits
        n = n - 1 - x.adjusted()
    return x.quantize(Decimal(1).scaleb(-n), rounding=ROUND_HALF_UP)


def table(cards):
    lines = ["| | " + " | ".join(label for _, label in LAWS) + " |",
             "|---|" + "---|" * len(LAWS)]
    for label, column, scale, unit, precision in ROWS:
        figures = [rounded(cards[preset][column], scale, precision) for preset, _ in LAWS]
        best = min(figures)                   # every row: lower is better
        cells = [f"**{f} {unit}**" if f == best else f"{f} {unit}" for f in figures]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    print(f"running {COMMAND} ...", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as scratch:   # its results/ folder is thrown away
        proc = subprocess.run([sys.executable, "-m", "cosim", *shlex.split(COMMAND)[1:]],
                              capture_output=True, text=True, cwd=scratch, timeout=3600)
    if proc.returncode != 0:
        print(proc.stderr, file=sys.stderr)
        return proc.returncode
    print(table(scorecard(proc.stdout)), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
