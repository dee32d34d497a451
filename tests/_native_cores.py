"""The native model cores (fmu_sources/native/<core>.c) as shared libraries driven
with ctypes, beside their Python twins, for the back-to-back suite.

Each core is compiled alone with the system C compiler (the flags of the FMU
build: -std=c99 -O2 -ffp-contract=off) against the model_vars.h that the FMU
build generates from the same Interface table (cosim.setup.native_header), and
called through model.h's three functions, exactly as the FMI glue calls them.
"""

import ctypes
import functools
import subprocess
from pathlib import Path

import numpy as np

from cosim.setup import compilers, fmu_docs, native_header

NATIVE = Path(__file__).resolve().parents[1] / "fmu_sources" / "native"
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-fPIC",
          "-shared"]
MSG = 1024   # the glue's MSG_SIZE


def compiler():
    """This machine's C compiler, the cores being built for here (cosim.setup.compilers)."""
    found = compilers.system()
    return found[0] if found else None


def _headers(name, out_dir):
    """(core module, folder with the generated <name>_vars.h and model_vars.h)."""
    module, itf = native_header.interfaces()[name]
    inc = Path(out_dir) / name
    inc.mkdir(parents=True, exist_ok=True)
    (inc / f"{name}_vars.h").write_text(native_header.render(itf, "{b2b}"))
    (inc / "model_vars.h").write_text(f'#include "{name}_vars.h"\n')
    return module, inc


