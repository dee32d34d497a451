"""Declarative FMU interfaces: one table per model, the single source for the
FMI variables, the modelDescription (units, ranges, structure) and the docs.

Standard library only: this module ships inside every FMU's resources.
"""

import math

# Declared bounds of the positive parameters that divide or multiply in a
# model's constants (1/L_a, lead/eta, the C1 cubic's delta^(p - 3), ...): within
# them, each such constant is a finite double whatever the one parameter's value,
# so every value in the declared range is accepted (docs/robustness.md).
TINY, HUGE = 1e-100, 1e100

PARAMETER = "parameter"
INPUT = "input"
OUTPUT = "output"
LOCAL = "local"
# A parameter a host may change between communication steps (FMI 2.0
# variability "tunable"): gains, limits, set-points, amplitudes, which the
# cores read at each step or rederive (retune); never a size, seed, delay,
# method or anything else that shapes the state.
TUNABLE_VAR = "tunable"
# The FMI 2.0 type of a variable: Real, or Integer for a whole-number parameter
# (a count, a method or shape code, a switch). The cores hold every value as a
# float either way (an Integer's value converts exactly), so the twins compute
# the same; only the FMI calls and the modelDescription follow the type.
REAL, INTEGER = "Real", "Integer"


class Var:
    """One FMI 2.0 variable, Real unless ``type`` is INTEGER.

    ``start`` is the default (parameters, inputs); ``lo``/``hi`` are the valid
    range, enforced at initialization for parameters; ``lo_open``/``hi_open``
    make a bound exclusive. FMI 2.0 min/max are inclusive, so the
    modelDescription carries ``closed()``: an exclusive bound becomes the
    nearest double inside it (0 exclusive is min="5e-324"), which admits
    exactly the values the FMU accepts.
    """

    __slots__ = ("name", "causality", "start", "unit", "description", "lo", "hi",
                 "lo_open", "hi_open", "variability", "type")

    def __init__(self, name, causality, start=None, unit="1", description="",
                 lo=None, hi=None, lo_open=False, hi_open=False, variability=None, type=REAL):
        self.name = name
        self.causality = causality
        self.start = start
        self.unit = unit
        self.description = description
        self.lo = lo
        self.hi = hi
        self.lo_open = lo_open
        self.hi_open = hi_open
        if variability is None:
            variability = {PARAMETER: "fixed", INPUT: "continuous",
                           OUTPUT: "continuous", LOCAL: "continuous"}[causality]
        self.variability = variability
        self.type = type
        if type == INTEGER and not all(x is None or float(x).is_integer()
                                       for x in (start, lo, hi)):
            raise ValueError(f"{name}: an Integer's start and bounds are whole numbers")

    def range_text(self):
        """Human-readable valid range, e.g. '(0, inf)' or '[-1, 1]'."""
        lo = "-inf" if self.lo is None else repr(self.lo)
        hi = "inf" if self.hi is None else repr(self.hi)
        left = "(" if (self.lo is None or self.lo_open) else "["
        right = ")" if (self.hi is None or self.hi_open) else "]"
        return f"{left}{lo}, {hi}{right}"

    def closed(self):
        """(min, max) as inclusive bounds (None: unbounded) equal to the valid range."""
        lo = math.nextafter(self.lo, math.inf) if self.lo is not None and self.lo_open else self.lo
        hi = math.nextafter(self.hi, -math.inf) if self.hi is not None and self.hi_open else self.hi
        return lo, hi

    def violates(self, value):
        """True when ``value`` lies outside the valid range (or is not finite,
        or, for an Integer, not a whole number)."""
        if value != value or value in (float("inf"), float("-inf")):
            return True
        if self.type == INTEGER and not float(value).is_integer():
            return True
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            return True
        if self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi)):
            return True
        return False


