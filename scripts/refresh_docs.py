r"""Regenerate the command output that README.md and docs/*.md quote.

A quoted block is marked in the Markdown, and everything between the marks
is what the command prints (stdout), fenced:

    <!-- output: cosim run bench -->
    ```
    ...
    ```
    <!-- /output -->

The command is a ``cosim`` command or ``python scripts/NAME.py ...``, a
measurement script of this repository (run with this Python).
``<!-- table: ... -->`` quotes only the first Markdown table of the output,
unfenced; ``<!-- table 2: ... -->`` the second, and so on. A table mark may
pick and name columns, so that a page can quote a narrow table of a wide
output: ``<!-- table 2 {settling_mean=settling, mc_meets_spec}: ... -->``
keeps the controller column and those two, in that order, the first headed
``settling [s]`` (the unit stays the output's). Each command runs
in a scratch folder (so its default output paths read ``results/...``). Timing
figures differ from run to run: TIMING finds them, and a quoted one agrees
with a fresh one within TIMING_FACTOR (the machine's load moves them, not a
digit), everything else of the block exactly (tests/test_docs.py); the
commands that print nothing else (TIMED, the benchmark) are rerun only with
``--timing``.

``<!-- wiring: LOOP -->`` ... ``<!-- /wiring -->`` holds a wiring recipe of
docs/hosts.md, written from the SSP package of that loop by
cosim.setup.wiring (no command to run).

``<!-- value: COMMAND | KEY | FORMAT -->1812<!-- /value -->`` (inline) holds
one figure of a command's output: for one that prints JSON (``cosim bench
--json``) KEY is a dotted path into it (``contenders.master_native.cpu_rtf``,
a list index as a number: ``machine.load_average.0``), or two such paths
``A/B`` for their ratio; for a command that prints Markdown tables,
``tableN:ROW:COLUMN`` is the cell of the Nth table in the row whose first cell
is ROW and the column COLUMN (its header before " [unit]"), ``A/B`` again a
ratio; for any other, ``/REGEX/`` whose one group is the number in its text
(``/max \|dx\| = (\S+) m/``). The command runs once for all its blocks.
FORMAT is a Python format spec (``.3f``; a table cell's printed digits are
rounded half up, as a reader rounds them). So a figure in prose or in a
hand-made table is measured, not typed; a timed command's (TIMED) values are
refreshed with ``--timing``, with its other blocks from the same run.

``<!-- fmus: count -->six<!-- /fmus -->`` (inline) holds how many FMUs the
registry discovers, as a word; ``<!-- fmus: names -->`` their names in its
order: so a page that counts the FMUs follows a model added with new files
only (cosim.setup.registry; no command to run).

    python scripts/refresh_docs.py [--timing] [--check]
"""

import argparse
import functools
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FILES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
BLOCK = re.compile(r"(<!-- (output|table(?: \d+)?)( \{[^}]*\})?: ((?:cosim|python scripts/\w+\.py)"
                   r"(?: [^>]*?)?) -->\n)(.*?)(<!-- /\2 -->)", re.S)
WIRING = re.compile(r"(<!-- wiring: ([^>]*?) -->\n)(.*?)(<!-- /wiring -->)", re.S)
VALUE = re.compile(r"(<!-- value: ((?:cosim|python scripts/\w+\.py)(?: [^|>]*?)?) \| "
                   r"(/[^>]*?/|[\w./: -]+?) \| ([^>]*?) -->)(.*?)(<!-- /value -->)")
FMUS = re.compile(r"(<!-- fmus: (count|names) -->)(.*?)(<!-- /fmus -->)", re.S)
WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
         "eleven", "twelve")
TIMED = ("cosim bench",)
# commands whose exit status 1 is their verdict, not an error: `cosim validate` exits 1 when
# a figure is outside its tolerance, and a page quotes that table as it is
VERDICT_EXIT = ("cosim validate",)
TIMING = [re.compile(p) for p in (
    r"(?<= in )\d+\.\d+(?= s wall)",                      # cosim run
    r"(?<=co-simulation )\d+\.\d+(?= s, reference )",     # cosim validate
    r"(?<=reference )\d+\.\d+(?= s wall)",
)]


def blocks(text):
    """(kind, command, quoted text) of every marked block; a kind that picks
    columns carries them: ``table 2 {a=b, c}``."""
    return [(_kind(m), m.group(4), m.group(5)) for m in BLOCK.finditer(text)]


def _kind(m):
    return m.group(2) + (m.group(3) or "")


def wiring_blocks(text):
    """(spec, quoted text) of every wiring block."""
    return [(m.group(2), m.group(3)) for m in WIRING.finditer(text)]


def rewire(text):
    """``text`` with every wiring block written afresh (cosim.setup.wiring)."""
    from cosim.setup import wiring
    return WIRING.sub(lambda m: m.group(1) + wiring.block(m.group(2)) + m.group(4), text)


def value_blocks(text):
    """(command, key, format, quoted text) of every value block."""
    return [(m.group(2), m.group(3), m.group(4), m.group(5)) for m in VALUE.finditer(text)]


