"""Native FMU states cannot be forged (docs/robustness.md, "FMU states").

Real states come from the bench with position sensing and the real loads (a
3-sample sensor delay, so the delay line and the Kalman design are not
trivial), taken 30 ms into the first shift; the reference FMU's from a square
wave with a force step. tests/_state_fuzz.py forges each of them word by word
in a fresh process, against the FMUs as built and against an AddressSanitizer
+ UndefinedBehaviorSanitizer build of the same sources: a crash or a
sanitizer report fails the test.
"""

import ctypes
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from _state_fuzz import CHECKSUM_OFFSET, checksum
from _tiers import first_fast
from cosim.engine.instance import FmuInstance
from cosim.setup import compilers, native_fmus
from cosim.setup.actuator import Actuator
from cosim.setup.experiment import prepare

WORKER = Path(__file__).with_name("_state_fuzz.py")
CAPTURE = 5.03              # s: 30 ms after the bench's first shift starts
DELAY = {"plant": {"sensor_delay": 3.0}}
REFERENCE = {"F_step": 20.0, "t_F": 2.0}
ERROR = 3
# (label, FMU, controller, estimator) of each state: the plant and the Kalman
# estimator from the FTAC run, each controller from its own run
CASES = [("plant", "ShiftActuatorPlant", "ftac", "kalman"),
         ("kalman", "StateEstimator", "ftac", "kalman"),
         ("levant", "StateEstimator", "ftac", "levant"),
         ("ftac", "FiniteTimeAdaptiveController", "ftac", "kalman"),
         ("adaptive", "AdaptiveController", "adaptive", "kalman"),
         ("pid", "PIDController", "pid", "kalman"),
         ("reference", "ReferenceSource", None, None)]
# fields each fuzz must see refused by name: the model's own checks fired
FIELDS = {"plant": {"sensors.head", "sensors.delay", "ns", "nwin", "two_mass", "y", "state"},
          "kalman": {"matrix A", "matrix K", "ny", "designed", "z"},
          "levant": {"kalman", "lz", "out"},
          "ftac": {"have_grad"}, "adaptive": {"have_grad"},
          "pid": {"have_y_prev", "i"},
          "reference": {"ramp", "force", "t"}}
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


class Capture:
    """A master observer that serializes every FMU instance's state at ``at``."""

    per_step = True   # the master hands over one row at a time: the state is at ``at``

    def __init__(self, sim, at):
        self.sim, self.at, self.states = sim, at, {}

    def begin(self, t0, h, n, values):
        pass

    def rows(self, block):
        if self.states or block[-1, 0] < self.at - 1e-9:
            return
        for comp in self.sim.instances.values():
            if isinstance(comp, FmuInstance):
                state = comp.fmu.getFMUstate()
                self.states[comp.md.modelName] = comp.fmu.serializeFMUstate(state)
                comp.fmu.freeFMUstate(state)

    def end(self):
        pass


def bench_states(paths, controller, estimator):
    exp = prepare("bench", controller, actuator=Actuator("position", "real", estimator),
                  overrides=DELAY, stop_time=CAPTURE + 0.01, fmu_paths=paths)
    sim = exp.simulation()
    try:
        capture = Capture(sim, CAPTURE)
        res = sim.run(exp.stop_time, exp.step, [capture])
    finally:
        sim.close()
    assert res.status == "ok", res.reason
    return capture.states


def reference_state(path):
    fi = FmuInstance("reference", path)
    try:
        fi.initialize(0.0, None, REFERENCE)
        for k in range(round(CAPTURE / 1e-3)):
            fi.do_step(k * 1e-3, 1e-3)
        state = fi.fmu.getFMUstate()
        data = fi.fmu.serializeFMUstate(state)
        fi.fmu.freeFMUstate(state)
    finally:
        fi.close()
    return data


def capture_states(paths):
    """{label: serialized state} of every case."""
    runs, out = {}, {}
    for label, name, controller, estimator in CASES:
        if controller is None:
            out[label] = reference_state(paths[name])
            continue
        if (controller, estimator) not in runs:
            runs[controller, estimator] = bench_states(paths, controller, estimator)
        out[label] = runs[controller, estimator][name]
    return out


@pytest.fixture(scope="module")
def states(native_paths):
    return capture_states(native_paths)


def sanitizer_runtime():
    """(compiler, libasan path) or the reason there is none."""
    found = compilers.sanitizing()   # the first in cosim.setup.compilers.ORDER with libasan
    if found is None:
        return None, "no compiler with an AddressSanitizer runtime (.ci/run installs gcc's)"
    return (found[0][0], found[1]), None


