"""cosim build: build (or rebuild) the FMUs."""

from .. import fmus


def add_parser(sub):
    p = sub.add_parser("build", help="build the FMUs into build/fmus/ (only what changed)")
    p.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")


def run(args):
    for name in args.names or fmus.available():
        path, rebuilt = fmus.build(name, force=args.force)
        print(f"{'built' if rebuilt else 'up to date'}: {path}")
