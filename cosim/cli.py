"""The ``cosim`` command line: one subcommand per module in cosim.commands,
imported only for the command that runs."""

import argparse
import atexit
import importlib
import os
import sys

from .commands import COMMANDS, missing_extra, module_name
from .engine import isolation
from .engine.files import WriteError
from .engine.interrupts import Interrupted, check, deferred, installed
from .errors import CosimError


def entry():
    """The ``cosim`` program: main(), then an exit that skips the C-level
    teardown of the loaded libraries. pythonfmu 0.7's binary frees its
    interpreter in a library destructor that runs after the C++ runtime's
    statics are gone (a use-after-free: "corrupted double-linked list", exit
    134, at random after a complete, correct run). Everything of ours is done
    by then: the atexit handlers (FMU instances freed, scratch folders
    removed) run first, and the output is flushed."""
    code = main()
    isolation.report(event="exit", code=code)   # a supervised child: its files are in place
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    # The handlers go in first: a signal while the command's modules import
    # is a clean interruption too (cosim.engine.interrupts).
    try:
        with installed():
            return _main(argv)
    except Interrupted as exc:
        print(f"cosim: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


def _main(argv):
    ap = argparse.ArgumentParser(
        prog="cosim", description="Co-simulate the AMT shift actuator and its controllers "
        "(FMI 2.0 co-simulation FMUs, fmpy master).")
    ap.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # --debug is the only option before the command, so the first other word names it
    chosen = next((a for a in argv if not a.startswith("-")), None)
    lacking = missing_extra(chosen) if chosen in COMMANDS else None
    if lacking:
        print(f"cosim: error: {lacking}", file=sys.stderr)
        return 2
    modules = {}
    # A signal while the command's modules import waits for them: an exception
    # raised inside a C extension's initialisation becomes an ImportError.
    with deferred():
        for name, summary in COMMANDS.items():
            if name == chosen:
                modules[name] = importlib.import_module(module_name(name))
                modules[name].add_parser(sub)
            else:
                sub.add_parser(name, help=summary)
    check()
    args = ap.parse_args(argv)
    args.argv = argv    # the command again, for a supervised child (cosim.engine.isolation)
    try:
        return modules[args.command].run(args) or 0
    except BrokenPipeError:  # output piped into e.g. head
        sys.stderr.close()
        return 0
    except Exception as exc:
        if args.debug or os.environ.get("COSIM_DEBUG"):
            raise
        if isinstance(exc, OSError) and exc.errno in WriteError.ENVIRONMENT:
            exc = WriteError(exc.filename or "a file", exc)   # (written by a library)
        if isinstance(exc, CosimError):
            print(f"cosim: error: {exc}", file=sys.stderr)
            return getattr(exc, "exit_code", 2)
        print(f"cosim: internal error: {type(exc).__name__}: {exc} (rerun with --debug "
              "for the traceback)", file=sys.stderr)
        return 1
