"""SSP 1.0 system packages: export a system + scenario, import one back.

An exported ``.ssp`` is self-contained for any SSP tool: SystemStructure.ssd
with the controller, plant and a ReferenceSource component (the scenario's
reference and disturbance as an FMU), their connectors and connections, every
parameter value inline, the default experiment (start, stop, and the step as
the OSP FixedStepAlgorithm annotation that libcosim reads), and the FMUs under
resources/.

On import, a ReferenceSource component becomes the run's scenario signals
again (same shiftact.reference code as the FMU), so the master's summary knows
the reference; every other component runs from the FMU in the archive.
"""

import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description
from shiftact import reference as reference_mod

from . import fmus, system as system_mod
from .scenario import SOURCE_SIGNALS, Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)  # libcosim matches these literal prefixes

SSD_NAME = "SystemStructure.ssd"
SOURCE_FMU = "ReferenceSource"
SOURCE_INSTANCE = "reference"
# ReferenceSource output -> the master-side signal it stands for
SOURCE_OUTPUTS = {"x_ref": "reference.x_ref", "x_ref_dot": "reference.x_ref_dot",
                  "x_ref_ddot": "reference.x_ref_ddot", "F_dist": "disturbance.F"}
assert sorted(SOURCE_OUTPUTS.values()) == sorted(SOURCE_SIGNALS)
_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_EXTRACTED = []


class SspError(system_mod.SystemDescriptionError):
    """An .ssp file is missing, malformed or names something that does not exist."""


def _q(tag):
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def _num(x):
    return repr(float(x))


def is_ssp(path):
    return path is not None and str(path).lower().endswith(".ssp")


# ---------------------------------------------------------------- export
def _variables(md, causalities):
    return [v for v in md.modelVariables if v.causality in causalities and v.type == "Real"]


def _component(elements, inst, fmu_name, md, params):
    comp = ET.SubElement(elements, _q("ssd:Component"), {
        "name": inst, "type": "application/x-fmu-sharedlibrary",
        "source": f"resources/{fmu_name}.fmu"})
    conns = ET.SubElement(comp, _q("ssd:Connectors"))
    for v in _variables(md, ("input", "output")):
        c = ET.SubElement(conns, _q("ssd:Connector"), {"name": v.name, "kind": v.causality})
        ET.SubElement(c, _q("ssc:Real"), {"unit": v.unit} if v.unit else {})
    bindings = ET.SubElement(comp, _q("ssd:ParameterBindings"))
    binding = ET.SubElement(bindings, _q("ssd:ParameterBinding"))
    values = ET.SubElement(binding, _q("ssd:ParameterValues"))
    pset = ET.SubElement(values, _q("ssv:ParameterSet"), {"version": "1.0", "name": inst})
    plist = ET.SubElement(pset, _q("ssv:Parameters"))
    for v in _variables(md, ("parameter",)):
        p = ET.SubElement(plist, _q("ssv:Parameter"), {"name": v.name})
        ET.SubElement(p, _q("ssv:Real"), dict(value=_num(params.get(v.name, v.start)),
                                              **({"unit": v.unit} if v.unit else {})))


def _units(root, mds):
    units = {u.name: u for md in mds for u in md.unitDefinitions}
    if not units:
        return
    node = ET.SubElement(root, _q("ssd:Units"))
    for name in sorted(units):
        b = units[name].baseUnit
        u = ET.SubElement(node, _q("ssc:Unit"), {"name": name})
        attrs = {k: str(getattr(b, k)) for k in _UNIT_EXPONENTS if b and getattr(b, k)}
        if b and b.factor != 1.0:
            attrs["factor"] = _num(b.factor)
        if b and b.offset != 0.0:
            attrs["offset"] = _num(b.offset)
        ET.SubElement(u, _q("ssc:BaseUnit"), attrs)


