"""The real actuator against published, measured electromechanical shifts
(``cosim validate --against measured``; docs/validation.md, "Against a
measured shift").

Each figure is one number a publication measured on its test bench, with the
bench's own data (synchroniser inertia, speed difference) in a scenario file
of cosim/scenarios/measured/, so that our plant synchronises the same
driveline. The actuator stays ours (its --plant and --sensing, with the real
loads: the cone, the ring and the dog teeth), driven by the proposed law's
preset tuned on the real actuator. The simulated value is the metric of the
run's first shift (cosim.analysis.shift) on the plant FMU, set beside the
published one with a relative tolerance: +-10 % on times, +-15 % on forces. A
publication that gives only a lower bound (the 2014 bench's synchronising force,
"more than 1200 N") is one too: the simulation must reach it less the tolerance.

Only figures whose value and bench data could be read in the publication are
listed; the source is a DOI or URL. Published figures of these benches that
need data the publications' abstracts do not give (the vehicle jerk needs the
driveline to the wheels, the friction work per unit area the cone's area) are
left out rather than compared against our own assumptions.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..setup.actuator import Actuator
from ..setup.registry import registry
from .runs import run_scenario
from .validation_table import Row

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "measured"
TOLERANCE = {"time": 0.10, "force": 0.15}   # relative, by the kind of figure
TUNED_SUFFIX = "-tuned-real"   # the proposed law's preset tuned on the real actuator


@dataclass(frozen=True)
class Figure:
    """One measured figure: what it is, the scenario holding its bench data, the
    first-shift metric that simulates it (a key of cosim.analysis.shift.KEYS), its
    published value in SI units and its kind (a key of TOLERANCE)."""

    figure: str
    source: str
    scenario: str
    metric: str
    published: float
    unit: str
    kind: str
    at_least: bool = False   # the publication gives only a lower bound


FIGURES = (
    Figure("shift time, 0.03 kg m^2 from 620 r/min",
           "http://szajbj.com/jcsam/article/abstract/20140403", "jcsam-2014-620rpm",
           "shift_time", 0.135, "s", "time"),
    Figure("synchronising force, 0.03 kg m^2 from 620 r/min (above)",
           "http://szajbj.com/jcsam/article/abstract/20140403", "jcsam-2014-620rpm",
           "peak_force", 1200.0, "N", "force", at_least=True),
    Figure("shift time (3-4), 0.03 kg m^2 from 500 r/min",
           "http://www.j-csam.org/jcsamen/article/abstract/20131005", "jcsam-2013-500rpm",
           "shift_time", 0.120, "s", "time"),
)


def row(fig: Figure, simulated: float) -> Row:
    """The row of one figure, with the tolerance of its kind."""
    return Row(fig.figure, fig.source, fig.published, simulated, fig.unit, TOLERANCE[fig.kind],
               fig.at_least)


def default_controller() -> str:
    """The proposed law's preset tuned on the real actuator, else its base preset."""
    tuned = registry().default_controller() + TUNED_SUFFIX
    return tuned if tuned in registry().presets else registry().default_controller()


def scenario_file(scenario: str | Path) -> Path:
    """A figure's scenario: a name in SCENARIO_DIR or a .toml file."""
    path = Path(scenario)
    return path if path.suffix == ".toml" else SCENARIO_DIR / f"{scenario}.toml"


def first_shift(scenario: str | Path, actuator: Actuator, controller: str,
                flavour: str | None) -> dict:
    """The metrics of the first shift of one run of ``scenario``."""
    result, _, summary, _ = run_scenario(scenario, controller=controller, flavour=flavour,
                                         actuator=actuator, keep=False)
    if result.status != "ok" or not summary or not summary["steps"]:
        return {}
    return summary["steps"][0]


def rows(plant: str = "catalogue", sensing: str = "position", estimator: str = "kalman",
         controller: str | None = None, flavour: str | None = None,
         figures: tuple[Figure, ...] | None = None,
         say: Callable[[str], None] | None = None) -> list[Row]:
    """The rows of ``figures`` (default FIGURES), each simulated on the real
    actuator with ``plant`` and ``sensing``."""
    actuator = Actuator(sensing=sensing, loads="real", estimator=estimator, plant=plant)
    controller = controller or default_controller()
    shifts: dict[str, dict] = {}
    out = []
    for fig in FIGURES if figures is None else figures:
        if fig.scenario not in shifts:
            if say:
                say(f"{fig.scenario} ...")
            shifts[fig.scenario] = first_shift(scenario_file(fig.scenario), actuator,
                                               controller, flavour)
        out.append(row(fig, float(shifts[fig.scenario].get(fig.metric, math.nan))))
    return out
