"""Scenarios: the reference trajectory, the disturbance and parameter overrides,
read from TOML files a user can copy and edit. A scenario enters a run as two
in-process source components, ``reference`` and ``disturbance``, wired by the
system's connections like any FMU."""

import hashlib
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from shiftact.reference import Ramp, Square, StepForce, no_force

from ..engine.source import Source
from ..errors import CosimError
from . import signals as signals_mod
from .schema import NUMBER, STRING, Table, check, nearest

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"


class ScenarioError(CosimError, ValueError):
    pass


def builtin() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


_REFERENCES = {"square": Square, "ramp": Ramp}
_DISTURBANCES = {"step": StepForce}


def _signal_schema(cls):
    """The table that builds ``cls``: its type and its constructor's arguments, all numbers."""
    args = inspect.signature(cls).parameters
    return Table({"type": STRING, **{a: NUMBER for a in args}},
                 required=[a for a, p in args.items() if p.default is p.empty])


def _build(table, registry, section, source):
    name = table.get("type")
    if name is None:
        raise ScenarioError(f"{source}: needs a [{section}] table with type = one of "
                            f"{sorted(registry)}")
    if name not in registry:
        raise ScenarioError(f"{source}: [{section}] type must be one of {sorted(registry)}, "
                            f"got {name!r}{nearest(str(name), registry)}")
    check(table, _signal_schema(registry[name]), source, ScenarioError, section)
    try:
        return registry[name](**{k: v for k, v in table.items() if k != "type"})
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{source}: bad [{section}] of type {name!r}: {exc}") from None


# The scenario file's schema; [reference] and [disturbance] are checked against
# their type's fields once the type is known.
SCHEMA = Table({"name": STRING, "description": STRING, "stop_time": NUMBER, "step": NUMBER,
                "reference": Table(values=None), "disturbance": Table(values=None),
                "parameters": Table(values=Table(values=NUMBER))}, required=["stop_time"])


# Bytes a scenario name may take: NAME.csv, its hidden temporary name and the
# default folder NAME-CONTROLLER-... must stay under NAME_MAX (255 bytes).
MAX_NAME_BYTES = 128


def check_name(name: str, source: object) -> str:
    """A scenario name names files (NAME.csv, NAME.json): one safe path component,
    short enough for the file system, and printable (it is echoed in file names,
    JSON and the terminal, where a newline or BEL would forge or garble lines)."""
    if (not name or name in (".", "..") or any(c in name for c in "/\\\0")
            or name.startswith(".")):
        raise ScenarioError(f"{source}: scenario name {name!r} must be usable as a file name "
                            "(no path separators, not starting with a dot)")
    if not name.isprintable():
        raise ScenarioError(f"{source}: scenario name {name!r} holds control characters")
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > MAX_NAME_BYTES:
        raise ScenarioError(f"{source}: scenario name of {size} bytes is too long for a file "
                            f"name (at most {MAX_NAME_BYTES})")
    return name


def signal_table(signal: Callable[[float], Any]) -> dict[str, Any]:
    """The scenario table ([reference] or [disturbance]) that builds ``signal``."""
    if signal is no_force:
        return {"type": "none"}
    name, cls = next((n, c) for n, c in {**_REFERENCES, **_DISTURBANCES}.items()
                     if type(signal) is c)
    return {"type": name, **{a: getattr(signal, a) for a in inspect.signature(cls).parameters}}


class Scenario:
    def __init__(self, data: dict[str, Any], source: str | Path) -> None:
        self.source = str(source)
        check(data, SCHEMA, source, ScenarioError)
        self.name = check_name(data.get("name", Path(source).stem), source)
        self.description = data.get("description", "")
        self.stop_time = float(data["stop_time"])
        self.step = float(data.get("step", 0.001))
        self.reference = _build(data.get("reference", {}), _REFERENCES, "reference", source)
        check_sampling(self, self.step)
        dist = data.get("disturbance", {"type": "none"})
        if dist.get("type") == "none":
            check(dist, Table({"type": STRING}), source, ScenarioError, "disturbance")
            self.disturbance = no_force
        else:
            self.disturbance = _build(dist, _DISTURBANCES, "disturbance", source)
        self.parameters = {k: dict(v) for k, v in data.get("parameters", {}).items()}
        self.data = data

    @property
    def folder_name(self) -> str:
        """The scenario's part of a default output folder: its name, and for a
        file that takes a built-in scenario's name with other content, also the
        file's stem and the start of its sha256 (``square-scenario=STEM@DIGEST``):
        an edited copy of a built-in never writes into the built-in's folder."""
        own, builtin = Path(self.source), SCENARIO_DIR / f"{self.name}.toml"
        if not (builtin.is_file() and own.is_file()) or own.resolve() == builtin:
            return self.name
        text = own.read_bytes()
        if text == builtin.read_bytes():
            return self.name
        return f"{self.name}-scenario={own.stem}@{hashlib.sha256(text).hexdigest()[:8]}"

    def components(self) -> dict[str, Source]:
        """{instance: Source} of the scenario's signals (names and outputs: SOURCE_COMPONENTS)."""
        disturbance = self.disturbance
        signals = {"reference": self.reference, "disturbance": lambda t: (disturbance(t),)}
        samples = {"reference": signals_mod.sampler(self.reference),
                   "disturbance": signals_mod.sampler(disturbance)}
        return {inst: Source(inst, f"scenario {inst}", SOURCE_COMPONENTS[inst], signals[inst],
                             samples[inst]) for inst in SOURCE_COMPONENTS}


