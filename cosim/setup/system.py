"""System descriptions: which FMUs, how they connect, which parameters apply;
and the controller presets that --controller selects (cosim.setup.registry)."""

import copy
from pathlib import Path

from ..errors import CosimError
from .registry import RegistryError, registry
from .scenario import SOURCE_COMPONENTS, SOURCE_SIGNALS, read_toml
from .schema import STRING, Pairs, Table, check

SYSTEM_DIR = Path(__file__).resolve().parents[1] / "systems"


class SystemDescriptionError(CosimError, ValueError):
    """A system description names something that does not exist."""


# The system file's schema.
# A component's interface: how the master runs it. "model-exchange" integrates an
# FMI 2.0 Model Exchange FMU between communication points (cosim.engine.model_exchange).
INTERFACES = ("co-simulation", "model-exchange")
SCHEMA = Table({"description": STRING,
                "components": Table(values=Table({"fmu": STRING, "interface": STRING},
                                                 required=["fmu"])),
                "connections": Pairs()})


class System:
    """The FMU components and the connections (which may start at the scenario's
    sources, cosim.setup.scenario.SOURCE_COMPONENTS)."""

    def __init__(self, components: dict[str, str], connections: list[tuple[str, str]],
                 source: str | Path, interfaces: dict[str, str] | None = None) -> None:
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
        # instance -> "model-exchange" for the components run so (the others: co-simulation)
        self.interfaces = {i: v for i, v in (interfaces or {}).items()
                           if v != "co-simulation"}


def load(path: str | Path | None = None, controller: str | None = None) -> System:
    """Read a system TOML; '{controller}' in an FMU name is the FMU of the
    chosen controller preset (a name or a Preset; default: the registry's)."""
    reg = registry()
    try:
        preset = reg.preset(reg.default_controller() if controller is None else controller)
    except RegistryError as exc:
        raise SystemDescriptionError(str(exc)) from None
    path = Path(path) if path else SYSTEM_DIR / "default.toml"
    data = _parsed(path)
    fmu_name = preset.fmu
    comps = {inst: table["fmu"].replace("{controller}", fmu_name)
             for inst, table in data.get("components", {}).items()}
    interfaces = {inst: table.get("interface", "co-simulation")
                  for inst, table in data.get("components", {}).items()}
    odd = next((i for i, v in interfaces.items() if v not in INTERFACES), None)
    if odd is not None:
        raise SystemDescriptionError(f"{path}: components.{odd}.interface = "
                                     f"{interfaces[odd]!r}: use one of {', '.join(INTERFACES)}")
    conns = []
    for pair in data.get("connections", []):
        for end in pair:
            inst = end.split(".", 1)[0]
            if "." not in end or (inst not in comps and end not in SOURCE_SIGNALS):
                raise SystemDescriptionError(f"{path}: connection end {end!r} names no "
                                   f"component or source (components: {', '.join(comps)}; sources: "
                                   f"{', '.join(SOURCE_SIGNALS)})")
        conns.append((pair[0], pair[1]))
    conns += _sensor_wires(comps, data.get("components", {}), conns, reg.preset_model(preset))
    targets = [b for _, b in conns]
    dup = {b for b in targets if targets.count(b) > 1}
    if dup:
        raise SystemDescriptionError(f"{path}: input(s) connected more than once: "
                                     f"{', '.join(sorted(dup))}")
    return System(comps, conns, path, interfaces)


# a system file's bytes -> its checked tables: a study's worker loads the same system file
# for every run, and parsing and checking it takes a millisecond, reading it microseconds
_PARSED: dict[bytes, dict] = {}


def _bytes(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except OSError:
        return None   # read_toml says why


def _parsed(path: Path) -> dict:
    """The system file's tables, parsed and checked against SCHEMA once per
    content (the key is the file's bytes: any change, any other file with other
    bytes, is parsed again), as a copy the caller may change."""
    key = _bytes(path)
    if key is None or key not in _PARSED:
        data = read_toml(path, SystemDescriptionError, "system")
        check(data, SCHEMA, path, SystemDescriptionError)
        if key is None or _bytes(path) != key:   # changed while read: not kept
            return data
        if len(_PARSED) >= 16:   # bounded: a long session's many files and versions
            _PARSED.clear()
        _PARSED[key] = data
    return copy.deepcopy(_PARSED[key])


def _sensor_wires(comps, tables, conns, model):
    """The connections a controller's inputs beyond the shared ones get by name
    from the plant's outputs (cosim.setup.registry: CONTROLLER_INPUTS), unless
    the file connects them: a new controller that reads i_meas runs in every
    system file as it is."""
    plant = registry().one("plant").fmu
    plants = [inst for inst, fmu in comps.items() if fmu == plant]
    ctrls = [inst for inst, table in tables.items() if "{controller}" in table["fmu"]]
    wired = {b for _, b in conns}
    return [(f"{plants[0]}.{name}", f"{inst}.{name}") for inst in ctrls
            for name in model.extra_inputs if plants and f"{inst}.{name}" not in wired]
