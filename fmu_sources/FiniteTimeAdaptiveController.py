"""FMI adapter of the finite-time adaptive controller; the law is shiftact.ftac,
the step semantics are shiftact.law_slave's.

doStep(t_k, h) samples the inputs at t_k, outputs u_k (held by the plant over
the next step) and advances the estimates to t_k + h.
"""


from _isolated_import import isolated

with isolated(__file__):
    from shiftact import ftac
    from shiftact.fmi_glue import Fmi2Slave
    from shiftact.law_slave import SampledLawHooks


class FiniteTimeAdaptiveController(SampledLawHooks, Fmi2Slave):
    INTERFACE = ftac.INTERFACE

    def make_core(self, params):
        return ftac.FTACLaw(params)
