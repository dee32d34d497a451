"""A second, independent FMI importer: OSP libcosim runs plant + controller with
the same connections; its trace must equal our Jacobi trace."""

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from cosim.analysis.runs import run_scenario  # noqa: E402
from cosim.engine import libcosim  # noqa: E402
from cosim.setup import flavours, scenario as scenario_mod, system as system_mod  # noqa: E402
from cosim.setup.experiment import prepare  # noqa: E402


def _traces(scenario, stop, step, flavour="python"):
    """Our Jacobi trace and libcosim's, both over the Python or both over the native FMUs."""
    scen = scenario_mod.load(scenario)
    paths = flavours.ensure(sorted(set(system_mod.load(None, "ftac").components.values())),
                            flavour)
    result, frame, _, _ = run_scenario(scen, stop_time=stop, step=step, algorithm="jacobi",
                                       fmu_paths=paths, flavour=flavour)
    assert result.status == "ok"
    exp = prepare(scen, fmu_paths=paths, flavour=flavour)
    cols, theirs = libcosim.trace(exp.fmu_files(), scen.components(), exp.system.connections,
                                  result.parameters, stop, step)
    ours = frame[cols].to_numpy()[1:]       # libcosim cannot show t_0
    assert ours.shape == theirs.shape and np.array_equal(ours[:, 0], theirs[:, 0])
    return cols, ours, theirs


def _worst_relative(ours, theirs):
    scale = np.max(np.abs(ours[:, 1:]), axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.max(np.abs(ours[:, 1:] - theirs[:, 1:]), axis=0) / scale))


@pytest.mark.parametrize("flavour", ["python", "native"])
def test_libcosim_equals_our_jacobi_trace(flavour):
    # 2^-9 s = 1953125 ns is exact both in binary and on libcosim's integer-ns
    # clock, so both masters hand the FMUs the very same (t, h) doubles.
    cols, ours, theirs = _traces("slope", 1.0, 2.0 ** -9, flavour)
    assert _worst_relative(ours, theirs) <= 1e-12
    assert np.array_equal(ours, theirs)     # in fact bit for bit


@pytest.mark.slow
def test_at_1ms_the_only_difference_is_libcosims_clock(request):
    """libcosim steps from t_k = k*1e6 ns / 1e9 with h_k = t_(k+1) - t_k, which
    differs from our k*0.001 and 0.001 in the last bits; the closed loop
    amplifies that to ~1e-10 of the duty's range. Fed libcosim's clock, our
    master gives libcosim's trace exactly."""
    cols, ours, theirs = _traces("bench", 5.6, 1e-3)
    assert _worst_relative(ours, theirs) <= 1e-8

    request.getfixturevalue("libcosim_clock")
    cols, ours, theirs = _traces("bench", 5.6, 1e-3)
    assert _worst_relative(ours, theirs) <= 1e-12
    assert np.array_equal(ours, theirs)