def pick(output, key, spec):
    """The figure ``key`` of ``output`` formatted by ``spec``: "a.b.0" (or "a.b/c.d",
    a ratio) of JSON, or "/REGEX/" of text (its first group)."""
    if key.startswith("/"):
        found = re.search(key[1:-1], output)
        if not found:
            raise KeyError(f"no match of {key} in the output")
        return format(float(found.group(1)), spec)
    if key.startswith("table"):
        get = functools.partial(_cell, output)
    else:
        data = json.loads(output)

        def get(path):
            node = data
            for part in path.split("."):
                node = node[int(part)] if isinstance(node, list) else node[part]
            return node

    num, _, den = key.partition("/")
    if den:
        return format(float(get(num)) / float(get(den)), spec)
    places = re.fullmatch(r"\.(\d+)f", spec)
    if key.startswith("table") and places:       # half up from the printed digits
        return str(Decimal(get(num)).quantize(Decimal(1).scaleb(-int(places.group(1))),
                                              rounding=ROUND_HALF_UP))
    return format(float(get(num)), spec)


def _column(header, name):
    """The index of the column ``name`` in a table's ``header`` cells: the
    header before " [unit]" (``settling``), or the whole header without its
    unit (``settle p95`` of "settle [s] p95", where several share "settle");
    None if no column has that name."""
    for strip in (lambda c: c.split(" [")[0], lambda c: re.sub(r" \[[^\]]*\]", "", c)):
        names = [strip(c) for c in header]
        if name in names:
            return names.index(name)
    return None


def _cell(output, key):
    """The text of the cell ``tableN:ROW:COLUMN`` of ``output``'s Markdown tables."""
    head, row, column = key.split(":")
    tables = re.findall(r"(?:^\|.*\n?)+", output, re.M)
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in tables[int(head.removeprefix("table")) - 1].splitlines()]
    k = _column(rows[0], column)
    found = [r for r in rows[2:] if r[0] == row]
    if not found or k is None:
        raise KeyError(f"no cell {key} in the output")
    return found[0][k]


def revalue(text, outputs):
    """``text`` with every value block whose command is in ``outputs`` written afresh."""
    def fresh(m):
        if m.group(2) not in outputs:
            return m.group(0)
        return m.group(1) + pick(outputs[m.group(2)], m.group(3), m.group(4)) + m.group(6)
    return VALUE.sub(fresh, text)


def fmu_fact(kind):
    """The text of a ``fmus`` block: the registry's FMUs counted in words, or named."""
    from cosim.setup.registry import registry
    names = list(registry().models)
    if kind == "count":
        return WORDS[len(names)] if len(names) < len(WORDS) else str(len(names))
    return ", ".join(f"`{n}`" for n in names)


def recount(text):
    """``text`` with every ``fmus`` block written afresh from the registry."""
    return FMUS.sub(lambda m: m.group(1) + fmu_fact(m.group(2)) + m.group(4), text)


def timed(command):
    return command.startswith(TIMED)


def run(command):
    """What ``command`` (``cosim ...``, or ``python scripts/NAME.py ...``: a
    measurement script of this repository) prints, run from a scratch folder."""
    argv = shlex.split(command)
    head = ["-m", "cosim"] if argv[0] == "cosim" else [str(REPO / argv.pop(1))]
    with tempfile.TemporaryDirectory() as scratch:
        proc = subprocess.run([sys.executable, *head, *argv[1:]], capture_output=True,
                              text=True, cwd=scratch, timeout=3600)
    verdict = proc.returncode == 1 and command.startswith(VERDICT_EXIT) and proc.stdout
    if proc.returncode != 0 and not verdict:
        raise RuntimeError(f"{command} exited {proc.returncode}: {proc.stderr.strip()}")
    return proc.stdout


def quote(kind, output):
    if kind.startswith("table"):
        head, _, picked = kind.partition(" {")
        tables = re.findall(r"(?:^\|.*\n?)+", output, re.M)
        n = int(head.split()[1]) if " " in head else 1
        table = tables[n - 1] if len(tables) >= n else ""
        return columns(table, picked.rstrip("}")) if picked and table else table
    return "```\n" + output.rstrip("\n") + "\n```\n"


