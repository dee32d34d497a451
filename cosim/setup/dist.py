"""The release bundle: everything a user of the FMUs needs, in one zip, for
people who will never install this package.

``cosim dist OUT.zip`` writes a folder ``shift-actuator-cosim-<version>/``:

- ``fmus/native/``: the native C twins (linux64, win64, darwin64 and their
  sources): any FMI 2.0 co-simulation host loads them, no Python needed;
- ``fmus/python/``: the pythonfmu FMUs (the readable reference; they need a
  CPython in the host, docs/hosts.md);
- ``ssp/``: the closed loops as SSP 1.0 packages with the native FMUs inside
  and the ReferenceSource FMU as the scenario's source, for the paper's
  actuator and the real one (exact state; position sensing with the
  StateEstimator);
- ``parameters/``: SSV parameter sets to apply in any host: the plant as the
  paper has it, the real actuator's loads and sensors, the estimator's
  settings for position sensing, every controller preset;
- ``host/``: the plain C host and closed-loop host (C99, a few hundred lines)
  that load the FMUs with nothing else;
- ``README.txt`` and ``SHA256SUMS`` (of every other file).

Each entry's bytes depend on the project's sources alone (fixed zip times, as
the native FMUs', in the bundle and in each SSP package), so a bundle can be
rebuilt and compared.
"""

import hashlib
import tempfile
from collections.abc import Collection, Iterable, Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from shiftact import model_description

from ..engine import files, interrupts
from ..engine.instance import load
from ..errors import CosimError
from . import (
    actuator as actuator_mod,
    flavours,
    fmus,
    native_fmus,
    scenario as scenario_mod,
    ssp_export,
)
from .parameter_sets import parameter_sets
from .paths import SOURCES
from .registry import registry

BUNDLE = f"shift-actuator-cosim-{model_description.VERSION}"
HOST_FILES = ("fmi_host.h", "host.c", "loop.c")
_FTAC = registry().proposed().base
# (file stem, actuator, controller preset): the loops an SSP host can open as they are
LOOPS = (
    ("exact-state-paper", actuator_mod.Actuator(), _FTAC),
    ("exact-state-real", actuator_mod.Actuator(loads="real"), f"{_FTAC}-tuned-real"),
    ("position-sensing-paper", actuator_mod.Actuator(sensing="position"), _FTAC),
    ("position-sensing-real", actuator_mod.Actuator(sensing="position", loads="real"),
     f"{_FTAC}-tuned-real"),
)


class DistError(CosimError, ValueError):
    pass


def ssv_bytes(name: str, md: Any, values: Mapping[str, float],
              only: Collection[str] | None) -> bytes:
    root = ssp_export.parameter_set(name, md, values, only)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def readme(entries: Iterable[str]) -> str:
    listed = "\n".join(f"  {name}" for name in sorted(entries))
    return f"""{BUNDLE}: FMI 2.0 co-simulation FMUs of an AMT gear-shift actuator
(brushed DC motor, ball screw, shift fork) and its position controllers.

Start here
  fmus/native/*.fmu   load in any FMI 2.0 co-simulation host on Linux x86_64
                      (glibc 2.17+), Windows x86_64 (10+, or 7/8.1 with the
                      Universal C Runtime), macOS 10.13+ (Intel) / 11+ (Apple
                      silicon); no Python, no set-up. sources/ inside each FMU
                      builds it for any other platform.
  ssp/*.ssp           the closed loops, ready for SSP hosts (e.g. OSP libcosim):
                      controller, plant, ReferenceSource (the bench test's
                      reference: four shifts 16.4 <-> 46.6 mm in 25 s) and, for
                      position sensing, the StateEstimator; 1 ms steps.
                      exact-state-*: the controller reads the plant's x, v, a.
                      position-sensing-*: it reads the estimator's x_hat,
                      v_hat, a_hat, fed by the plant's x_meas and i_meas.
                      *-paper: the paper's actuator; *-real: stiction, detents,
                      backlash, synchroniser, stiff stops, current limit.
  parameters/*.ssv    parameter sets to apply to an FMU instance (SSP 1.0 SSV,
                      plain XML: name, value, unit), e.g. the real actuator on
                      a plant: ShiftActuatorPlant-real-loads.ssv, then
                      -real-sensors.ssv for position sensing; the catalogue
                      motor: -catalogue.ssv (with real loads, then
                      -catalogue-real-loads.ssv), and for the controllers
                      and the estimator that drive it their model of it:
                      <FMU>-catalogue-nominal.ssv (1 ms steps); a
                      controller's gains: <ControllerFMU>-<preset>.ssv.
                      Each FMU's documentation/index.html lists the same
                      sets as tables.
  host/               a minimal FMI 2.0 host in C (host.c) and a closed-loop
                      host (loop.c): cc -std=c99 host.c -ldl -o host

Wiring a loop by hand: each SSP's SystemStructure.ssd lists every connection
and the execution order. The headline numbers couple with zero delay
(Gauss-Seidel: controller, then plant); a host that couples with one step of
delay (Jacobi) should compare with the delay_* columns of cosim compare.

Check the files: sha256sum -c SHA256SUMS

Files
{listed}
"""


