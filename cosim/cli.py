"""The ``cosim`` command line: one subcommand per module in cosim.commands."""

import argparse
import importlib
import os
import sys

# Subcommand modules (cosim/commands/<name>.py), each with add_parser(sub) and run(args).
COMMANDS = ["run", "build", "describe", "export-ssp", "compare", "report", "sweep",
            "montecarlo", "bench", "validate", "tune"]


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="cosim", description="Co-simulate the AMT shift actuator and its controllers "
        "(FMI 2.0 co-simulation FMUs, fmpy master).")
    ap.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules = {}
    for name in COMMANDS:
        mod = importlib.import_module(f"cosim.commands.{name.replace('-', '_')}")
        mod.add_parser(sub)
        modules[name] = mod
    args = ap.parse_args(argv)
    try:
        return modules[args.command].run(args) or 0
    except BrokenPipeError:  # output piped into e.g. head
        sys.stderr.close()
        return 0
    except Exception as exc:
        if args.debug or os.environ.get("COSIM_DEBUG"):
            raise
        from .errors import is_user_error
        if is_user_error(exc):
            print(f"cosim: error: {exc}", file=sys.stderr)
            return 2
        print(f"cosim: internal error: {type(exc).__name__}: {exc} (rerun with --debug "
              "for the traceback)", file=sys.stderr)
        return 1
