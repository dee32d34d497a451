"""The scenario's in-process source components step exactly like the
ReferenceSource FMU that stands for them in SSP packages."""

import pytest

from cosim.engine.instance import FmuInstance
from cosim.setup import scenario as scenario_mod, system
from cosim.setup.ssp import SOURCE_OUTPUTS
from shiftact import reference


def test_scenario_sources_equal_the_reference_source_fmu(fmu_paths):
    scen = scenario_mod.load("square")            # square wave and a step force at 6 s
    fmu = FmuInstance("reference", fmu_paths["ReferenceSource"])
    fmu.initialize(0.0, None, reference.to_parameters(scen.reference, scen.disturbance))
    sources = scen.components()
    reads = []
    for out, signal in SOURCE_OUTPUTS.items():
        inst, name = signal.split(".")
        reads.append((fmu.port([out]).get, sources[inst].port([name]).get))
    for src in sources.values():
        src.initialize(0.0, None, {})
    h, edges = 1e-3, 0
    try:
        for k in range(6500):
            for fmu_get, src_get in reads:
                assert list(fmu_get()) == list(src_get()), (k, fmu_get(), src_get())
            before = sources["disturbance"].values
            for comp in (fmu, *sources.values()):
                comp.do_step(k * h, h)
            edges += sources["disturbance"].values != before
    finally:
        fmu.close()
    assert edges == 1                              # the force step was crossed


def test_no_fmu_instance_takes_a_source_name(tmp_path):
    path = tmp_path / "system.toml"
    path.write_text('connections = []\n[components.disturbance]\nfmu = "ShiftActuatorPlant"\n')
    with pytest.raises(system.SystemDescriptionError, match="disturbance are reserved"):
        system.load(path)
