"""FMI adapter of the scenario signals; the generators are shiftact.reference.

Outputs after doStep(t, h) are the signals at t + h (at t_0 after
initialization), so a controller reading them at t_k sees what the master's
own sources give at t_k.
"""

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import reference
    from shiftact.fmi_glue import Fmi2Slave


class ReferenceSource(Fmi2Slave):
    INTERFACE = reference.INTERFACE

    def make_core(self, params):
        return reference.ReferenceSignals(params, self.time)

    def check_parameters(self, params):
        return reference.check_parameters(params)

    def core_step(self, t, h):
        self.core.advance(t + h)

    def core_outputs(self):
        return self.core.outputs()
