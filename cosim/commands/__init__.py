"""Subcommands of the cosim command line.

Each is a module ``cosim/commands/<name>.py`` (dashes become underscores) with
``add_parser(sub)`` and ``run(args)``, imported only when its command runs, so
``cosim --help`` loads none of them. Adding a command is one line here.
"""

# name -> the one-line help that ``cosim --help`` lists
COMMANDS = {
    "run": "co-simulate a scenario and write CSV + JSON",
    "build": "build the FMUs into build/fmus/ (only what changed)",
    "describe": "print an FMU's interface table (Markdown)",
    "check": "run the FMI 2.0 co-simulation compliance probes on FMU files",
    "cross-check": "write the FMI Cross-Check layout: our FMUs and the ones we import",
    "export-ssp": "write the system as an SSP 1.0 package (.ssp)",
    "compare": "run every controller on a scenario; metrics + figures",
    "report": "run all scenarios and sweeps; write an HTML results report",
    "sweep": "run every combination of parameter values on Dask",
    "montecarlo": "run N random plant variants per controller on Dask",
    "bench": "benchmark the master against libcosim and the bare model",
    "validate": "compare the co-simulation with a monolithic solve_ivp reference",
    "tune": "tune a controller's gains over plant variants (Optuna, on Dask)",
}


def module_name(command):
    return f"cosim.commands.{command.replace('-', '_')}"
