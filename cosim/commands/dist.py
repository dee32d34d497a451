"""cosim dist: the release bundle for people who use the FMUs (cosim.setup.dist)."""

from ..setup import dist


def add_parser(sub):
    p = sub.add_parser("dist", description="Write OUT.zip: the native and pythonfmu FMUs, the "
                       "closed loops as SSP packages (paper and real actuator; exact state and "
                       "position sensing), SSV parameter sets (real loads and sensors, the "
                       "estimator, every controller preset), the plain C hosts, a README and "
                       "SHA256SUMS. Its users need no Python.")
    p.add_argument("out", help="output .zip file")


def run(args):
    entries = dist.write(args.out)
    fmus = sum(1 for name in entries if name.startswith("fmus/"))
    ssps = sum(1 for name in entries if name.startswith("ssp/"))
    ssvs = sum(1 for name in entries if name.startswith("parameters/"))
    print(f"wrote {args.out}: {fmus} FMUs, {ssps} SSP packages, {ssvs} parameter sets, "
          f"the C hosts, README.txt, SHA256SUMS")
    return 0
