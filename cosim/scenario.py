"""Scenarios: the reference trajectory, the disturbance and parameter overrides,
read from TOML files a user can copy and edit."""

from pathlib import Path

from shiftact.reference import Ramp, Square, StepForce, no_force

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


class ScenarioError(ValueError):
    pass


def builtin():
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


_REFERENCES = {"square": Square, "ramp": Ramp}
_DISTURBANCES = {"step": StepForce}


def _build(kind, table, registry, section):
    table = dict(table)
    name = table.pop("type", None)
    if name not in registry:
        raise ScenarioError(f"{section}.type must be one of {sorted(registry)}, got {name!r}")
    try:
        return registry[name](**table)
    except (TypeError, ValueError) as exc:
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
        self.disturbance = no_force if dist.get("type") == "none" else _build(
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