def build_ssd(system, scenario, parameters, mds):
    """The SystemStructureDescription element for ``system`` plus a ReferenceSource.

    ``mds`` maps FMU name -> model description; ``parameters`` instance -> values.
    """
    root = ET.Element(_q("ssd:SystemStructureDescription"), {
        "version": "1.0", "name": f"shift_actuator_{scenario.name}",
        "generationTool": "cosim export-ssp"})
    sysnode = ET.SubElement(root, _q("ssd:System"), {
        "name": "shift_actuator", "description": scenario.description or scenario.name})
    elements = ET.SubElement(sysnode, _q("ssd:Elements"))
    components = dict(system.components)
    components[SOURCE_INSTANCE] = SOURCE_FMU  # last: in Gauss-Seidel order it samples at t_k
    source_params = reference_mod.to_parameters(scenario.reference, scenario.disturbance)
    for inst, fmu_name in components.items():
        params = source_params if inst == SOURCE_INSTANCE else parameters.get(inst, {})
        _component(elements, inst, fmu_name, mds[fmu_name], params)
    connections = ET.SubElement(sysnode, _q("ssd:Connections"))
    from_source = {sig: f"{SOURCE_INSTANCE}.{out}" for out, sig in SOURCE_OUTPUTS.items()}
    for src, dst in system.connections:
        (se, sc), (ee, ec) = from_source.get(src, src).split(".", 1), dst.split(".", 1)
        ET.SubElement(connections, _q("ssd:Connection"), {
            "startElement": se, "startConnector": sc, "endElement": ee, "endConnector": ec})
    _units(root, [mds[f] for f in set(components.values())])
    exp = ET.SubElement(root, _q("ssd:DefaultExperiment"),
                        {"startTime": "0.0", "stopTime": _num(scenario.stop_time)})
    ann = ET.SubElement(ET.SubElement(exp, _q("ssd:Annotations")), _q("ssc:Annotation"),
                        {"type": "com.opensimulationplatform"})
    algo = ET.SubElement(ann, _q("osp:Algorithm"))
    ET.SubElement(algo, _q("osp:FixedStepAlgorithm"), {"baseStepSize": _num(scenario.step)})
    return root


def export(out_path, scenario, controller="ftac", system_file=None, build_dir=None):
    """Write ``out_path`` (.ssp) for the scenario and controller; returns the FMU names."""
    from .runner import merge
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".ssp":
        raise SspError(f"output file must end in .ssp, got {out_path.name}")
    system = system_mod.load(system_file, controller)
    preset = {"controller": system_mod.CONTROLLERS[controller][1]} \
        if "controller" in system.components else {}
    parameters = merge(preset, scenario.parameters)
    unknown = set(parameters) - set(system.components)
    if unknown:
        raise SspError(f"parameters for unknown instance(s): {', '.join(sorted(unknown))}")
    names = sorted(set(system.components.values()) | {SOURCE_FMU})
    paths = fmus.ensure(names, build_dir=build_dir)
    mds = {n: read_model_description(str(p), validate=False) for n, p in paths.items()}
    for inst, given in parameters.items():
        known = {v.name for v in _variables(mds[system.components[inst]], ("parameter",))}
        bad = sorted(set(given) - known)
        if bad:
            raise SspError(f"{inst} ({system.components[inst]}) has no parameter(s) "
                           f"{', '.join(bad)}")
    root = build_ssd(system, scenario, parameters, mds)
    ET.indent(root)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_NAME, ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        for name, path in paths.items():
            zf.write(path, f"resources/{name}.fmu")
    tmp.replace(out_path)
    return names


# ---------------------------------------------------------------- import
def _cleanup():
    for d in _EXTRACTED:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def schema_errors(ssd_bytes):
    """Messages from validating an SSD (and its inline parameter sets) against
    the SSP 1.0 schemas that fmpy ships; empty when valid."""
    from fmpy.ssp import ssd as fmpy_ssd
    from lxml import etree
    schema_dir = Path(fmpy_ssd.__file__).parent / "schema"
    root = etree.fromstring(ssd_bytes)
    checks = [(root, "SystemStructureDescription.xsd")] + [
        (ps, "SystemStructureParameterValues.xsd")
        for ps in root.iter(f"{{{NS['ssv']}}}ParameterSet")]
    errors = []
    for node, xsd in checks:
        schema = etree.XMLSchema(file=str(schema_dir / xsd))
        if not schema.validate(etree.fromstring(etree.tostring(node))):
            errors += [f"{xsd}: line {e.line}: {e.message}" for e in schema.error_log]
    return errors


