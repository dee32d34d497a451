"""The stepping-path optimisations of issue 5 change no result.

1. The 25 s bench trace hashes to a frozen checksum. History: the fast FMI
   path, the closure-based plant right-hand side and the FTAC arithmetic were
   proven bit-identical against the trace of the unoptimised commit 65b08cd
   (sha256 c5a1d0a8...0572, RK4 with 10 sub-steps); then the plant integrator
   was replaced (a model-accuracy change, proven in tests/test_integrator.py:
   the bench trace moved by < 2e-11 m in x) and the checksum was frozen
   anew; then two changes of the law itself (the sign of phi'' in
   d(alpha2)/dt, found by the sympy test, and the shipped k2 = k3 = 60 of
   docs/deviations.md) changed the trace and it was frozen again. Any later
   change to the stepping path must keep it. libm's tanh/cos
   enter the trace, so the checksum holds for this platform's libm; a mismatch
   elsewhere should first be checked against test 2.
2. The master's trace equals, bit for bit, the same model code stepped in
   plain Python with the same Gauss-Seidel data flow (cosim.analysis.bench.run_bare,
   the oracle of cosim.analysis.oracle):
   the FMI layer transports values, it never alters them.
"""

import hashlib

import numpy as np
import pytest

from cosim.analysis import bench
from cosim.analysis.runs import run_scenario
from cosim.setup.experiment import prepare

COLUMNS = ["time", "plant.x", "plant.v", "plant.a", "plant.i", "plant.omega", "plant.F_fork",
           "controller.u"]
# sha256 of the float64 (little-endian, row-major) array of COLUMNS of the bench
# trace, 25001 rows, frozen after the law changes listed above.
BENCH_SHA256 = "60b11ed93b80de2d8aa8cde0cf831215cd1b9da3ce784d391d2009a7497d753d"


def trace_hash(frame):
    data = np.ascontiguousarray(frame[COLUMNS].to_numpy(dtype="<f8"))
    return hashlib.sha256(data.tobytes()).hexdigest()


def test_bench_trace_matches_the_frozen_checksum():
    result, frame, _, _ = run_scenario("bench", keep=True)
    assert result.status == "ok"
    assert len(frame) == 25001
    assert trace_hash(frame) == BENCH_SHA256


@pytest.mark.parametrize("stop", [5.6])   # covers the first shift (edge at 5 s)
def test_master_equals_bare_model_loop(stop):
    setup = prepare("bench", stop_time=stop)
    _, frame, _, params = bench.run_master(setup)
    _, xs = bench.run_bare(setup, params)
    x = frame["plant.x"].tolist()
    assert max(x) - min(x) > 0.02            # the fork actually shifted
    assert x == xs
