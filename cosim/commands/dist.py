"""cosim dist: the release bundle for people who use the FMUs (cosim.setup.dist)."""

from ..engine.progress import BEAT, Meter
from ..setup import dist, flavours, fmus, native_fmus


def add_parser(sub):
    p = sub.add_parser("dist", description="Write OUT.zip: the native and pythonfmu FMUs, the "
                       "closed loops as SSP packages (paper and real actuator; exact state and "
                       "position sensing), SSV parameter sets (real loads and sensors, the "
                       "estimator, every controller preset), the plain C hosts, a README and "
                       "SHA256SUMS. Its users need no Python.")
    p.add_argument("out", help="output .zip file")


def run(args):
    # The build step first, each flavour with its progress (cosim.engine.progress): then
    # packing the bundle finds every FMU up to date and is one phase of seconds.
    flavours.ensure(fmus.available(), "python")
    flavours.ensure(native_fmus.available(), "native")
    with Meter("release bundle", 1, "bundle", beat=BEAT) as meter:
        entries = dist.write(args.out)
        meter.update()
    fmu_count = sum(1 for name in entries if name.startswith("fmus/"))
    ssps = sum(1 for name in entries if name.startswith("ssp/"))
    ssvs = sum(1 for name in entries if name.startswith("parameters/"))
    print(f"wrote {args.out}: {fmu_count} FMUs, {ssps} SSP packages, {ssvs} parameter sets, "
          f"the C hosts, README.txt, SHA256SUMS")
    return 0
