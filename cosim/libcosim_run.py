"""Run the same system in OSP libcosim (PyPI libcosimpy): a second, independent
FMI importer and master for cross-checking ours.

libcosim's fixed-step algorithm steps every slave from the values of the last
communication point (Jacobi). FMU-to-FMU connections are libcosim
connections; the master's sources (reference, disturbance) are written
before each step through an override manipulator; parameters are libcosim
initial values. Row k of the trace holds, as in ours, the outputs at t_k
(k >= 1: libcosim initializes on the first step, so t_0 is not observable).
"""

import numpy as np
from fmpy import read_model_description

from .scenario import SOURCE_SIGNALS


class LibcosimError(RuntimeError):
    pass


def _check(ok, what):
    if not ok:
        from libcosimpy._internal import get_last_error_message
        raise LibcosimError(f"libcosim: {what} failed: {get_last_error_message()}")


def run(system, fmu_paths, scenario, parameters, stop_time, step, start_time=0.0):
    """(columns, array): rows for t_1 .. t_n, columns 'time' + every FMU output."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    if start_time != 0.0:
        raise LibcosimError("this driver starts libcosim at t = 0 only")
    n = round((stop_time - start_time) / step)
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(round(step * 1e9))  # ns
    slaves, index, refs, outputs = [], {}, {}, {}
    for inst, fmu in system.components.items():
        path = str(fmu_paths[fmu])
        slave = CosimLocalSlave(fmu_path=path, instance_name=inst)
        slaves.append(slave)  # keep alive as long as the execution
        index[inst] = ex.add_local_slave(slave)
        _check(index[inst] >= 0, f"adding {inst} ({path})")
        md = read_model_description(path, validate=False)
        refs[inst] = {v.name: v.valueReference for v in md.modelVariables}
        outputs[inst] = [v.name for v in md.modelVariables if v.causality == "output"]
    for inst, params in parameters.items():
        for name, value in params.items():
            _check(ex.real_initial_value(index[inst], refs[inst][name], float(value)),
                   f"initial value {inst}.{name}")
    driven = []  # (source signal, slave index, value reference)
    for src, dst in system.connections:
        d_inst, d_var = dst.split(".", 1)
        if src in SOURCE_SIGNALS:
            driven.append((src, index[d_inst], refs[d_inst][d_var]))
            continue
        s_inst, s_var = src.split(".", 1)
        _check(ex.connect_real_variables(index[s_inst], refs[s_inst][s_var], index[d_inst],
                                         refs[d_inst][d_var]) == 0, f"connecting {src} -> {dst}")
    manip = CosimManipulator.create_override()
    _check(ex.add_manipulator(manip), "adding the override manipulator")
    observer = CosimObserver.create_last_value()
    _check(ex.add_observer(observer), "adding the observer")

    columns = ["time"] + [f"{inst}.{o}" for inst in outputs for o in outputs[inst]]
    out = np.empty((n, len(columns)))
    for k in range(n):
        src = scenario.sources(start_time + k * step)
        for name, slave_index, vr in driven:
            _check(manip.slave_real_values(slave_index, [vr], [src[name]]), f"setting {name}")
        _check(ex.step(), f"step {k} (t = {start_time + k * step:.6g} s)")
        row = [start_time + (k + 1) * step]
        for inst, names in outputs.items():
            row += observer.last_real_values(index[inst], [refs[inst][o] for o in names])
        out[k] = row
    return columns, out