def collect(scenario: str = "bench") -> dict[str, bytes]:
    """{path in the bundle: bytes}, building what is missing or stale."""
    entries = {}
    python = flavours.ensure(fmus.available(), "python")
    native = flavours.ensure(native_fmus.available(), "native")
    for flavour, paths in (("native", native), ("python", python)):
        for name, path in sorted(paths.items()):
            entries[f"fmus/{flavour}/{name}.fmu"] = Path(path).read_bytes()
    scen = scenario_mod.load(scenario)
    with tempfile.TemporaryDirectory(dir=files.scratch()) as tmp:   # (swept after a kill -9)
        for stem, actuator, controller in LOOPS:
            out = Path(tmp) / f"{stem}.ssp"
            ssp_export.export(out, scen, controller=controller, flavour="native",
                              actuator=actuator)
            entries[f"ssp/{stem}.ssp"] = out.read_bytes()
    mds = {name: load(path)[0] for name, path in native.items()}
    for fname, (fmu, set_name, values, only) in parameter_sets(mds).items():
        entries[f"parameters/{fname}"] = ssv_bytes(set_name, mds[fmu], values, only)
    for fname in HOST_FILES:
        entries[f"host/{fname}"] = (SOURCES / "hosts" / fname).read_bytes()
    entries["README.txt"] = readme(list(entries) + ["README.txt", "SHA256SUMS"]).encode()
    entries["SHA256SUMS"] = "".join(
        f"{hashlib.sha256(data).hexdigest()}  {name}\n"
        for name, data in sorted(entries.items())).encode()
    return entries


def write(out_zip: str | Path, scenario: str = "bench") -> dict[str, bytes]:
    """Write the bundle to ``out_zip`` whole or not at all (cosim.engine.files:
    a temporary file with the umask's mode, renamed when complete, removed on
    any failure or signal; a full disk is a WriteError, exit 1); returns the
    entries."""
    out_zip = Path(out_zip)
    if out_zip.suffix.lower() != ".zip":
        raise DistError(f"the bundle is a .zip file, got {out_zip.name}")
    if out_zip.is_dir():
        raise DistError(f"{out_zip} is a folder; give the .zip file to write")
    folder = out_zip.resolve().parent
    if not folder.is_dir():
        raise DistError(f"{folder} is not a folder")
    entries = collect(scenario)
    with files.replacing(out_zip) as fh:
        native_fmus.write_zip(fh, {f"{BUNDLE}/{k}": v for k, v in entries.items()})
        interrupts.check()     # a signal whose exception Python swallowed (a __del__)
    return entries
