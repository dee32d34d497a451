"""FMI hooks shared by the slaves whose core is the sampled backstepping law
shiftact.ftac.FTACLaw: doStep(t_k, h) samples the inputs at t_k, outputs u_k
(held by the plant over the next step) and advances the estimates to t_k + h.
Mixed in before shiftact.fmi_glue.Fmi2Slave.

Standard library only: this module ships inside the FMU's resources.
"""

INPUTS = ("x_ref", "x_ref_dot", "x_ref_ddot", "x", "v", "a")


class SampledLawHooks:
    _input_vrs = None

    def core_step(self, t, h):
        if self._input_vrs is None:
            self._input_vrs = [self.INTERFACE.vr(n) for n in INPUTS]
        v = self.values
        self.core.compute(*[v[i] for i in self._input_vrs])
        self.core.adapt(h)

    def core_outputs(self):
        return self.core.out