class SspSystem:
    """An imported .ssp: the components, connections and parameters our master runs."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise SspError(f"SSP file not found: {self.path}")
        if not zipfile.is_zipfile(self.path):
            raise SspError(f"{self.path} is not an SSP archive (not a ZIP file)")
        self.dir = Path(tempfile.mkdtemp(prefix=f"cosim_ssp_{self.path.stem}_"))
        _EXTRACTED.append(self.dir)
        with zipfile.ZipFile(self.path) as zf:
            zf.extractall(self.dir)
        ssd = self.dir / SSD_NAME
        if not ssd.is_file():
            raise SspError(f"{self.path}: no {SSD_NAME} in the archive")
        errors = schema_errors(ssd.read_bytes())
        if errors:
            raise SspError(f"{self.path}: {SSD_NAME} is not valid SSP 1.0: {errors[0]}")
        self._parse(ET.parse(ssd).getroot())

    def _error(self, msg):
        return SspError(f"{self.path}: {msg}")

    def _parse(self, root):
        sysnode = root.find("ssd:System", NS)
        self.instances = {}        # instance -> (FMU model name, extracted path), document order
        self.parameters = {}
        connectors = {}
        for comp in sysnode.iterfind("ssd:Elements/ssd:Component", NS):
            inst, source = comp.get("name"), comp.get("source")
            path = (self.dir / source).resolve()
            if self.dir.resolve() not in path.parents or not path.is_file():
                raise self._error(f"component {inst!r}: source {source!r} is not in the archive")
            md = read_model_description(str(path), validate=False)
            self.instances[inst] = (md.modelName, path)
            connectors[inst] = {c.get("name"): c.get("kind")
                                for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS)}
            values = {}
            for binding in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                if binding.get("source"):
                    raise self._error(f"component {inst!r}: parameter files (.ssv) are not "
                                      "supported, only inline ParameterValues")
                for p in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet/"
                                          "ssv:Parameters/ssv:Parameter", NS):
                    real = p.find("ssv:Real", NS)
                    if real is None:
                        raise self._error(f"{inst}.{p.get('name')}: only Real parameters are "
                                          "supported")
                    values[p.get("name")] = float(real.get("value"))
            self.parameters[inst] = values
        self.connections = []
        for c in sysnode.iterfind("ssd:Connections/ssd:Connection", NS):
            if len(c):
                raise self._error(f"connection to {c.get('endElement')}.{c.get('endConnector')}"
                                  ": transformations are not supported")
            ends = []
            for side in ("start", "end"):
                elem, conn = c.get(f"{side}Element"), c.get(f"{side}Connector")
                if elem not in connectors or conn not in connectors[elem]:
                    raise self._error(f"connection {side} {elem}.{conn} names no component "
                                      "connector (system-level connectors are not supported)")
                ends.append(f"{elem}.{conn}")
            self.connections.append(tuple(ends))
        exp = root.find("ssd:DefaultExperiment", NS)
        self.start_time = float(exp.get("startTime", 0.0)) if exp is not None else 0.0
        stop = exp.get("stopTime") if exp is not None else None
        self.stop_time = None if stop is None else float(stop)
        step = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/"
                         "osp:FixedStepAlgorithm", NS)
        self.step = None if step is None else float(step.get("baseStepSize"))

    def source_instance(self):
        """Name of the ReferenceSource component, or None."""
        found = [i for i, (m, _) in self.instances.items() if m == SOURCE_FMU]
        if len(found) > 1:
            raise self._error(f"more than one {SOURCE_FMU} component: {', '.join(found)}")
        return found[0] if found else None

    def system(self):
        """(System, FMU name -> path) for the master; a ReferenceSource component's
        outputs become the master's source signals."""
        src = self.source_instance()
        comps = {i: m for i, (m, _) in self.instances.items() if i != src}
        clash = set(comps) & {s.split(".")[0] for s in SOURCE_SIGNALS}
        if clash:
            raise self._error(f"instance name(s) {', '.join(sorted(clash))} are reserved for "
                              "the master's source signals")
        paths = {}
        for inst, (model, path) in self.instances.items():
            if inst != src and paths.setdefault(model, path) != path:
                raise self._error(f"two different FMU files for {model}")
        conns = []
        for a, b in self.connections:
            inst, var = a.split(".", 1)
            if inst == src:
                if var not in SOURCE_OUTPUTS:
                    raise self._error(f"unknown {SOURCE_FMU} output {a}")
                a = SOURCE_OUTPUTS[var]
            conns.append((a, b))
        return system_mod.System(comps, conns, self.path), paths

    def component_parameters(self):
        src = self.source_instance()
        return {i: dict(v) for i, v in self.parameters.items() if i != src and v}

    def scenario(self):
        """The experiment the package describes, as a Scenario."""
        src = self.source_instance()
        if src is None:
            raise self._error(f"no {SOURCE_FMU} component, so no reference to run against; "
                              "give a scenario: cosim run SCENARIO --system FILE.ssp")
        if self.start_time != 0.0:
            raise self._error(f"DefaultExperiment startTime {self.start_time!r}: runs start at 0")
        if self.stop_time is None:
            raise self._error("the DefaultExperiment has no stopTime; give --stop-time")
        p = dict(reference_mod.INTERFACE.defaults(), **self.parameters[src])
        problems = reference_mod.INTERFACE.check_parameters(p) + reference_mod.check_parameters(p)
        if problems:
            raise self._error(f"component {src!r}: {problems[0]}")
        shape = reference_mod.SHAPES[p["shape"]]
        keys = {"square": ("low", "high", "period", "first_edge"),
                "ramp": ("start", "end", "t_start", "t_end")}[shape]
        data = {"name": self.path.stem, "description": f"SSP package {self.path.name}",
                "stop_time": self.stop_time, "step": self.step or 0.001,
                "reference": dict({"type": shape}, **{k: p[k] for k in keys}),
                "disturbance": {"type": "step", "time": p["t_F"], "force": p["F_step"]}
                if p["F_step"] != 0.0 else {"type": "none"},
                "parameters": self.component_parameters()}
        return Scenario(data, self.path)
