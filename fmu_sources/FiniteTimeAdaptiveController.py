"""FMI adapter of the finite-time adaptive controller; the law is shiftact.ftac.

doStep(t_k, h) samples the inputs at t_k, outputs u_k (held by the plant over
the next step) and advances the estimates to t_k + h.
"""

from operator import itemgetter

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import ftac
    from shiftact.fmi_glue import Fmi2Slave

_INPUTS = itemgetter(*[ftac.INTERFACE.vr(n) for n in ("x_ref", "x_ref_dot", "x_ref_ddot",
                                                       "x", "v", "a")])


class FiniteTimeAdaptiveController(Fmi2Slave):
    INTERFACE = ftac.INTERFACE

    def make_core(self, params):
        return ftac.FTACLaw(params)

    def core_step(self, t, h):
        self.core.compute(*_INPUTS(self.values))
        self.core.adapt(h)

    def core_outputs(self):
        return self.core.out