def check_sampling(scen: "Scenario", step: float) -> None:
    """A square wave needs at least two steps a period to be sampled; this also
    bounds its edges (Square.edges) by the run's number of steps."""
    period = getattr(scen.reference, "period", None)
    if period is not None and step > 0 and period < 2 * step:
        raise ScenarioError(f"scenario {scen.name}: reference.period = {period!r} s is "
                            f"shorter than two steps of {step!r} s: the square wave cannot be "
                            "sampled")


# The scenario's source components and their outputs.
SOURCE_COMPONENTS = {"reference": ("x_ref", "x_ref_dot", "x_ref_ddot"), "disturbance": ("F",)}
SOURCE_SIGNALS = tuple(f"{inst}.{out}" for inst, outs in SOURCE_COMPONENTS.items()
                       for out in outs)


def read_toml(path: str | Path, error: type[Exception], what: str) -> dict[str, Any]:
    """Parsed TOML, or ``error`` with a one-line reason."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{what} file not found: {path}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: invalid TOML ({exc})") from None
    except RecursionError:   # tomllib parses nested arrays and tables recursively
        raise error(f"{path}: invalid TOML (nested too deeply)") from None
    except ValueError as exc:   # an integer past Python's digit limit for str -> int
        raise error(f"{path}: invalid TOML ({exc})") from None
    except OSError as exc:
        raise error(f"{what} file {path}: cannot be read ({exc.strerror or exc})") from None
    _check_tree(data, path, error)
    return data


# How deep the tables and arrays of any TOML file cosim reads may nest (the
# project's own go 4 deep): every later walk over them (a schema check, an
# error message's repr, JSON) may then recurse without meeting Python's limit.
MAX_TOML_DEPTH = 32


def _shown(where, limit=60):
    """A key path for one line of a message: quoted keys may hold any character."""
    text = "".join(c if c.isprintable() else "?" for c in where[:limit])
    return text + ("..." if len(where) > limit else "")


def _check_tree(data, path, error):
    """No table or array nested deeper than MAX_TOML_DEPTH, and every integer in
    the file fits a double: each number ends up as an FMI Real or a time, and
    float() of a larger one is an OverflowError. Iterative, so that a deep file
    costs no recursion."""
    todo = [("", data, 0)]
    while todo:
        where, value, depth = todo.pop()
        if isinstance(value, dict | list) and depth >= MAX_TOML_DEPTH:
            raise error(f"{path}: {_shown(where)} nests deeper than the {MAX_TOML_DEPTH} "
                        "levels of tables and arrays allowed")
        if isinstance(value, dict):
            todo += [(f"{where}.{k}" if where else str(k), v, depth + 1)
                     for k, v in value.items()]
        elif isinstance(value, list):
            todo += [(f"{where}[{i}]", v, depth + 1) for i, v in enumerate(value)]
        elif isinstance(value, int) and not isinstance(value, bool) and \
                abs(value) > sys.float_info.max:
            raise error(f"{path}: {_shown(where)} is an integer of {len(str(abs(value)))} digits, "
                        f"beyond the range of a double (about {sys.float_info.max:.3g})")


def load(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        if name_or_path not in builtin():
            raise ScenarioError(f"unknown scenario {name_or_path!r} (built-in: "
                                f"{', '.join(builtin())}; or give a .toml file)")
        path = SCENARIO_DIR / f"{name_or_path}.toml"
    return Scenario(read_toml(path, ScenarioError, "scenario"), path)
