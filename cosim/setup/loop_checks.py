"""What lets a user of the release bundle check a closed loop without Python:
per SSP package, the wiring tables with value references, the C loop host's
arguments for it (fmu_sources/hosts/loop.c -f) and the package's reference
traces from the project's master in both couplings, which loop.c -c compares
its own trace with.

The references: zero delay (Gauss-Seidel in the package's order: the
headline numbers, `cosim run FILE.ssp`) and one step of delay (Jacobi: what
OSP libcosim steps, `cosim run FILE.ssp --algorithm jacobi`), the whole bench
(25 s) at every DECIMATE-th communication point: 10 ms keeps about 15 points
in each shift's transient and the trace at about a tenth of its full size
(loop.c picks its rows by time, so a decimated reference checks the same
loop).
"""

import io
from pathlib import Path

from ..engine.recording import Recorder, header_line, write_rows
from ..errors import CosimError
from . import kernel_build, loop_args, ssp, wiring
from .experiment import prepare

DECIMATE = 10
COUPLINGS = {"gauss-seidel": "-g ", "jacobi": ""}    # coupling: loop.c's flag for it
UNPACKED = "unpacked"                                # where README.txt unpacks the FMUs


class LoopCheckError(CosimError):
    pass


def reference_csv(package: Path, coupling: str) -> bytes:
    """The package's trace from the master (every DECIMATE-th row) as CSV."""
    exp = prepare(str(package), algorithm=coupling, flavour=None)
    sim = exp.simulation()
    try:
        rec = Recorder(sim.columns, keep=True, decimate=DECIMATE)
        result = sim.run(exp.stop_time, exp.step, [rec], kernel=kernel_build.kernel())
        rec.close()
    finally:
        sim.close()
    if result.status != "ok":
        raise LoopCheckError(f"the reference run of {package.name} ({coupling}) ended "
                             f"{result.status}: {result.reason}")
    frame = rec.frame()
    out = io.StringIO()
    out.write(header_line(list(frame.columns)))
    write_rows(out, frame.to_numpy())
    return out.getvalue().encode()


def loop_file(stem: str, package: Path) -> bytes:
    """loop.c's arguments for the package (-f FILE), each word with what it is."""
    exp = prepare(str(package), flavour=None)
    args = loop_args.arguments(exp, folder=lambda _inst, model: f"{UNPACKED}/{model}",
                               named=True)
    instances = list(exp.system.components) + ["reference"]
    lines = [f"# loop.c arguments for ssp/{stem}.ssp, written by cosim dist from the package:",
             "# STOP STEP, its FMUs in its execution order (each unpacked from",
             f"# fmus/native/<FMU>.fmu into {UNPACKED}/<FMU>/, README.txt), then after --",
             "# every parameter value it sets, its connections and every output, named as",
             f"# the columns of reference/{stem}-*.csv. Run: loop [-g] -f THIS_FILE",
             f"{exp.stop_time!r} {exp.step!r}"]
    lines += [f"{fmu}  # {i}: {inst}" for i, (fmu, inst) in enumerate(zip(args.fmus, instances,
                                                                          strict=True))]
    lines.append("--")
    lines += [f"{spec}  # {args.notes[spec]}" for spec in args.specs]
    return ("\n".join(lines) + "\n").encode()


def wiring_text(stem: str, package: Path) -> bytes:
    """The package's wiring tables with value references (Markdown)."""
    return (f"# {stem}: wiring of ssp/{stem}.ssp\n\n"
            "Every FMU steps at 1 ms from t = 0; vr is the value reference of the FMI calls.\n"
            f"Every parameter value the package sets is in loops/{stem}.txt, by value "
            "reference and name.\n\n"
            + wiring.tables(ssp.SspSystem(package))).encode()


def entries(stem: str, package: Path) -> dict[str, bytes]:
    """{path in the bundle: bytes} of the checks of one SSP package."""
    out = {f"wiring/{stem}.md": wiring_text(stem, package),
           f"loops/{stem}.txt": loop_file(stem, package)}
    for coupling in COUPLINGS:
        out[f"reference/{stem}-{coupling}.csv"] = reference_csv(package, coupling)
    return out
