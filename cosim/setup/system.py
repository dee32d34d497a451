"""System descriptions: which FMUs, how they connect, which parameters apply."""

from pathlib import Path

from shiftact import adaptive
from shiftact.ftac import PAPER_GAINS

from ..errors import CosimError
from .scenario import SOURCE_COMPONENTS, SOURCE_SIGNALS, read_toml
from .schema import STRING, Pairs, Table, check

SYSTEM_DIR = Path(__file__).resolve().parents[1] / "systems"

# --controller NAME -> (FMU name, parameter overrides on the controller instance)
CONTROLLERS = {
    "ftac": ("FiniteTimeAdaptiveController", {}),
    "ftac-paper": ("FiniteTimeAdaptiveController", dict(PAPER_GAINS)),
    "adaptive": ("AdaptiveController", {}),
    "adaptive-paper": ("AdaptiveController", dict(adaptive.PAPER_GAINS)),
    "pid": ("PIDController", {}),
}


class SystemDescriptionError(CosimError, ValueError):
    """A system description names something that does not exist."""


# The system file's schema.
SCHEMA = Table({"description": STRING,
                "components": Table(values=Table({"fmu": STRING}, required=["fmu"])),
                "connections": Pairs()})


class System:
    """The FMU components and the connections (which may start at the scenario's
    sources, cosim.setup.scenario.SOURCE_COMPONENTS)."""

    def __init__(self, components, connections, source):
        clash = sorted(set(components) & set(SOURCE_COMPONENTS))
        if clash:
            raise SystemDescriptionError(f"{source}: instance name(s) {', '.join(clash)} are "
                                         "reserved for the master's source signals")
        self.components = components      # instance -> FMU name, in execution order
        self.connections = connections    # [(from "inst.var", to "inst.var")]
        self.source = str(source)


def load(path=None, controller="ftac"):
    """Read a system TOML; '{controller}' in an FMU name is the chosen controller's FMU."""
    if controller not in CONTROLLERS:
        raise SystemDescriptionError(f"unknown controller {controller!r} (have: {', '.join(CONTROLLERS)})")
    path = Path(path) if path else SYSTEM_DIR / "default.toml"
    data = read_toml(path, SystemDescriptionError, "system")
    check(data, SCHEMA, path, SystemDescriptionError)
    fmu_name = CONTROLLERS[controller][0]
    comps = {inst: table["fmu"].replace("{controller}", fmu_name)
             for inst, table in data.get("components", {}).items()}
    conns = []
    for pair in data.get("connections", []):
        for end in pair:
            inst = end.split(".", 1)[0]
            if "." not in end or (inst not in comps and end not in SOURCE_SIGNALS):
                raise SystemDescriptionError(f"{path}: connection end {end!r} names no component or "
                                   f"source (components: {', '.join(comps)}; sources: "
                                   f"{', '.join(SOURCE_SIGNALS)})")
        conns.append((pair[0], pair[1]))
    targets = [b for _, b in conns]
    dup = {b for b in targets if targets.count(b) > 1}
    if dup:
        raise SystemDescriptionError(f"{path}: input(s) connected more than once: {', '.join(sorted(dup))}")
    return System(comps, conns, path)
