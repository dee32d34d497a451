"""One FMI 2.0 co-simulation instance of any FMU, driven through the raw
fmi2 functions with our own callbacks, so every status is the probe's to
judge (nothing raises, nothing is retried).

Knows nothing of this project's models: variables, start values and the
default experiment come from the modelDescription. Inputs follow a
deterministic excitation around their start values, so two runs of one FMU
are comparable output for output.
"""

import ctypes
import math
from pathlib import Path
from urllib.parse import quote

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
)

from ..engine.names import identifier

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = 0, 1, 2, 3, 4, 5
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
CO_SIMULATION = 1


def ok(status):
    """fmi2OK or fmi2Warning: the call did what it was asked. Anything else,
    a value outside the fmi2Status enumeration (0..5) too, did not."""
    return status in (OK, WARNING)


def status_name(status):
    """'fmi2Error', or '-1 (not an fmi2Status)' for a value outside 0..5."""
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else \
        f"{status} (not an fmi2Status)"


class Callbacks:
    """fmi2CallbackFunctions that record messages (their printf arguments
    formatted, cosim.engine.instance.attach_logger) and count allocations."""

    def __init__(self):
        from ..engine.instance import attach_logger
        self.messages = []          # (status, category, text)
        self.live = {}              # address -> size
        self.allocations = 0

        def allocate(n, size):
            p = calloc(n, size)
            self.live[p] = n * size
            self.allocations += 1
            return p

        def release(p):
            if p is not None:
                self.live.pop(p, None)
                free(p)

        self.struct = fmi2CallbackFunctions()
        self._keep = (fmi2CallbackAllocateMemoryTYPE(allocate),
                      fmi2CallbackFreeMemoryTYPE(release))
        self.struct.allocateMemory, self.struct.freeMemory = self._keep
        self.env = attach_logger(self.struct, self)

    def _log(self, status, message, category):
        self.messages.append((status, (category or b"").decode("utf-8", "replace"),
                              (message or b"").decode("utf-8", "replace")))

    def errors(self):
        return [text for status, _, text in self.messages if not ok(status) and status != DISCARD]


def serialize(raw, state):
    """(status, bytes) of an FMU state; ``raw(fname, *args)`` calls the FMU's function."""
    size = ctypes.c_size_t()
    status = raw("fmi2SerializedFMUstateSize", state, ctypes.byref(size))
    if status != OK:
        return status, b""
    buf = (ctypes.c_char * size.value)()
    status = raw("fmi2SerializeFMUstate", state, buf, size)
    return status, bytes(buf)


def deserialize(raw, data):
    """(status, state) of fmi2DeSerializeFMUstate: a refusal is the caller's to judge."""
    state = ctypes.c_void_p()
    status = raw("fmi2DeSerializeFMUstate", ctypes.create_string_buffer(data, len(data)),
                 len(data), ctypes.byref(state))
    return status, state


def uri_forms(folder):
    """Every spelling of a resource folder's URI that FMI 2.0 (RFC 8089) allows."""
    p = folder.as_posix()
    return {"file:///": folder.as_uri(),
            "file:/": "file:" + quote(p),
            "file://localhost/": "file://localhost" + quote(p),
            "FILE://LOCALHOST/": "FILE://LOCALHOST" + quote(p),
            "every byte escaped": "file://" + "".join(
                "/" if c == "/" else "".join(f"%{b:02X}" for b in c.encode()) for c in p)}


class Fmu:
    """What every instance of one unzipped FMU shares: its description and variables."""

    def __init__(self, md, unzipdir):
        self.md, self.unzipdir = md, str(unzipdir)
        self.declared = md.coSimulation.modelIdentifier
        self.reals = {c: [v for v in md.modelVariables if v.type == "Real" and v.causality == c]
                      for c in ("input", "output", "parameter")}
        self.outputs = self.reals["output"]
        self.inputs = self.reals["input"]
        de = md.defaultExperiment
        self.start = float(de.startTime) if de and de.startTime else 0.0
        stop = float(de.stopTime) if de and de.stopTime else self.start + 1.0
        step = float(de.stepSize) if de and de.stepSize else None
        # probes run a short stretch of the default experiment on its own grid
        self.step = step or (stop - self.start) / 100 or 1e-3
        self.stop = stop
        self.steps = max(1, round((stop - self.start) / self.step))   # of the experiment

    @property
    def model(self):
        """The modelIdentifier, once checked to be a plain C identifier (else
        UnsafeName, which fails the probe that asked): it names the binary."""
        return identifier(self.declared)

    def library(self):
        """The binary for this platform, loaded once per process (ctypes caches
        nothing, the dynamic loader does): only the functions a probe calls
        need to exist, so a binary missing some is still probed."""
        lib = ctypes.CDLL(str(Path(self.unzipdir) / "binaries" / "linux64" / f"{self.model}.so"))
        lib.fmi2Instantiate.restype = ctypes.c_void_p
        return lib

    def resource_uri(self):
        return (Path(self.unzipdir) / "resources").as_uri()


