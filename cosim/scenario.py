"""Scenarios: the reference trajectory, the disturbance and parameter overrides,
read from TOML files a user can copy and edit."""

import math
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
_EDGE_TOL = 1e-9  # s: a sample within this of a switching instant counts as after it


class ScenarioError(ValueError):
    pass


def builtin():
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


class Square:
    """Square wave: low until first_edge, then high/low for half a period each."""

    def __init__(self, low, high, period, first_edge=0.0):
        if not period > 0:
            raise ScenarioError(f"reference.period must be > 0, got {period!r}")
        self.low, self.high, self.period, self.first_edge = low, high, period, first_edge

    def __call__(self, t):
        if t < self.first_edge - _EDGE_TOL:
            return self.low, 0.0, 0.0
        phase = math.fmod(t - self.first_edge + _EDGE_TOL, self.period)
        return (self.high if phase < 0.5 * self.period else self.low), 0.0, 0.0

    def edges(self, stop_time):
        """Switching instants in [0, stop_time)."""
        out, t = [], self.first_edge
        while t < stop_time - _EDGE_TOL:
            if t >= 0:
                out.append(t)
            t += 0.5 * self.period
        return out


class Ramp:
    """Constant start, linear ramp over [t_start, t_end], constant end."""

    def __init__(self, start, end, t_start, t_end):
        if not t_end > t_start:
            raise ScenarioError("reference.t_end must be greater than reference.t_start")
        self.start, self.end, self.t_start, self.t_end = start, end, t_start, t_end
        self.slope = (end - start) / (t_end - t_start)

    def __call__(self, t):
        if t < self.t_start:
            return self.start, 0.0, 0.0
        if t < self.t_end - _EDGE_TOL:
            return self.start + self.slope * (t - self.t_start), self.slope, 0.0
        return self.end, 0.0, 0.0

    def edges(self, stop_time):
        return [t for t in (self.t_start, self.t_end) if t < stop_time]


class StepForce:
    def __init__(self, time, force):
        self.time, self.force = time, force

    def __call__(self, t):
        return self.force if t >= self.time - _EDGE_TOL else 0.0


def _none(t):
    return 0.0


_REFERENCES = {"square": Square, "ramp": Ramp}
_DISTURBANCES = {"step": StepForce}


def _build(kind, table, registry, section):
    table = dict(table)
    name = table.pop("type", None)
    if name not in registry:
        raise ScenarioError(f"{section}.type must be one of {sorted(registry)}, got {name!r}")
    try:
        return registry[name](**table)
    except TypeError as exc:
        raise ScenarioError(f"bad [{section}] of type {name!r}: {exc}") from None


class Scenario:
    def __init__(self, data, source):
        self.source = str(source)
        try:
            self.name = data.get("name", Path(source).stem)
            self.description = data.get("description", "")
            self.stop_time = float(data["stop_time"])
            self.step = float(data.get("step", 0.001))
        except (KeyError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{source}: missing or bad stop_time/step ({exc})") from None
        self.reference = _build("reference", data.get("reference", {}), _REFERENCES, "reference")
        dist = data.get("disturbance", {"type": "none"})
        self.disturbance = _none if dist.get("type") == "none" else _build(
            "disturbance", dist, _DISTURBANCES, "disturbance")
        self.parameters = {k: dict(v) for k, v in data.get("parameters", {}).items()}
        self.data = data

    def sources(self, t):
        """Master-side signals at time t, keyed 'instance.variable'."""
        xr, xr1, xr2 = self.reference(t)
        return {"reference.x_ref": xr, "reference.x_ref_dot": xr1,
                "reference.x_ref_ddot": xr2, "disturbance.F": self.disturbance(t)}


SOURCE_SIGNALS = ("reference.x_ref", "reference.x_ref_dot", "reference.x_ref_ddot",
                  "disturbance.F")


def read_toml(path, error, what):
    """Parsed TOML, or ``error`` with a one-line reason."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{what} file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML ({exc})") from None


def load(name_or_path):
    """A built-in scenario by name, or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        if name_or_path not in builtin():
            raise ScenarioError(f"unknown scenario {name_or_path!r} (built-in: "
                                f"{', '.join(builtin())}; or give a .toml file)")
        path = SCENARIO_DIR / f"{name_or_path}.toml"
    return Scenario(read_toml(path, ScenarioError, "scenario"), path)
