"""cosim cross-check OUT: the FMI Cross-Check layout (cosim.analysis.crosscheck)
of the native FMUs and, with --import DIR, the results of running the
Reference FMUs found there."""

from pathlib import Path

from ..errors import UsageError


def add_parser(sub):
    p = sub.add_parser("cross-check", description="Write the FMI Cross-Check layout: our native "
                       "FMUs with reference runs, and the results of importing FMUs that carry "
                       "their reference (e.g. the Modelica Reference FMUs).")
    p.add_argument("out", help="the vendor folder to write (fmus/ and results/ inside)")
    p.add_argument("--import", dest="imports", default=None, metavar="DIR",
                   help="a folder of FMI 2.0 CS FMUs carrying extra/org.fmi-standard.fmi-ls-ref "
                   "references (a Reference-FMUs cmake install folder)")
    p.add_argument("--exporter-version", default="0", help="the imported FMUs' tool version")


def run(args):
    import importlib.metadata

    from ..analysis import crosscheck
    from ..setup import native_fmus
    if args.imports and not Path(args.imports).is_dir():
        raise UsageError(f"--import: no such folder: {args.imports}")
    version = importlib.metadata.version("shift-actuator-cosim")
    folders = crosscheck.export(args.out, list(native_fmus.ensure().values()), version)
    for folder in folders:
        print(f"fmus: {folder}")
    if args.imports:
        verdicts = crosscheck.import_reference(args.out, sorted(Path(args.imports).glob("*.fmu")),
                                               version,
                                               exporter_version=args.exporter_version)
        for model, passed in verdicts.items():
            print(f"results: {model}: {'passed' if passed else 'not passed'}")
        if not all(verdicts.values()):
            return 1
    return 0
