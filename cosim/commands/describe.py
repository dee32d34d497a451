"""cosim describe: the interface table of an FMU (Markdown), read from its
modelDescription, so it shows exactly what an importer sees, value references
included (what a host's FMI calls take)."""

from pathlib import Path

from ..engine.instance import FmuError, load
from ..setup import fmus


def markdown(md):
    rows = ["| name | vr | causality | unit | default | range | description |",
            "|---|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        lo, hi = v.min, v.max
        rng = f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]" \
            if (lo is not None or hi is not None) else ""
        default = "" if v.start is None else f"{float(v.start):g}"
        rows.append(f"| `{v.name}` | {v.valueReference} | {v.causality} | {v.unit or ''} | "
                    f"{default} | {rng} | "
                    f"{v.description or ''} |")
    return "\n".join(rows)


def add_parser(sub):
    p = sub.add_parser("describe", description="Print an FMU's interface table (Markdown), "
                       "read from its modelDescription.")
    p.add_argument("fmu", help=f"one of {', '.join(fmus.available())}, or an .fmu file")


def run(args):
    path = Path(args.fmu)
    if path.suffix != ".fmu":
        path = fmus.ensure([args.fmu])[args.fmu]
    elif not path.is_file():
        raise FmuError(f"FMU file not found: {path}")
    print(markdown(load(path)[0]))
