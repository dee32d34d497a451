"""cosim bench: stepping cost of our master vs libcosim vs the bare model code."""

from ..analysis import bench


def add_parser(sub):
    p = sub.add_parser("bench", description=bench.__doc__.split("\n\n")[1])
    bench.add_arguments(p)


def run(args):
    return bench.run(args)
