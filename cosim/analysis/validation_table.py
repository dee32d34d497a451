"""The rows of `cosim validate --against ...`: one published figure beside the
value the plant FMU produced in a simulation of the same test, with the
tolerance it must meet and the publication it comes from.

One row type and one rendering for every kind of validation (the motor's data
sheet, a published measured shift), so a reader compares like with like and a
program reads every kind of validation from the same JSON: a list of
{figure, source, published, simulated, unit, tolerance, bound, pass}, ``source``
a URL or a DOI, ``tolerance`` relative to the published value (0.05: within 5 %),
``bound`` "within" (the simulation within the tolerance of the published value)
or "at least" (a publication that gives only a lower bound: the simulation above
it less the tolerance).
"""

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..engine import files


@dataclass(frozen=True)
class Row:
    """One published figure and its simulated counterpart."""

    figure: str         # what is compared, e.g. "no-load speed"
    source: str         # the publication: a URL or a DOI
    published: float
    simulated: float
    unit: str
    tolerance: float    # largest accepted |simulated - published| / |published|
    at_least: bool = False   # the publication gives a lower bound ("> 1200 N")

    @property
    def bound(self) -> str:
        """How ``published`` bounds the simulation: "within" the tolerance of it,
        or "at least" it less the tolerance (a publication that gives only a
        lower bound, such as a force above 1200 N)."""
        return "at least" if self.at_least else "within"

    @property
    def deviation(self) -> float:
        """(simulated - published) / |published| (inf for a published 0 that is missed)."""
        if self.published == 0.0:
            return 0.0 if self.simulated == 0.0 else math.inf
        return (self.simulated - self.published) / abs(self.published)

    @property
    def passed(self) -> bool:
        """Within the tolerance (above the bound less it, for a lower bound); a
        non-finite simulation never passes."""
        if not math.isfinite(self.simulated):
            return False
        return self.deviation >= -self.tolerance if self.at_least else \
            abs(self.deviation) <= self.tolerance

    def record(self) -> dict[str, object]:
        """The row as the JSON list holds it (a non-finite simulation as null: JSON has
        no NaN)."""
        simulated = self.simulated if math.isfinite(self.simulated) else None
        return {"figure": self.figure, "source": self.source, "published": self.published,
                "simulated": simulated, "unit": self.unit, "tolerance": self.tolerance,
                "bound": self.bound, "pass": self.passed}


def all_passed(rows: Iterable[Row]) -> bool:
    return all(row.passed for row in rows)


def render(rows: Sequence[Row]) -> str:
    """A plain-text table of the rows, one line each, then the sources numbered
    (a URL is too long for a column) and a last line with the verdict."""
    sources = list(dict.fromkeys(row.source for row in rows))
    width = max([len("figure")] + [len(row.figure) for row in rows])
    lines = [f"{'figure':{width}s} {'published':>11s} {'simulated':>11s} {'unit':6s} "
             f"{'deviation':>9s} {'tol':>6s}  verdict  source"]
    for row in rows:
        published = f"{'>= ' if row.at_least else ''}{row.published:.5g}"
        lines.append(f"{row.figure:{width}s} {published:>11s} {row.simulated:11.5g} "
                     f"{row.unit:6s} {100.0 * row.deviation:+8.2f}% {100.0 * row.tolerance:5.1f}%"
                     f"  {'PASS' if row.passed else 'FAIL':7s}  [{sources.index(row.source) + 1}]")
    lines += [f"[{n}] {source}" for n, source in enumerate(sources, 1)]
    failed = sum(not row.passed for row in rows)
    lines.append(f"{len(rows) - failed} of {len(rows)} figures within tolerance: "
                 f"{'PASS' if not failed else 'FAIL'}")
    return "\n".join(lines)


def to_json(rows: Iterable[Row]) -> str:
    return json.dumps([row.record() for row in rows], indent=2) + "\n"


def write_json(rows: Iterable[Row], path: str | Path) -> Path:
    """The rows as a JSON list at ``path`` (written whole or not at all)."""
    return files.write_text(path, to_json(rows))
