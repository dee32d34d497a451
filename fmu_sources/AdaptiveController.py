"""FMI adapter of the conventional adaptive controller (shiftact.adaptive: the
FTAC law with beta = 1). Same inputs, outputs and step semantics as
FiniteTimeAdaptiveController.
"""

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import adaptive
    from shiftact.fmi_glue import Fmi2Slave
    from shiftact.law_slave import SampledLawHooks


class AdaptiveController(SampledLawHooks, Fmi2Slave):
    INTERFACE = adaptive.INTERFACE

    def make_core(self, params):
        return adaptive.make_law(params)
