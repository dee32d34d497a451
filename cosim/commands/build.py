"""cosim build: build (or rebuild) the FMUs; the command line of build_fmus.py."""

from ..setup import fmus


def add_parser(sub):
    fmus.add_arguments(sub.add_parser("build", description=fmus.__doc__.splitlines()[0]))


def run(args):
    fmus.build_all(args)