def columns(table, picked):
    """The Markdown ``table`` with its first column and the ``picked`` ones
    ("name=label, name", names as the header has them before " [unit]")."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in table.splitlines()]
    keep, header = [0], [rows[0][0]]
    for item in picked.split(","):
        name, _, label = (part.strip() for part in item.partition("="))
        k = _column(rows[0], name)
        if k is None:
            raise KeyError(f"no column {name!r} in the table "
                           f"({', '.join(c.split(' [')[0] for c in rows[0][1:])})")
        keep.append(k)
        cell = rows[0][k]
        if label and cell.startswith(name):     # "settling [s]": the label, then the rest
            cell = label + cell[len(name):]
        elif label:                             # "settle [s] p95" as "settle p95": its unit
            unit = re.search(r" \[[^\]]*\]", cell)
            cell = label + (unit.group(0) if unit else "")
        header.append(cell)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(keep)]
    out += ["| " + " | ".join(row[k] for k in keep) + " |" for row in rows[2:]]
    return "\n".join(out) + "\n"


# A wall time quoted agrees with a fresh one within this factor (each taken at least
# TIMING_FLOOR s) on a machine at most one job per core busy: its load moves a wall time by a
# few times, while a quote gone stale by a change of the code (an 18 s run that takes 2 s) is
# off by more. A busier machine (load per core L > 1) widens the factor L times: measured,
# `cosim validate bench` took 5.4-6x its quoted wall times at load 26-37 on 2 cores.
TIMING_FACTOR = 5.0
TIMING_FLOOR = 0.5


def timings(text):
    """The timing figures of ``text`` (seconds), pattern by pattern."""
    return [float(t) for pattern in TIMING for t in pattern.findall(text)]


def timing_factor():
    """TIMING_FACTOR, widened by the load per core past one."""
    return TIMING_FACTOR * max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def timing_agrees(quoted, fresh, factor=None):
    """Whether the timing figures of ``quoted`` and ``fresh`` pair up, each pair
    within ``factor`` (default: timing_factor())."""
    factor = timing_factor() if factor is None else factor
    q, f = timings(quoted), timings(fresh)
    return len(q) == len(f) and all(
        max(a, b, TIMING_FLOOR) <= factor * max(min(a, b), TIMING_FLOOR)
        for a, b in zip(q, f, strict=True))


def masked(text):
    for pattern in TIMING:
        text = pattern.sub("<t>", text)
    return text


# Commands whose e-notation figures are a numerical error against a reference (the
# deviation table of `cosim validate`, an integrator's; libcosim's clock against ours): their
# last digits follow the BLAS kernels, the scipy release or the libm of the machine, not this
# project's code, so they agree within a factor
# (NOISE_FACTOR) rather than digit for digit; every other figure of the block still must.
NOISE = ("cosim validate",
         # libcosim against our Jacobi run: the last bits of two clocks, amplified by the loop
         "python scripts/libcosim_agreement.py")
NOISE_FACTOR = 10.0
SCIENTIFIC = re.compile(r"(?<!tol )[-+]?\d\.\d+e[-+]\d+")


def agree(command, quoted, fresh, timing=None):
    """Whether a quoted block still says what ``command`` prints: its timing
    figures within the ``timing`` factor (default: timing_factor()), equal once
    timing is masked, and for a NOISE
    command every e-notation figure within NOISE_FACTOR of the fresh one (zero
    only where the fresh one is zero)."""
    if not timing_agrees(quoted, fresh, timing):
        return False
    quoted, fresh = masked(quoted), masked(fresh)
    if not command.startswith(NOISE):
        return quoted == fresh
    if SCIENTIFIC.sub("<e>", quoted) != SCIENTIFIC.sub("<e>", fresh):
        return False
    for q, f in zip(SCIENTIFIC.findall(quoted), SCIENTIFIC.findall(fresh), strict=True):
        q, f = float(q), float(f)
        if (q == 0.0) != (f == 0.0) or (q and not 1 / NOISE_FACTOR <= q / f <= NOISE_FACTOR):
            return False
    return True


def value_agrees(command, quoted, fresh):
    """Whether a value block's quoted figure still is ``fresh`` (pick()'s text):
    for a NOISE command an e-notation figure within NOISE_FACTOR, else equal."""
    if command.startswith(NOISE) and SCIENTIFIC.fullmatch(fresh):
        return agree(command, quoted, fresh)
    return quoted == fresh


def refresh(text, outputs):
    """``text`` with every block whose command is in ``outputs`` requoted."""
    def requote(m):
        kind, command = _kind(m), m.group(4)
        if command not in outputs:
            return m.group(0)
        return m.group(1) + quote(kind, outputs[command]) + m.group(6)
    return BLOCK.sub(requote, text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timing", action="store_true", help=f"also rerun {', '.join(TIMED)}")
    ap.add_argument("--check", action="store_true",
                    help="change nothing; exit 1 if a block differs (timing within a factor)")
    args = ap.parse_args(argv)
    texts = {path: path.read_text() for path in FILES}
    quoted = {c for t in texts.values() for _, c, _ in blocks(t)}
    quoted |= {c for t in texts.values() for c, *_ in value_blocks(t)}
    commands = sorted(c for c in quoted if args.timing or not timed(c))
    outputs = {}
    for command in commands:
        print(f"running {command} ...", file=sys.stderr, flush=True)
        outputs[command] = run(command)
    stale = []
    for path, text in texts.items():
        new = recount(rewire(revalue(refresh(text, outputs), outputs)))
        if masked(new) != masked(text) or not timing_agrees(text, new):
            stale.append(path)
            if not args.check:
                path.write_text(new)
    for path in stale:
        print(f"{'stale' if args.check else 'refreshed'}: {path.relative_to(REPO)}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
