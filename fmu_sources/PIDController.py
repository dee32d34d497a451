"""FMI adapter of the PID baseline; the law is shiftact.pid. Same inputs and
outputs as FiniteTimeAdaptiveController (x_ref_dot, x_ref_ddot, v, a are
accepted and unused: the PID feeds back the position only).
"""

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import pid
    from shiftact.fmi_glue import Fmi2Slave

_XREF = pid.INTERFACE.vr("x_ref")
_X = pid.INTERFACE.vr("x")


class PIDController(Fmi2Slave):
    INTERFACE = pid.INTERFACE

    def make_core(self, params):
        return pid.PIDLaw(params)

    def core_step(self, t, h):
        self.core.step(self.values[_XREF], self.values[_X], h)

    def core_outputs(self):
        return self.core.out
