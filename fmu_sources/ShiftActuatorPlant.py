"""FMI adapter of the shift-actuator plant; the physics is shiftact.plant."""

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import plant
    from shiftact.fmi_glue import Fmi2Slave

_U = plant.INTERFACE.vr("u")
_F = plant.INTERFACE.vr("F_dist")


class ShiftActuatorPlant(Fmi2Slave):
    INTERFACE = plant.INTERFACE

    def make_core(self, params):
        return plant.ActuatorPlant(params)

    def check_parameters(self, params):
        return plant.check_geometry(params)

    def core_step(self, t, h):
        self.core.step(self.values[_U], self.values[_F], h)

    def core_outputs(self):
        return self.core.outputs()