class Dut:
    """One instance with status-returning raw calls."""

    def __init__(self, fmu, resources=None, guid=None, kind=CO_SIMULATION, logging=True,
                 callbacks=True, name="dut"):
        self.f = fmu
        self.dll = fmu.library()
        self.cb = Callbacks()
        uri = fmu.resource_uri() if resources is None else resources
        self.c = self.dll.fmi2Instantiate(
            name.encode(), kind, (fmu.md.guid if guid is None else guid).encode(),
            uri.encode() if uri else None, ctypes.byref(self.cb.struct) if callbacks else None,
            0, int(logging))
        self.c = ctypes.c_void_p(self.c) if self.c else None
        self.k = 0                  # communication steps taken
        self.discarded = None       # the time of a doStep that returned fmi2Discard

    def raw(self, fname, *args):
        return getattr(self.dll, fname)(self.c, *args)

    def set_reals(self, variables, values):
        vrs = [v.valueReference for v in variables]
        return self.raw("fmi2SetReal", (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                        (ctypes.c_double * len(vrs))(*values))

    def get_reals(self, variables):
        """(status, values) of fmi2GetReal."""
        vrs = [v.valueReference for v in variables]
        buf = (ctypes.c_double * max(len(vrs), 1))()
        return (self.raw("fmi2GetReal", (ctypes.c_uint * len(vrs))(*vrs), len(vrs), buf),
                list(buf)[:len(vrs)])

    def setup(self, start=None):
        start = self.f.start if start is None else start
        return self.raw("fmi2SetupExperiment", 0, ctypes.c_double(0.0), ctypes.c_double(start),
                        0, ctypes.c_double(0.0))

    def initialize(self):
        """Setup, initialization mode and exit; the first failing status, or OK."""
        for status in (lambda: self.setup(), lambda: self.raw("fmi2EnterInitializationMode"),
                       lambda: self.raw("fmi2ExitInitializationMode")):
            s = status()
            if not ok(s):
                return s
        self.k, self.discarded = 0, None
        return OK

    @property
    def position(self):
        """Where the run is: (steps taken, time of an fmi2Discard or None),
        what an FMU state taken now carries along."""
        return self.k, self.discarded

    @position.setter
    def position(self, value):
        self.k, self.discarded = value

    def step(self, t, h):
        return self.raw("fmi2DoStep", ctypes.c_double(t), ctypes.c_double(h), 1)

    def inputs_at(self, t):
        """A deterministic excitation of every Real input around its start value."""
        return [(float(v.start) if v.start is not None else 0.0)
                * (1.0 + 0.3 * math.sin(7.0 * t + j)) + 0.01 * math.sin(3.0 * t)
                for j, v in enumerate(self.f.inputs)]

    @property
    def t(self):
        """The FMU time: start + k h after k steps (no accumulated rounding)."""
        return self.f.start + self.k * self.f.step

    def run(self, steps):
        """``steps`` communication steps of the FMU's grid, at most to the end of
        its default experiment: the Real outputs after each, or a string saying
        which call failed (a probe's reason). fmi2Discard ends the run: the
        FMU asks the master to stop there (FMI 2.0 §4.2.3); ``discarded``
        says where."""
        trace, h = [], self.f.step
        if self.discarded is not None:      # the FMU ended the run: nothing more to step
            return trace
        for _ in range(min(steps, self.f.steps - self.k)):
            t = self.t
            if self.f.inputs and not ok(self.set_reals(self.f.inputs, self.inputs_at(t))):
                return f"fmi2SetReal of the inputs at t = {t:g} failed"
            status = self.step(t, h)
            if status == DISCARD:
                self.discarded = t
                break
            if not ok(status):
                return f"fmi2DoStep at t = {t:g} returned {status_name(status)}" + self.why()
            self.k += 1
            status, y = self.get_reals(self.f.outputs)
            if not ok(status):
                return (f"fmi2GetReal after the step to t = {self.t:g} returned "
                        f"{status_name(status)}")
            trace.append(y)
        return trace

    def why(self):
        errors = self.cb.errors()
        return f" ({errors[-1]})" if errors else ""

    def close(self):
        if self.c:
            self.dll.fmi2FreeInstance(self.c)
            self.c = None
