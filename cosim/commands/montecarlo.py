"""cosim montecarlo: robustness over random plant parameters, on Dask."""

from ..errors import UsageError
from ..setup import actuator as actuator_mod, scenario as scenario_mod
from ..setup.parameters import parse_set
from ..setup.registry import registry
from ..studies import sampling
from ..studies.study import Study, draw_variants
from . import _study


def add_parser(sub):
    p = sub.add_parser(
        "montecarlo", description="Draw N samples of the uncertain parameters "
        "(default: plant R_a +-10 %, one motor constant K_factor 0.9..1.1, T_amb -40..125 C, "
        "V_bat 22..32 V, L_a, J_equ, B_equ, F_c, c_v, F_sync and the scenario's disturbance "
        "force +-20 %, uniform; see --uncertainty) and co-simulate each with every "
        "controller. With --sensing position each sample also draws the seed of the sensor "
        "noise.")
    _study.add_arguments(p)
    p.add_argument("--samples", type=int, required=True, help="number of samples N")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, "
                   "same samples")
    p.add_argument("--uncertainty", default=None, metavar="TOML",
                   help=f"distributions and spreads (default: {sampling.DEFAULT_UNCERTAINTY.name}"
                   " shipped in cosim/uncertainty/)")


def run(args):
    if args.samples < 1:
        raise UsageError(f"--samples must be >= 1, got {args.samples}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    scen = scenario_mod.load(args.scenario)
    controllers = args.controller or [registry().default_controller()]
    overrides = parse_set(args.set)
    actuator = actuator_mod.from_args(args)
    samples, dists, skipped = draw_variants(controllers, scen, args.samples, args.seed,
                                            args.uncertainty, args.system, args.fmus, actuator,
                                            overrides)
    design = {"seed": args.seed, "distributions": [d.describe() for d in dists]}
    if actuator.sensing == "position":
        design["noise_seed"] = f"{sampling.NOISE_SEED} per sample (sampling.noise_seeds)"
    study = Study("montecarlo", scen, controllers, samples,
                  design, stop_time=args.stop_time, step=args.step, algorithm=args.algorithm,
                  system_file=args.system, overrides=overrides, skipped=skipped,
                  flavour=args.fmus, actuator=actuator)
    return _study.execute_and_report(
        study, args, f"Monte Carlo: {scen.name}, {args.samples} samples, seed {args.seed}")
