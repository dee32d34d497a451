"""The options several commands share, each defined once: the same flag has
the same type, default and meaning in every command that takes it (a
command may word its help for what the option does there).

Also the folder every command writes into by default, ``RESULTS``.
"""

import argparse
from pathlib import Path

from ..setup import actuator as actuator_mod, flavours
from ..setup.registry import RegistryError, registry

RESULTS = Path("results")   # the default output root of every command, in the working folder

SCENARIO_DEFAULT = "s (default: scenario's)"


def controller_arg(value):
    """--controller: a preset name, or a preset TOML file (its Preset, which
    carries its values wherever the run goes: a study's Dask workers too)."""
    reg = registry()
    if value in reg.presets:
        return reg.presets[value]
    if value.endswith(".toml"):
        try:
            return reg.from_file(value)
        except RegistryError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    raise argparse.ArgumentTypeError(f"unknown controller {value!r} (have: "
                                     f"{', '.join(sorted(reg.presets))}; or a preset .toml file)")


def preset_names():
    """The registered presets for a help text, each made for another plant than
    the paper's with its plant: ``ftac-tuned-real (catalogue plant)``."""
    reg = registry()
    return ", ".join(n + ("" if reg.presets[n].plant == actuator_mod.PLANTS[0]
                          else f" ({reg.presets[n].plant} plant)") for n in sorted(reg.presets))


def add_controller(p, help, **kwargs):
    """--controller: a preset name or a preset .toml file (controller_arg)."""
    p.add_argument("--controller", type=controller_arg, help=help, **kwargs)


def add_stop_time(p, help=SCENARIO_DEFAULT):
    p.add_argument("--stop-time", type=float, default=None, help=help)


def add_step(p, help="communication step in s (default: scenario's, 0.001)"):
    p.add_argument("--step", type=float, default=None, help=help)


def add_set(p, help="override a parameter, e.g. controller.k2=150 (repeatable)"):
    """--set INSTANCE.PARAM=VALUE, repeatable (cosim.setup.parameters.parse_set)."""
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE",
                   help=help)


def add_system(p, help="system description TOML (default: built-in)"):
    p.add_argument("--system", default=None, help=help)


def add_out(p, help, default=None):
    p.add_argument("--out", default=default, help=help)


def add_fmus(p, default=None, choices=flavours.FLAVOURS, help=None):
    """--fmus; None stands for the default, native (cosim.setup.flavours.DEFAULT),
    so that a command can tell whether it was given, e.g. with an .ssp
    package, which carries its FMUs."""
    p.add_argument("--fmus", default=default, choices=choices, help=help or (
        "flavour of our FMUs: native (the C twins, in native/ next to the pythonfmu FMUs: "
        "build/fmus/ in a checkout, the user cache in an installed package; default) or python "
        "(pythonfmu, the readable reference; the same results bit for bit)"))


def add_fmi_version(p, help):
    """--fmi-version 2 or 3 (default 2): with --fmus native, 3 takes the FMI 3.0
    co-simulation twins (cosim.setup.flavours.of_version)."""
    p.add_argument("--fmi-version", type=int, default=2, choices=(2, 3), help=help)


def other_flavour(args) -> str | None:
    """The --fmus flavour when one other than the default was given, else None:
    what a default output folder's name carries, so the runs of the two
    flavours never share a folder while the default run keeps its short one."""
    given = getattr(args, "fmus", None)
    return None if given in (None, flavours.DEFAULT) else given


def add_actuator(p):
    """--plant, --sensing, --loads, --estimator (next to --controller);
    cosim.setup.actuator.from_args reads them."""
    estimator = registry().one("estimator").fmu
    p.add_argument("--plant", default="paper", choices=actuator_mod.PLANTS,
                   help="the motor, screw and bridge values: paper (Table 1 of the paper, "
                   "default), catalogue (an iron-core 24 V motor, every value from one data "
                   "sheet, K_t = K_e) or ironless (the earlier ironless motor, no tuned set of "
                   "its own): docs/model.md")
    p.add_argument("--sensing", default="ideal", choices=actuator_mod.SENSING,
                   help="what the controller measures: ideal (the plant's exact x, v, a; "
                   "default) or position (the plant's position sensor x_meas through a "
                   f"{estimator} FMU into the controller's x, v, a; bench sensor values)")
    p.add_argument("--loads", default="ideal", choices=actuator_mod.LOADS,
                   help="ideal (the idealised plant, default) or real (stiction, detents, "
                   "backlash, a synchroniser with its driveline: cone, ring, dog teeth; "
                   "back-driving, stiff stops, current limit: docs/model.md)")
    p.add_argument("--estimator", default="kalman", choices=sorted(actuator_mod.ESTIMATORS),
                   help="with --sensing position: kalman (model-based, default) or levant "
                   "(robust exact differentiator); same as --set estimator.method=0|1")
