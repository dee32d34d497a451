"""What a study varies: Monte Carlo draws from an uncertainty file, or the full
factorial of a sweep grid. Both give a table of samples (one row per sample id,
one column per "instance.parameter") that does not depend on the machine, the
number of workers or the order in which runs finish."""

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import UsageError
from ..setup.scenario import read_toml
from ..setup.schema import NUMBER, NUMBERS, STRING, Table, check

UNCERTAINTY_DIR = Path(__file__).resolve().parents[1] / "uncertainty"
DEFAULT_UNCERTAINTY = UNCERTAINTY_DIR / "default.toml"
SCENARIO_SECTIONS = ("reference", "disturbance")  # sampled in the scenario, not an FMU
DISTRIBUTIONS = ("uniform", "normal")
# K_t and K_e are one motor constant in SI: drawing either alone, or both apart,
# makes motors that create or destroy energy. plant.K_factor scales both.
ONE_MOTOR_CONSTANT = ("plant.K_t", "plant.K_e")


class Dist:
    """One uncertain parameter with absolute bounds (uniform) or mean/sigma (normal)."""

    def __init__(self, name, kind, nominal, low=None, high=None, sigma=None, truncate=3.0):
        self.name, self.kind, self.nominal = name, kind, nominal
        self.low, self.high, self.sigma, self.truncate = low, high, sigma, truncate

    def draw(self, rng):
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(self.nominal + self.sigma * truncated_normal(rng, self.truncate))

    def describe(self):
        if self.kind == "uniform":
            return {"name": self.name, "distribution": "uniform", "nominal": self.nominal,
                    "low": self.low, "high": self.high}
        return {"name": self.name, "distribution": "normal", "nominal": self.nominal,
                "sigma": self.sigma, "truncate": self.truncate}


# A truncated normal is drawn by rejection, the draws every study has had, while
# +-truncate holds at least REJECTION_MASS of the mass (truncate >= 0.0125):
# REJECTION_TRIES misses in a row then have a chance below 1e-43. Narrower
# ones (where rejection would loop for ever) and that chance take the inverse
# CDF of one uniform draw: bounded time for any truncate > 0.
REJECTION_MASS = 0.01
REJECTION_TRIES = 10_000


def truncated_normal(rng, truncate):
    """A standard normal draw within +-``truncate`` from ``rng``, in bounded time."""
    if math.erf(truncate / math.sqrt(2)) >= REJECTION_MASS:
        for _ in range(REJECTION_TRIES):
            z = rng.standard_normal()
            if abs(z) <= truncate:
                return z
    from scipy.stats import truncnorm
    return min(max(float(truncnorm.ppf(rng.uniform(), -truncate, truncate)), -truncate),
               truncate)


# The most combinations a [corners] table may give: each is a plant variant of
# every tuning trial (10 parameters at both extremes); and a --grid sweep's runs.
MAX_CORNERS = 1024
MAX_GRID = 1_000_000


_ENTRY = Table({"distribution": STRING, "spread": NUMBER, "low": NUMBER, "high": NUMBER,
                "truncate": NUMBER})
# The uncertainty file's schema: [defaults], one entry per "instance.parameter" and
# the optional [corners] ("instance.parameter" = [values] of drawn parameters).
SCHEMA = Table({"description": STRING, "defaults": _ENTRY, "parameters": Table(values=_ENTRY),
                "corners": Table(values=NUMBERS)})


def load_uncertainty(path=None):
    """{name: entry table} with [defaults] filled in, from an uncertainty TOML."""
    path = Path(path) if path else DEFAULT_UNCERTAINTY
    data = read_toml(path, UsageError, "uncertainty")
    check(data, SCHEMA, path, UsageError)
    defaults = data.get("defaults", {})
    entries = data.get("parameters", {})
    if not entries:
        raise UsageError(f"{path}: no [parameters] to sample")
    out = {}
    for name, entry in entries.items():
        if not isinstance(entry, dict):
            raise UsageError(f"{path}: {name} must be a table, e.g. {{ spread = 0.2 }}")
        _split_name(name, f"{path}: parameter")
        if name in ONE_MOTOR_CONSTANT:
            raise UsageError(f"{path}: {name}: K_t and K_e are one motor constant in SI and "
                             "are never drawn apart; draw plant.K_factor (both together)")
        full = dict(defaults, **entry)
        if "low" in entry or "high" in entry:
            full.pop("spread", None)
        out[name] = full
    return out


def load_corners(path=None):
    """{name: [values]} of the uncertainty file's [corners] table ({} without one)."""
    path = Path(path) if path else DEFAULT_UNCERTAINTY
    data = read_toml(path, UsageError, "uncertainty")
    check(data, SCHEMA, path, UsageError)
    corners = data.get("corners", {})
    for name in corners:
        if name not in data.get("parameters", {}):
            raise UsageError(f"{path}: [corners] {name} is not among the [parameters] drawn "
                             "(a corner is a drawn parameter at its extremes)")
    corners = {name: [float(v) for v in values] for name, values in corners.items()}
    for name, values in corners.items():
        _check_finite(values, f"{path}: [corners] {name}")
    _check_product(corners, MAX_CORNERS, f"{path}: [corners]")
    return corners


