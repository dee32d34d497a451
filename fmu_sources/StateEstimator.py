"""FMI adapter of the state estimator; the designs are shiftact.estimator.

doStep(t_k, h) reads x_meas(t_k), i_meas(t_k) and the duty u_(k-1) held over
the last step, and outputs the estimate at t_k (given the samples up to t_k),
so a controller after it in the Gauss-Seidel order uses it at t_k.
"""

from operator import itemgetter

from _isolated_import import isolated

with isolated(__file__):
    from shiftact import estimator
    from shiftact.fmi_glue import Fmi2Slave

_INPUTS = itemgetter(*[estimator.INTERFACE.vr(n) for n in ("x_meas", "i_meas", "u")])


class StateEstimator(Fmi2Slave):
    INTERFACE = estimator.INTERFACE

    def make_core(self, params):
        return estimator.StateEstimator(params)

    def check_parameters(self, params):
        return estimator.check_parameters(params)

    def core_step(self, t, h):
        x_meas, i_meas, u = _INPUTS(self.values)
        self.core.update(x_meas, i_meas, u, h)

    def core_outputs(self):
        return self.core.outputs()
