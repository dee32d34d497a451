"""cosim build: build (or rebuild) the FMUs; the command line of build_fmus.py."""

from ..setup import build


def add_parser(sub):
    build.add_arguments(sub.add_parser("build", description=build.__doc__.splitlines()[0]))


def run(args):
    build.build_all(args)
