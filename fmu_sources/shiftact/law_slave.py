"""FMI hooks shared by the slaves whose core is the sampled backstepping law
shiftact.ftac.FTACLaw: doStep(t_k, h) samples the inputs at t_k, outputs u_k
(held by the plant over the next step; 0 once de-energised holding has taken
over, shiftact.hold) and advances the estimates to t_k + h.
Mixed in before shiftact.fmi_glue.Fmi2Slave.

Standard library only: this module ships inside the FMU's resources.
"""

from operator import itemgetter

INPUTS = ("x_ref", "x_ref_dot", "x_ref_ddot", "x", "v", "a")


class SampledLawHooks:
    _inputs = None   # itemgetter of the INPUTS' value references, per slave class

    def core_step(self, t, h):
        get = type(self)._inputs
        if get is None:
            get = type(self)._inputs = itemgetter(*[self.INTERFACE.vr(n) for n in INPUTS])
        self.core.step(*get(self.values), h)

    def core_outputs(self):
        return self.core.out
