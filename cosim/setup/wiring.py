"""The wiring recipes of docs/hosts.md, written out of the SSP packages that
``cosim dist`` ships (cosim.setup.release_loops.LOOPS), so that what a host user types
in is the packages' own data and cannot drift from them: the execution order
(the components in document order, the order our Gauss-Seidel master steps
them), the connection table (with each input's unit and meaning from the
FMU's modelDescription) and the ReferenceSource's parameter values.

scripts/refresh_docs.py rewrites the ``<!-- wiring: LOOP -->`` and
``<!-- wiring: LOOP reference -->`` blocks; tests/test_wiring.py checks them
and runs each recipe in OSP libcosim.
"""

import tempfile
from pathlib import Path

from ..engine.instance import load
from . import scenario as scenario_mod, ssp, ssp_export
from .release_loops import LOOPS

SCENARIO = "bench"


def package(loop, out_path, scenario=SCENARIO):
    """Write the SSP package of ``loop`` (a release_loops.LOOPS stem) with the native FMUs."""
    found = {stem: (actuator, controller) for stem, actuator, controller in LOOPS}
    if loop not in found:
        raise KeyError(f"no loop {loop!r} (have: {', '.join(found)})")
    actuator, controller = found[loop]
    ssp_export.export(out_path, scenario_mod.load(scenario), controller=controller,
                      flavour="native", actuator=actuator)
    return out_path


def _variables(system):
    """{instance: {variable name: model variable}} of an imported package."""
    return {inst: {v.name: v for v in load(path)[0].modelVariables}
            for inst, (_, path) in system.instances.items()}


def order(system):
    """'`a` (FMU), `b` (FMU), ...': the components in execution order."""
    return ", ".join(f"`{inst}` ({model})" for inst, (model, _) in system.instances.items())


def connections(system):
    """The connection table (Markdown): from, to, value references, unit, meaning."""
    variables = _variables(system)
    rows = ["| from | vr | to | vr | unit | what the input is |", "|---|---|---|---|---|---|"]
    for start, end in system.connections:
        (si, sv), (ei, ev) = start.split(".", 1), end.split(".", 1)
        src, dst = variables[si][sv], variables[ei][ev]
        rows.append(f"| `{start}` | {src.valueReference} | `{end}` | {dst.valueReference} | "
                    f"{dst.unit or ''} | {dst.description or ''} |")
    return "\n".join(rows) + "\n"


def reference_parameters(system):
    """The ReferenceSource component's parameter values (Markdown table)."""
    inst = system.source_instance()
    variables = _variables(system)[inst]
    rows = ["| parameter | vr | value | unit | meaning |", "|---|---|---|---|---|"]
    for name, value in system.parameters[inst].items():
        v = variables[name]
        rows.append(f"| `{name}` | {v.valueReference} | {value:g} | {v.unit or ''} | "
                    f"{v.description or ''} |")
    return "\n".join(rows) + "\n"


def tables(system):
    """The execution order, the connection table and, for a package with a
    ReferenceSource, its parameters (Markdown): what the bundle's
    wiring/LOOP.md holds."""
    return f"Execution order: {order(system)}.\n\n{connections(system)}\n" + \
        f"ReferenceSource parameters:\n\n{reference_parameters(system)}"


def block(spec):
    """The Markdown of a ``wiring:`` block: 'LOOP' gives the execution order and
    the connection table, 'LOOP reference' the ReferenceSource's parameters."""
    loop, *what = spec.split()
    with tempfile.TemporaryDirectory() as tmp:
        system = ssp.SspSystem(package(loop, Path(tmp) / f"{loop}.ssp"))
        if what == ["reference"]:
            return reference_parameters(system)
        if what:
            raise KeyError(f"unknown wiring block {spec!r}")
        return f"Execution order: {order(system)}.\n\n{connections(system)}"
