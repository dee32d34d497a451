"""System descriptions: which FMUs, how they connect, which parameters apply;
and the controller presets that --controller selects."""

import argparse
import math
from pathlib import Path

from shiftact import adaptive
from shiftact.ftac import PAPER_GAINS

from ..errors import CosimError
from .scenario import SOURCE_COMPONENTS, SOURCE_SIGNALS, read_toml
from .schema import STRING, Pairs, Table, check

SYSTEM_DIR = Path(__file__).resolve().parents[1] / "systems"
PRESET_DIR = Path(__file__).resolve().parents[1] / "presets"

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


def read_preset(path):
    """(name, (FMU name, parameters)) of a preset TOML file: ``controller`` (a
    registered preset it starts from), ``[parameters]`` on top of that preset's,
    ``name`` (default: the file's stem); other tables (e.g. [tuning]) are a record."""
    data = read_toml(path, SystemDescriptionError, "preset")
    base = data.get("controller")
    if base not in CONTROLLERS:
        raise SystemDescriptionError(f"{path}: 'controller' must name one of "
                                     f"{', '.join(CONTROLLERS)}, got {base!r}")
    params = data.get("parameters", {})
    bad = [k for k, v in params.items() if isinstance(v, bool) or not isinstance(v, (int, float))
           or not math.isfinite(v)] if isinstance(params, dict) else ["(not a table)"]
    if bad:
        raise SystemDescriptionError(f"{path}: [parameters] must hold finite numbers "
                                     f"(not: {', '.join(bad)})")
    fmu, preset = CONTROLLERS[base]
    entry = (fmu, dict(preset, **{k: float(v) for k, v in params.items()}))
    return str(data.get("name", Path(path).stem)), entry


def _register(name, entry, source):
    if CONTROLLERS.get(name, entry) != entry:
        raise SystemDescriptionError(f"preset file {source} is named {name!r}, which is already a "
                                     "preset with other values: set another name = in the file")
    CONTROLLERS[name] = entry
    return name


for _path in sorted(PRESET_DIR.glob("*.toml")):  # shipped presets, e.g. tuned ones
    _register(*read_preset(_path), _path)


def controller_arg(value):
    """--controller: a preset name, or a preset TOML file (registered under its
    name in this process; a study's jobs carry its values to the Dask workers)."""
    if value in CONTROLLERS:
        return value
    if value.endswith(".toml"):
        try:
            return _register(*read_preset(value), value)
        except SystemDescriptionError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    raise argparse.ArgumentTypeError(f"unknown controller {value!r} (have: "
                                     f"{', '.join(sorted(CONTROLLERS))}; or a preset .toml file)")


class System:
    """The FMU components and the connections (which may start at the scenario's
    sources, cosim.setup.scenario.SOURCE_COMPONENTS)."""

    def __init__(self, components, connections, source):
        clash = sorted(set(components) & set(SOURCE_COMPONENTS))
        if clash:
            raise SystemDescriptionError(f"{source}: instance name(s) {', '.join(clash)} are "
                                         "reserved for the master's source signals")
        unprintable = [i for i in components if not i.isprintable()]
        if unprintable:
            raise SystemDescriptionError(f"{source}: instance name {unprintable[0]!r} holds "
                                         "control characters")
        self.components = components      # instance -> FMU name, in execution order
        self.connections = connections    # [(from "inst.var", to "inst.var")]
        self.source = str(source)


def load(path=None, controller="ftac"):
    """Read a system TOML; '{controller}' in an FMU name is the chosen controller's FMU."""
    if controller not in CONTROLLERS:
        raise SystemDescriptionError(f"unknown controller {controller!r}"
                                     f" (have: {', '.join(CONTROLLERS)})")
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
                raise SystemDescriptionError(f"{path}: connection end {end!r} names no "
                                   f"component or source (components: {', '.join(comps)}; sources: "
                                   f"{', '.join(SOURCE_SIGNALS)})")
        conns.append((pair[0], pair[1]))
    targets = [b for _, b in conns]
    dup = {b for b in targets if targets.count(b) > 1}
    if dup:
        raise SystemDescriptionError(f"{path}: input(s) connected more than once: "
                                     f"{', '.join(sorted(dup))}")
    return System(comps, conns, path)