def _compile(sources, lib, includes):
    cmd = [compiler(), *CFLAGS, *(f"-I{d}" for d in includes), *map(str, sources),
           "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def build_pyfloat(out_dir):
    """pyfloat.h's py_repr and py_pow, exported as shim_repr and shim_pow."""
    lib = Path(out_dir) / "pyfloat_shim.so"
    _compile([Path(__file__).with_name("native_shim") / "pyfloat_shim.c"], lib, [NATIVE])
    return ctypes.CDLL(str(lib))


def build(name, out_dir):
    """Shared library of the core of FMU ``name`` in out_dir."""
    module, inc = _headers(name, out_dir)
    lib = inc / f"{module}.so"
    _compile([NATIVE / f"{module}.c"], lib, [inc, NATIVE])
    return NativeCore(lib, native_header.interfaces()[name][1])


class NativeCore:
    """One loaded core library; instances are independent ModelData buffers."""

    def __init__(self, lib, interface):
        self.lib = ctypes.CDLL(str(lib))
        self.interface = interface
        self.size = ctypes.c_size_t.in_dll(self.lib, "MODEL_DATA_SIZE").value
        dbl_p = ctypes.POINTER(ctypes.c_double)
        self.lib.model_check.argtypes = [dbl_p, ctypes.c_char_p, ctypes.c_size_t]
        self.lib.model_init.argtypes = [ctypes.c_void_p, dbl_p, ctypes.c_double,
                                        ctypes.c_char_p, ctypes.c_size_t]
        self.lib.model_step.argtypes = [ctypes.c_void_p, dbl_p, ctypes.c_double,
                                        ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
        for f in (self.lib.model_check, self.lib.model_init, self.lib.model_step):
            f.restype = ctypes.c_int

    def instance(self, params=None, t0=0.0):
        return Instance(self, params, t0)

    def check(self, params):
        """(number of problems, their messages) of model_check."""
        v = values(self.interface, params)
        msg = ctypes.create_string_buffer(MSG)
        k = self.lib.model_check(v.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), msg, MSG)
        text = msg.value.decode()
        return k, (text.split("\n") if text else [])


def values(interface, params=None):
    """The glue's v[]: start values (0.0 where none), parameters overridden."""
    v = np.array([0.0 if var.start is None else float(var.start) for var in interface.variables])
    for name, x in (params or {}).items():
        v[interface.vr(name)] = x
    return v


class CoreError(RuntimeError):
    """A core failed; the message is the Python exception's "Name: text"."""


class Instance:
    """A native core instance: model_init at creation, model_step per step."""

    def __init__(self, core, params, t0):
        itf = core.interface
        self.core = core
        self.v = values(itf, params)
        self._p = self.v.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.data = ctypes.create_string_buffer(core.size)
        self.msg = ctypes.create_string_buffer(MSG)
        self.in_vrs = [itf.vr(n) for n in itf.names("input")]
        self.out_vrs = [itf.vr(n) for n in itf.names("output")]
        if core.lib.model_init(self.data, self._p, t0, self.msg, MSG):
            raise CoreError(self.msg.value.decode())

    def set_inputs(self, x):
        self.v[self.in_vrs] = x

    def step(self, t, h):
        if self.core.lib.model_step(self.data, self._p, t, h, self.msg, MSG):
            raise CoreError(self.msg.value.decode())

    def outputs(self):
        return self.v[self.out_vrs]


# ---- the Python twins, driven through their slaves' hooks (fmu_sources/<Name>.py) ----
def _exception_text(exc):
    return f"{type(exc).__name__}: {exc}"   # as shiftact.fmi_glue reports it


@functools.cache
def _slave(name):
    return fmu_docs.load_slave(name)[0]


class PyTwin:
    """The Python core of FMU ``name`` with the Instance API, driven by its
    slave script's own hooks (make_core, core_step, core_outputs), as the FMI
    glue (shiftact.fmi_glue) drives them, on a stand-in for the glue's state:
    the values by value reference and the start time. Any model with a slave
    script is driven the same way, with no table to extend."""

    def __init__(self, name, params=None, t0=0.0):
        slave = _slave(name)
        itf = slave.INTERFACE
        self.names = itf.names("output")
        self._in = [itf.vr(n) for n in itf.names("input")]
        # the slave itself, not initialised by pythonfmu: its hooks see their own
        # class (shiftact.law_slave caches per class) and the glue's two fields
        self.state = object.__new__(slave)
        self.state.values = [0.0 if v.start is None else v.start for v in itf.variables]
        self.state.time = t0
        try:   # build, then the initial outputs (the glue's _refresh_outputs)
            self.state.core = self.state.make_core(dict(itf.defaults(), **(params or {})))
            self.state.core_outputs()
        except Exception as exc:
            raise CoreError(_exception_text(exc)) from None

    @property
    def core(self):
        return self.state.core

    def set_inputs(self, x):
        for vr, value in zip(self._in, x, strict=True):
            self.state.values[vr] = float(value)

    def step(self, t, h):
        try:   # the step, then its outputs (the glue's do_step)
            self.state.core_step(t, h)
            self.state.core_outputs()
        except Exception as exc:
            raise CoreError(_exception_text(exc)) from None

    def outputs(self):
        out = self.state.core_outputs()
        return np.array([out[n] for n in self.names])


class FmuTwin:
    """An FMU (either flavour) with the Instance API, initialized at t0 with params."""

    def __init__(self, path, params=None, t0=0.0):
        from cosim.engine.instance import FmuError, FmuInstance
        self._error = FmuError
        self.fmu = FmuInstance(Path(path).stem, path)
        try:
            self.fmu.initialize(t0, None, dict(params or {}))
        except FmuError as exc:
            self.close()
            raise CoreError(str(exc)) from None
        self._in = self.fmu.port(self.fmu.names("input"))
        self._out = self.fmu.port(self.fmu.names("output"))

    def set_inputs(self, x):
        if len(x):
            self._in.set(x)

    def step(self, t, h):
        try:
            self.fmu.do_step(t, h)
        except self._error:
            raise CoreError(self.fmu.last_error()) from None

    def outputs(self):
        return np.array(self._out.get())

    def close(self):
        self.fmu.close()


FMA = ("vfmadd", "vfmsub", "vfnmadd", "vfnmsub", "fmadd", "fmsub", "fnmadd", "fnmsub")


def fused_multiply_adds(name, out_dir, command):
    """Number of fused multiply-add instructions in the assembly ``command`` (a
    compiler and its flags, without -ffp-contract) makes of the core of ``name``."""
    module, inc = _headers(name, out_dir)
    asm = inc / f"{module}.s"
    subprocess.run([*command, "-S", f"-I{inc}", f"-I{NATIVE}", str(NATIVE / f"{module}.c"),
                    "-o", str(asm)], check=True, capture_output=True, text=True)
    words = asm.read_text(errors="replace").lower().split()
    return sum(w.startswith(FMA) for w in words)
