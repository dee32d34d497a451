"""The raw-ctypes FMI path keeps the FMUs' checks and the master's error messages."""

import math

import pytest

from cosim import cli
from cosim.engine.instance import FmuError
from cosim.setup.experiment import prepare


@pytest.fixture()
def sim():
    # the pythonfmu FMUs: they take a non-finite input and refuse the next step, the path
    # these tests follow (the native twins refuse it at fmi2SetReal already)
    s = prepare("bench", stop_time=0.01, flavour="python").simulation()
    s.initialize(0.0, 1.0)
    yield s
    s.close()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_refuses_the_next_step(sim, bad):
    plant = sim.instances["plant"]
    port = plant.port(["u", "F_dist"])
    port.set([0.2, 0.0])
    plant.do_step(0.0, 1e-3)                      # finite inputs: fine
    port.set([bad, 0.0])
    assert port.get() == [0.2, 0.0]               # the bad value was not taken
    # the FMU's reason reaches the message only when its logging is on (issue 3);
    # the refusal itself must come through the raw status check
    with pytest.raises(FmuError, match=r"^plant: fmi2DoStep at t = 0.001 s failed "
                                       r"\(fmi2DoStep failed with status [234] "):
        plant.do_step(1e-3, 1e-3)


def test_finite_input_after_a_bad_one_is_accepted(sim):
    plant = sim.instances["plant"]
    port = plant.port(["u"])
    port.set([math.nan])
    port.set([0.1])                               # replaces the bad value
    plant.do_step(0.0, 1e-3)
    assert plant.port(["u"]).get() == [0.1]


def test_time_mismatch_is_refused(sim):
    ctrl = sim.instances["controller"]
    with pytest.raises(FmuError, match=r"^controller: fmi2DoStep at t = 0.5 s failed"):
        ctrl.do_step(0.5, 1e-3)                   # the FMU is at t = 0
    ctrl.do_step(0.0, 1e-3)                       # and still steps from where it is


@pytest.mark.parametrize("argv", [["--rtf", "2"], ["--realtime", "--rtf", "0"]])
def test_bad_pacing_flags_exit_2(argv, capsys):
    assert cli.main(["run", "bench", "--stop-time", "0.01", *argv]) == 2
    assert "rtf" in capsys.readouterr().err


def test_a_repeated_input_keeps_the_last_value(sim):
    """pythonfmu passes value references as given: NaN then a finite value for the
    same input in one call must leave the finite one, and no refusal pending."""
    plant = sim.instances["plant"]
    vr = plant.vr("u")
    port = plant.port(["u", "u"])
    assert port.vrs[:] == [vr, vr]
    port.set([math.nan, 0.3])
    plant.do_step(0.0, 1e-3)
    assert plant.port(["u"]).get() == [0.3]


def test_a_component_without_connected_inputs_steps(tmp_path):
    from cosim.analysis.runs import run_scenario
    system = tmp_path / "open_loop.toml"
    system.write_text('connections = [["controller.u", "plant.u"]]\n'
                      '[components.controller]\nfmu = "{controller}"\n'
                      '[components.plant]\nfmu = "ShiftActuatorPlant"\n')
    result, frame, _, _ = run_scenario("bench", stop_time=0.01, system_file=system)
    assert result.status == "ok" and len(frame) == 11