def corner_table(corners, dists, seed, noise_seed=False):
    """The corner variants: every combination of the [corners] values (the last
    parameter varying fastest), every other drawn parameter at its nominal value.
    Random draws rarely reach a corner (four corners of a 2-D box hold none of a
    handful of samples), so a tuning objective that must hold across temperature
    and supply gets them deterministically. With ``noise_seed`` corner i has the
    sensor-noise seed of its own stream (seed, i, 2), apart from the draws'."""
    grid = factorial(corners, MAX_CORNERS, "[corners]")
    rows = [{d.name: (combo[d.name] if d.name in corners else d.nominal) for d in dists}
            for combo in grid.to_dict("records")]
    table = pd.DataFrame(rows, columns=[d.name for d in dists],
                         index=pd.RangeIndex(len(rows), name="sample"))
    if noise_seed:
        table[NOISE_SEED] = [float(np.random.SeedSequence(seed, spawn_key=(i, 2))
                                   .generate_state(1)[0]) for i in range(len(rows))]
    return table


def _check_finite(values, what):
    """UsageError for a value that is inf or nan: no run can use it."""
    bad = next((v for v in values if not math.isfinite(v)), None)
    if bad is not None:
        raise UsageError(f"{what}: {bad!r} is not a finite number")


def _split_name(name, what):
    inst, dot, param = name.partition(".")
    if not dot or not inst or not param:
        raise UsageError(f"{what} {name!r} must be instance.parameter")
    return inst, param


def resolve(entries, nominal):
    """Dists with absolute numbers; ``nominal`` maps names to nominal values
    (missing: not applicable to this scenario). Returns (dists, skipped names)."""
    dists, skipped = [], []
    for name, e in entries.items():
        kind = e.get("distribution", "uniform")
        if kind not in DISTRIBUTIONS:
            raise UsageError(f"{name}: distribution must be one of {DISTRIBUTIONS}, got {kind!r}")
        if name not in nominal:
            skipped.append(name)
            continue
        nom = float(nominal[name])
        try:
            if kind == "uniform" and "low" in e:
                low, high = float(e["low"]), float(e["high"])
            elif kind == "uniform":
                low, high = nom * (1 - float(e["spread"])), nom * (1 + float(e["spread"]))
                low, high = min(low, high), max(low, high)
            else:
                sigma = abs(nom) * float(e["spread"])
        except KeyError as exc:
            raise UsageError(f"{name}: needs {exc.args[0]!r}"
                             f" (or [defaults] {exc.args[0]})") from None
        except (TypeError, ValueError):
            raise UsageError(f"{name}: spread/low/high must be numbers") from None
        if kind == "uniform":
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise UsageError(f"{name}: need finite low <= high, got {low!r}, {high!r}")
            dists.append(Dist(name, kind, nom, low=low, high=high))
        else:
            truncate = float(e.get("truncate", 3.0))
            if not (sigma >= 0 and math.isfinite(sigma) and truncate > 0):
                raise UsageError(f"{name}: normal needs a finite spread >= 0 and truncate > 0")
            dists.append(Dist(name, kind, nom, sigma=sigma, truncate=truncate))
    return dists, skipped


def draw(dists, n, seed, noise_seed=False):
    """n samples; sample i comes from its own stream (seed, i), so it is the same
    whatever n is: a study extended to more samples keeps its first ones. With
    ``noise_seed`` each sample also gets the seed of the sensor noise (NOISE_SEED)."""
    rows = []
    for i in range(n):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
        rows.append([d.draw(rng) for d in dists])
    table = pd.DataFrame(rows, columns=[d.name for d in dists],
                         index=pd.RangeIndex(n, name="sample"))
    if noise_seed:
        table[NOISE_SEED] = [float(s) for s in noise_seeds(n, seed)]
    return table


NOISE_SEED = "plant.seed"   # the sensor noise seed a position-sensing study draws per sample


def noise_seeds(n, seed):
    """A sensor-noise seed (integer < 2^32) for each of n samples, from a stream of
    its own per sample (seed, i, 1): independent of the parameter draws and of n."""
    return [int(np.random.SeedSequence(seed, spawn_key=(i, 1)).generate_state(1)[0])
            for i in range(n)]


def parse_grid(items):
    """['controller.beta=0.85,0.9', ...] -> {'controller.beta': [0.85, 0.9], ...}."""
    grid = {}
    for item in items:
        name, sep, values = item.partition("=")
        _split_name(name, "--grid")
        if not sep or not values:
            raise UsageError(f"--grid expects instance.parameter=V1,V2,..., got {item!r}")
        if name in grid:
            raise UsageError(f"--grid {name} given twice")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise UsageError(f"--grid {name}: {values!r} is not a comma-separated list of "
                             "numbers") from None
        _check_finite(grid[name], f"--grid {name}")
    if not grid:
        raise UsageError("give at least one --grid instance.parameter=V1,V2,...")
    return grid


def _check_product(grid, limit, what):
    """UsageError when the combinations of ``grid``'s values exceed ``limit``:
    counted before any is made (60 values of 4 parameters would fill the memory)."""
    count = math.prod(len(values) for values in grid.values())
    if count > limit:
        sizes = " x ".join(str(len(values)) for values in grid.values())
        raise UsageError(f"{what}: {sizes} = {count} combinations, more than the {limit} "
                         "allowed; give fewer values")


def factorial(grid, limit=MAX_GRID, what="--grid"):
    """Every combination of the grid values, the last parameter varying fastest;
    UsageError (naming ``what``) past ``limit`` combinations."""
    _check_product(grid, limit, what)
    rows = list(itertools.product(*grid.values()))
    return pd.DataFrame(rows, columns=list(grid), index=pd.RangeIndex(len(rows), name="sample"))


def split_values(values):
    """{'plant.R_a': 0.5, 'disturbance.force': 80} -> (FMU overrides by instance,
    scenario table changes by section)."""
    fmu, scen = {}, {}
    for name, v in values.items():
        inst, param = _split_name(name, "parameter")
        (scen if inst in SCENARIO_SECTIONS else fmu).setdefault(inst, {})[param] = float(v)
    return fmu, scen
