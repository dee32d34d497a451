"""FMI adapter of the conventional adaptive controller (shiftact.adaptive: the
FTAC law with beta = 1). Same inputs, outputs and step semantics as
FiniteTimeAdaptiveController.
"""

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import adaptive
    from shiftact.fmi_glue import Fmi2Slave

_IN = [adaptive.INTERFACE.vr(n) for n in ("x_ref", "x_ref_dot", "x_ref_ddot", "x", "v", "a")]


class AdaptiveController(Fmi2Slave):
    INTERFACE = adaptive.INTERFACE

    def make_core(self, params):
        return adaptive.make_law(params)

    def core_step(self, t, h):
        v = self.values
        self.core.compute(*[v[i] for i in _IN])
        self.core.adapt(h)

    def core_outputs(self):
        return self.core.out
