"""The arguments of the C loop host (fmu_sources/hosts/loop.c) for an
experiment, in one place: `cosim bench` runs them over the FMUs it has
unpacked, and the release bundle ships them as a file (-f) over folders the
user unpacks, so that both step the loop the master steps.

The instances come in the master's order, then a native ReferenceSource
carrying the scenario's signals (stepped last, as the master's sources);
every parameter value is set, every output printed.
"""

from collections.abc import Callable
from dataclasses import dataclass

from ..engine import instance
from . import flavours
from .ssp import SOURCE_FMU, SOURCE_OUTPUTS
from .ssp_export import source_parameters


@dataclass
class LoopArguments:
    """loop.c's words: ``fmus`` (DIR,MODEL_ID,GUID each), ``specs`` (after
    ``--``), ``columns`` (the printed outputs' names, after the time) and
    ``notes`` ({spec: the instance.variable it sets, reads or connects})."""
    fmus: list[str]
    specs: list[str]
    columns: list[str]
    notes: dict[str, str]


def arguments(setup, folder: Callable[[str, str], str] | None = None,
              named: bool = False) -> LoopArguments:
    """loop.c's arguments for ``setup``; ``folder(instance, model identifier)``
    gives each FMU's DIR (default: where cosim.engine.instance unpacked it);
    ``named`` writes the outputs as @i.vr=NAME (a header, and -c)."""
    order = list(setup.system.components)
    files = setup.fmu_files()
    files["reference"] = flavours.ensure([SOURCE_FMU], "native")[SOURCE_FMU]
    mds, fmus, specs, columns, notes = {}, [], [], [], {}
    params = dict(setup.parameters, reference=source_parameters(setup.scenario))
    for inst in order + ["reference"]:
        md, unpacked = instance.load(files[inst])
        model = md.coSimulation.modelIdentifier
        mds[inst] = {v.name: v for v in md.modelVariables}
        fmus.append(f"{folder(inst, model) if folder else unpacked},{model},{md.guid}")
    number = {inst: i for i, inst in enumerate(order + ["reference"])}

    def add(spec, note):
        specs.append(spec)
        notes[spec] = note

    for inst, values in params.items():
        for k, v in values.items():
            var = mds[inst][k]
            add(f"{number[inst]}.i{var.valueReference}={int(v)}" if var.type == "Integer" else
                f"{number[inst]}.{var.valueReference}={float(v)!r}", f"{inst}.{k}")
    signal = {sig: f"reference.{out}" for out, sig in SOURCE_OUTPUTS.items()}
    for src, dst in setup.system.connections:
        (si, sv), (di, dv) = signal.get(src, src).split(".", 1), dst.split(".", 1)
        add(f"{number[si]}.{mds[si][sv].valueReference}>"
            f"{number[di]}.{mds[di][dv].valueReference}", f"{si}.{sv} -> {dst}")
    for inst in order + ["reference"]:
        for name, v in mds[inst].items():
            if v.causality == "output":
                column = SOURCE_OUTPUTS[name] if inst == "reference" else f"{inst}.{name}"
                columns.append(column)
                add(f"@{number[inst]}.{v.valueReference}" + (f"={column}" if named else ""),
                    f"{inst}.{name}")
    return LoopArguments(fmus, specs, columns, notes)