# Units used by the interfaces: name -> (SI base-unit exponents, display units).
# Exponents follow FMI 2.0 BaseUnit attributes (kg, m, s, A, K, mol, cd, rad).
UNITS = {
    "1": ({}, ()),
    "m": ({"m": 1}, (("mm", 1000.0),)),
    "m/s": ({"m": 1, "s": -1}, (("mm/s", 1000.0),)),
    "m/s2": ({"m": 1, "s": -2}, (("mm/s2", 1000.0),)),
    "m/s3": ({"m": 1, "s": -3}, ()),
    "s": ({"s": 1}, (("ms", 1000.0),)),
    "1/s": ({"s": -1}, ()),
    "1/m": ({"m": -1}, ()),
    "1/s2": ({"s": -2}, ()),
    "s3/m": ({"m": -1, "s": 3}, ()),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, ()),
    "A": ({"A": 1}, ()),
    "A/s": ({"A": 1, "s": -1}, ()),
    "rad/s2": ({"rad": 1, "s": -2}, ()),
    "K/s": ({"K": 1, "s": -1}, ()),
    "W": ({"kg": 1, "m": 2, "s": -3}, ()),
    "N": ({"kg": 1, "m": 1, "s": -2}, ()),
    "N/m": ({"kg": 1, "s": -2}, ()),
    "N.s/m": ({"kg": 1, "s": -1}, ()),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, ()),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, ()),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, ()),
    "V.s/rad": ({"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1}, ()),
    "N.m/A": ({"kg": 1, "m": 2, "s": -2, "A": -1}, ()),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, ()),
    "kg.m2": ({"kg": 1, "m": 2}, ()),
    "kg": ({"kg": 1}, ()),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, ()),
    "J": ({"kg": 1, "m": 2, "s": -2}, ()),
    "K/W": ({"kg": -1, "m": -2, "s": 3, "K": 1}, ()),
    "J/K": ({"kg": 1, "m": 2, "s": -2, "K": -1}, ()),
    "1/K": ({"K": -1}, ()),
    "degC": ({"K": 1, "offset": 273.15}, ()),   # FMI 2.0: BaseUnit K with offset
    "rad/s": ({"rad": 1, "s": -1}, (("rpm", 60.0 / (2.0 * 3.141592653589793)),)),
    "m2/s": ({"m": 2, "s": -1}, (("mm2/s", 1e6),)),   # kinematic viscosity; mm2/s = cSt
}


class State:
    """One continuous state of a Model Exchange interface: ``key`` names its
    slot in C (``ST_<key>``), ``name`` its FMI variable (``der(<name>)`` its
    derivative, in ``rate_unit``), ``nominal`` its scale (a host's absolute
    tolerance is its relative one times this)."""

    __slots__ = ("key", "name", "unit", "rate_unit", "nominal", "description")

    def __init__(self, key, unit, rate_unit, nominal, description):
        self.key = key
        self.name = f"state.{key}"
        self.unit = unit
        self.rate_unit = rate_unit
        self.nominal = nominal
        self.description = description


class ModelExchange:
    """What a model offers a Model Exchange host beside its variables: a fixed
    list of continuous states (a slot a parameter set leaves unused holds its
    value with derivative 0, since FMI fixes the number of states in the
    modelDescription) and of event indicators (``(key, description)``; C
    names the index ``EI_<key>``). Only the native (C) flavour implements it;
    pythonfmu has no Model Exchange."""

    def __init__(self, states, indicators):
        self.states = list(states)
        self.indicators = list(indicators)
        for s in self.states:
            for unit in (s.unit, s.rate_unit):
                if unit not in UNITS:
                    raise ValueError(f"state {s.key}: unknown unit {unit!r}")

    def units(self):
        """Every unit the states and their derivatives use."""
        return {s.unit for s in self.states} | {s.rate_unit for s in self.states}

    def vrs(self, first):
        """{"state": [...], "derivative": [...], "indicator": [...]}: the value
        references from ``first`` on (after the model's variables and FMI 3.0's
        ``time``, so the same in FMI 2.0 and 3.0)."""
        n, m = len(self.states), len(self.indicators)
        return {"state": list(range(first, first + n)),
                "derivative": list(range(first + n, first + 2 * n)),
                "indicator": list(range(first + 2 * n, first + 2 * n + m))}


class Interface:
    """The variables of one model, in value-reference order, and what it
    offers Model Exchange (``model_exchange``, None: co-simulation only)."""

    def __init__(self, model_name, description, variables, model_exchange=None):
        self.model_name = model_name
        self.description = description
        self.variables = list(variables)
        self.model_exchange = model_exchange
        self.by_name = {v.name: v for v in self.variables}
        if len(self.by_name) != len(self.variables):
            raise ValueError(f"duplicate variable names in {model_name}")
        for v in self.variables:
            if v.unit not in UNITS:
                raise ValueError(f"{model_name}.{v.name}: unknown unit {v.unit!r}")

    def me_vrs(self):
        """The value references of the Model Exchange variables (see ModelExchange.vrs):
        from one past ``time`` (FMI 3.0's, at len(variables)) on."""
        return self.model_exchange.vrs(len(self.variables) + 1)

    def vr(self, name):
        """Value reference of a variable (its index in the table)."""
        return self.variables.index(self.by_name[name])

    def names(self, causality):
        return [v.name for v in self.variables if v.causality == causality]

    def defaults(self, causality=PARAMETER):
        return {v.name: v.start for v in self.variables if v.causality == causality}

    def parameters(self, given=None):
        """The parameter defaults overridden by ``given``; KeyError names unknown ones."""
        p = self.defaults()
        unknown = set(given or ()) - set(p)
        if unknown:
            raise KeyError(f"unknown {self.model_name} parameter(s): {', '.join(sorted(unknown))}")
        p.update(given or {})
        return p

    def check_parameters(self, values):
        """Messages for every parameter outside its valid range."""
        problems = []
        for v in self.variables:
            if v.causality == PARAMETER and v.violates(values[v.name]):
                problems.append(f"parameter {v.name} = {values[v.name]!r} is outside "
                                f"its valid range {v.range_text()} [{v.unit}]")
        return problems
