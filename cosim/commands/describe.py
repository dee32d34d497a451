"""cosim describe: the interface table of an FMU (Markdown), read from its
modelDescription, so it shows exactly what an importer sees, value references
included (what a host's FMI calls take)."""

from pathlib import Path

from ..engine.instance import FmuError, description
from ..setup import fmus


def range_text(lo, hi):
    """FMI min/max as an interval: inclusive where given (FMI 2.0 bounds are), open
    at an infinity that is not ('[0.0, inf)': inf itself is not a valid value)."""
    if lo is None and hi is None:
        return ""
    return (f"[{lo}" if lo is not None else "(-inf") + ", " + \
        (f"{hi}]" if hi is not None else "inf)")


def start_text(v):
    """A start value as the table shows it, by the variable's type: a Real as
    %g, an Integer or Enumeration whole, a Boolean true/false; a String, or a
    value that does not parse as its type (a foreign FMU's), as its text in
    code quotes, with what would break the table's row escaped."""
    if v.start is None:
        return ""
    text = str(v.start)
    try:
        if v.type == "Real":
            return f"{float(text):g}"
        if v.type in ("Integer", "Enumeration"):
            return str(int(text))
    except ValueError:
        pass
    if v.type == "Boolean" and text.strip().lower() in ("true", "false", "1", "0"):
        return "true" if text.strip().lower() in ("true", "1") else "false"
    return "`" + cell(text.replace("`", "'")) + "`"


def cell(text):
    """``text`` fit for one cell of the table: a ``|`` escaped, a line break
    a space (a foreign FMU's description must not end the row or add cells)."""
    return str(text).replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def markdown(md):
    """One row per variable: its value reference and type (which fmi2Get/Set
    call takes it) and variability (a tunable parameter may change between
    steps) first, as a host needs them."""
    rows = ["| name | vr | type | causality | variability | unit | default | range | "
            "description |", "|---|---|---|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        rng = range_text(v.min, v.max)
        default = start_text(v)
        rows.append(f"| `{cell(v.name)}` | {v.valueReference} | {v.type} | {v.causality} | "
                    f"{v.variability} | {cell(v.unit or '')} | {default} | {rng} | "
                    f"{cell(v.description or '')} |")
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
    print(markdown(description(path)))