class SanitizedBuilds(dict):
    """{FMU: unzipped FMU with its linux64 binary built with ASan + UBSan}, each
    built when first asked for (the inner loop fuzzes one FMU under the
    sanitizers: one build, not six); ``lib`` is the runtime to preload into
    the worker."""

    def __init__(self, cc, lib, native_unzipped, tmp_path_factory):
        super().__init__()
        self.cc, self.lib = cc, lib
        self.unzipped, self.factory = native_unzipped, tmp_path_factory

    def __missing__(self, name):
        files, cfiles, _, _ = native_fmus.source_files(name)
        src = self.factory.mktemp(f"asan_src_{name}")
        for fname, data in files.items():
            (src / fname).write_bytes(data)
        dest = self.factory.mktemp(f"asan_{name}")
        shutil.copytree(self.unzipped[name], dest, dirs_exist_ok=True)
        so = dest / "binaries" / "linux64" / f"{name}.so"
        cmd = [self.cc, "-std=c99", "-O1", "-g", "-ffp-contract=off", "-fPIC", "-shared",
               *SANITIZE, "-I", str(src), "-o", str(so)] + [str(src / c) for c in cfiles] \
            + ["-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        self[name] = dest
        return dest


@pytest.fixture(scope="module")
def sanitized(native_unzipped, tmp_path_factory):
    runtime, why = sanitizer_runtime()
    if runtime is None:
        pytest.skip(why)
    return SanitizedBuilds(*runtime, native_unzipped, tmp_path_factory)


def fuzz(folder, name, data, tmp_path, env=None):
    """The worker's summary; fails naming the forgery that crashed it."""
    state_file, progress = tmp_path / "state.bin", tmp_path / "progress.txt"
    state_file.write_bytes(data)
    proc = subprocess.run([sys.executable, str(WORKER), str(folder), name, str(state_file),
                           str(progress)], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, **(env or {})), cwd=str(Path(__file__).parent))
    last = progress.read_text().strip() if progress.exists() else "before the first forgery"
    assert proc.returncode == 0, (f"the FMU crashed the host (exit {proc.returncode}) at "
                                  f"{last}:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.splitlines()[-1])


def assert_guarantees(label, summary):
    outcomes, reasons = summary["outcomes"], summary["reasons"]
    assert not summary["violations"], summary["violations"]
    assert outcomes.get("refused", 0) > 0 and outcomes.get("stepped", 0) > 0, outcomes
    missing = FIELDS[label] - set(reasons)
    assert not missing, (missing, sorted(reasons))


@pytest.mark.parametrize("label", [c[0] for c in CASES])
def test_forged_states_are_refused_or_step_cleanly(states, native_unzipped, tmp_path, label):
    name = dict((c[0], c[1]) for c in CASES)[label]
    assert_guarantees(label, fuzz(native_unzipped[name], name, states[label], tmp_path))


# the inner loop: the Kalman estimator's state (matrices and the sizes that index
# them) under the sanitizers; test_forged_states_are_refused_or_step_cleanly fuzzes
# every FMU's state there without them
@pytest.mark.parametrize("label", first_fast(["kalman"] + [c[0] for c in CASES
                                                           if c[0] != "kalman"]))
def test_forged_states_under_address_and_undefined_behaviour_sanitizers(states, sanitized,
                                                                        tmp_path, label):
    name = dict((c[0], c[1]) for c in CASES)[label]
    env = {"LD_PRELOAD": sanitized.lib, "ASAN_OPTIONS": "detect_leaks=0:halt_on_error=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    assert_guarantees(label, fuzz(sanitized[name], name, states[label], tmp_path, env))


def test_the_checksum_is_zlibs_crc32_and_catches_every_changed_byte(states, native_paths):
    """Every byte changed (without sealing the checksum again) is refused by the
    checksum, in a state of every FMU; the checksum is zlib.crc32 of the state
    with its own 4 bytes zero."""
    for label, name, _, _ in CASES:
        data = states[label]
        assert int.from_bytes(data[CHECKSUM_OFFSET:CHECKSUM_OFFSET + 4], "little") == checksum(data)
        fi = FmuInstance("dut", native_paths[name])
        try:
            fi.initialize(0.0, None, {})
            raw = fi.fmu.dll.fmi2DeSerializeFMUstate
            step = max(1, len(data) // 1500)
            for off in list(range(0, len(data), step)) + [len(data) - 1]:
                if CHECKSUM_OFFSET <= off < CHECKSUM_OFFSET + 4:
                    continue
                forged = bytearray(data)
                forged[off] ^= 0x01 << (off % 8)
                state = ctypes.c_void_p()
                buf = ctypes.create_string_buffer(bytes(forged), len(data))
                status = raw(fi.fmu.component, buf, len(data), ctypes.byref(state))
                assert status == ERROR and not state.value, (label, off)
                text = fi.messages[-1][1]
                assert "checksum" in text or off < CHECKSUM_OFFSET, (label, off, text)
        finally:
            fi.close()


@pytest.mark.parametrize("name", native_fmus.available())
def test_a_state_saved_in_every_instance_state_is_accepted(native_paths, name):
    """No false alarm: a state saved before the model is built, in initialization
    mode before and after the outputs were read (which builds it), after steps
    and after fmi2Terminate restores into a fresh instance (fmpy raises on
    fmi2Error)."""
    fi = FmuInstance("dut", native_paths[name])
    other = FmuInstance("other", native_paths[name])
    try:
        fmu = fi.fmu
        fmu.instantiate(callbacks=fi._callbacks, loggingOn=True)
        other.fmu.instantiate(callbacks=other._callbacks, loggingOn=True)
        outputs = [fi.vr(n) for n in fi.names("output")]
        saved = []

        def save():
            state = fmu.getFMUstate()
            saved.append(fmu.serializeFMUstate(state))
            fmu.freeFMUstate(state)

        save()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        save()
        fmu.getReal(outputs)
        save()
        fmu.exitInitializationMode()
        save()
        for k in range(20):
            fmu.doStep(k * 1e-3, 1e-3)
        save()
        fmu.terminate()
        save()
        for data in saved:
            state = other.fmu.deSerializeFMUstate(data)
            other.fmu.setFMUstate(state)
            other.fmu.freeFMUstate(state)
    finally:
        fi.fmu.freeInstance()
        other.fmu.freeInstance()
