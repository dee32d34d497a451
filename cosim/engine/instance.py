"""One FMI 2.0 co-simulation FMU instance driven through fmpy's FMU2Slave (an
FMI 3.0 co-simulation FMU: Fmu3Instance, through FMU3Slave).

Checks what a user may hand us (missing or corrupt file, FMI 1, Model
Exchange only), collects the FMU's log messages so a failure can say why, and
keeps the per-step path lean: fmi2GetReal/SetReal/DoStep are called through
the library's raw ctypes functions (fmpy's wrappers add a Python layer per call)
without argtypes, every argument preconverted to its ctypes type once (argtypes
conversion alone costs about 1 us per call), and the status is checked here.
"""

import atexit
import ctypes
import itertools
import os
import stat
import tempfile
import weakref
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from fmpy import calloc, free, platform as fmpy_platform, platform_tuple, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from ..errors import CosimError
from . import archive, files

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
# fmi2OK and fmi2Warning succeed, any other value fails: raw calls return their
# status unsigned (_raw), so a check "> _WARNING" fails -1 too
_WARNING = 1
_DISCARD, _LAST_SUCCESSFUL_TIME = 2, 2     # fmi2Discard, fmi2LastSuccessfulTime
# (path, mtime) -> (model description, unzip dir): extract once per process
_EXTRACTED: dict[tuple, tuple] = {}
_POOL: dict[tuple, list] = {}    # (instance name, path, mtime) -> idle FmuInstances kept for reuse


class FmuError(CosimError, RuntimeError):
    """An FMU could not be loaded, or one of its calls failed."""


class NonFinite(FmuError):
    """An output became NaN or infinite: the run fails there."""

    def __init__(self, column, value, t):
        self.column, self.value, self.t = column, value, t
        super().__init__(f"{column} = {value!r} at t = {t:.6g} s: a non-finite output")


_IDS = itertools.count(1)
# componentEnvironment -> FmuInstance
_BY_ENV: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
# library path -> the finalizePythonInterpreter of a loaded pythonfmu binary (_release_pythonfmu)
_PYTHONFMU: dict[str, Callable[[], None]] = {}


def _dispatch(env, instance, status, category, message):
    target = _BY_ENV.get(env)
    if target is not None:
        target._log(status, message, category)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


def attach_logger(callbacks: Any, target: Any) -> int:
    """Route the logger of ``callbacks`` (an fmi2CallbackFunctions) to
    ``target._log(status, message, category)`` with the message's printf arguments
    formatted: the FMU calls fmpy's native proxy, which formats them (a
    ctypes callback cannot read C varargs) and calls the one Python logger,
    which finds ``target`` by the componentEnvironment. Returns that id."""
    env = next(_IDS)
    _BY_ENV[env] = target
    callbacks.componentEnvironment = env
    callbacks.logger = _LOGGER       # (again: the proxy takes what is there as its target)
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(callbacks))
    except Exception:  # without the proxy, messages still arrive unformatted
        pass
    return env


def _release_pythonfmu(dll) -> None:
    """Have ``_cleanup`` empty a pythonfmu binary's interpreter state at exit.

    pythonfmu's binary keeps its state in a function-local static
    ``shared_ptr``, destroyed by the C++ exit handlers, and resets it again
    in an ELF destructor that runs after them: a use after free at every exit
    of a process that loaded one (the binary is never unloaded, it has
    GNU-unique symbols), which glibc sometimes reports as heap corruption and
    aborts. Calling its exported ``finalizePythonInterpreter`` while the
    process is whole leaves an empty pointer for both. A second reference
    (this CDLL) keeps the binary loaded until then."""
    if dll._name in _PYTHONFMU:
        return
    try:
        finalize = ctypes.CDLL(dll._name).finalizePythonInterpreter
    except (OSError, AttributeError):   # another generator's layout: nothing to do
        return
    finalize.restype, finalize.argtypes = None, []
    _PYTHONFMU[dll._name] = finalize


def _cleanup():
    """At exit, while the interpreter is still whole: free the FMU instances a
    program left open (their memory and log callbacks run through Python,
    which must not happen during its finalization), then remove the unzipped
    FMUs."""
    _POOL.clear()
    for inst in list(_BY_ENV.values()):
        if not isinstance(inst, FmuInstance):    # another logger's target (attach_logger)
            continue
        try:
            inst._pool_key = None      # no reuse past this point: close() frees
            inst.close()
        except Exception:  # an FMU failing to terminate must not stop the others
            pass
    for finalize in _PYTHONFMU.values():
        finalize()
    _PYTHONFMU.clear()
    for _, unzipdir in _EXTRACTED.values():
        files.remove_tree(unzipdir)


atexit.register(_cleanup)


def _file_key(path):
    """One version of one file: its absolute name and (device, inode, size,
    mtime) from one stat, without resolving links (every run of a study asks
    again); the name keeps two files apart where a file system reports no
    inode numbers (0 on some Windows shares)."""
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is None or not stat.S_ISREG(st.st_mode):
        raise FmuError(f"FMU file not found: {path}")
    return (os.path.abspath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def reusable(name: str, path: str | Path) -> "FmuInstance":
    """An FmuInstance named ``name`` of the FMU ``path``: an idle one that an
    earlier run of this process closed, else a new one. A reused instance
    starts its next run with fmi2Reset instead of being loaded and
    instantiated again (fmpy's set-up of an FMU2Slave costs milliseconds,
    more than a short run with native FMUs); its close() puts it back."""
    key = (name,) + _file_key(path)
    idle = _POOL.get(key)
    if idle:
        return idle.pop()
    inst = FmuInstance(name, path)
    inst._pool_key = key
    return inst


def load(path: str | Path, master: bool = True) -> tuple[Any, str]:
    """(model description, unzip dir) of a checked FMI 2.0 co-simulation FMU;
    only the entries an importer needs are unpacked (cosim.engine.archive),
    into this process's scratch folder (cosim.engine.files). ``master``
    False: an FMI 3.0 description keeps its own type names and may hold any
    (``cosim check`` probes what this master does not run)."""
    path = Path(path)
    key = (_file_key(path), master)
    if key in _EXTRACTED:
        return _EXTRACTED[key]
    with _package(path) as pkg:
        md = _description(pkg, path, master)
        unzipdir = tempfile.mkdtemp(prefix=f"{path.stem}_", dir=files.scratch())
        binaries = f"binaries/{platform_tuple if md.fmiVersion == '3.0' else fmpy_platform}/"
        try:
            pkg.extract([n for n in pkg.names() if n == MODEL_DESCRIPTION
                         or n.startswith((binaries, "resources/"))], unzipdir)
        except BaseException:
            files.remove_tree(unzipdir)
            raise
    _EXTRACTED[key] = (md, unzipdir)
    return md, unzipdir


def description(path: str | Path) -> Any:
    """The checked model description of an FMU, read without unpacking it."""
    path = Path(path)
    if not path.is_file():
        raise FmuError(f"FMU file not found: {path}")
    with _package(path) as pkg:
        return _description(pkg, path)


MODEL_DESCRIPTION = "modelDescription.xml"


def _package(path):
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path} is not an FMU (not a ZIP archive)")
    return archive.open_package(path, path, FmuError)


def _description(pkg, path, master=True):
    try:  # the version first: an FMI 1 description need not parse
        version = ElementTree.fromstring(pkg.read(MODEL_DESCRIPTION)).get("fmiVersion")
    except KeyError:
        raise FmuError(f"{path}: no {MODEL_DESCRIPTION} in the archive") from None
    except (zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise FmuError(f"{path}: unreadable {MODEL_DESCRIPTION} ({exc})") from None
    if version not in ("2.0", "3.0"):
        raise FmuError(f"{path}: FMI {version} FMU; this master runs FMI 2.0 and 3.0 "
                       "co-simulation FMUs")
    try:   # fmpy reads the entry again: its size was checked above
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for bad XML
        raise FmuError(f"{path}: unreadable {MODEL_DESCRIPTION} ({exc})") from None
    if md.coSimulation is None:
        raise FmuError(f"{path}: Model Exchange only; this master needs a co-simulation FMU")
    if version == "3.0" and master:
        _fmi2_types(md, path)
    _check_variables(md, path)
    return md


# The master speaks FMI 2.0's type names; an FMI 3.0 variable of these types is
# the same C value (Float64 a double, Int32 an int), read by Fmu3Instance's calls.
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


def _fmi2_types(md, path):
    """Give the variables of an FMI 3.0 description FMI 2.0 type names; an
    array or a type without an FMI 2.0 counterpart is refused, naming it."""
    for v in md.modelVariables:
        if v.type not in FMI3_TYPES or v.dimensions:
            raise FmuError(f"{path}: variable {v.name!r} is "
                           f"{'an array' if v.dimensions else v.type}; this master runs FMI 3.0 "
                           f"FMUs of scalar {', '.join(FMI3_TYPES)} variables")
        v.type = FMI3_TYPES[v.type]


def _check_variables(md, path):
    """Names fit for CSV headers and messages; no value reference shared by
    variables of different causality, or by two inputs or parameters. FMI 2.0
    lets variables of one type share a value reference only as aliases of one
    value, of which at most one may be set: a shared reference that breaks
    this (say, the velocity input aliasing the position input) would let one
    connection silently overwrite another."""
    shared = {}
    for v in md.modelVariables:
        if not v.name.isprintable():
            raise FmuError(f"{path}: variable name {v.name!r} holds control characters")
        if getattr(v, "alias", None) is None:   # an FMI 3.0 <Alias>: its variable's other name
            shared.setdefault((v.type, v.valueReference), []).append(v)
    for (kind, vr), group in shared.items():
        settable = [v for v in group if v.causality in ("input", "parameter")]
        if len(group) > 1 and (len({v.causality for v in group}) > 1 or len(settable) > 1):
            names = ", ".join(f"{v.name!r} ({v.causality})" for v in group)
            raise FmuError(f"{path}: variables {names} share the {kind} value reference {vr}; "
                           "an FMU whose value references alias variables of different "
                           "causality, or inputs or parameters, is refused")


# model description -> {name: its first variable of that name}, made once per description
_BY_NAME: "weakref.WeakKeyDictionary[Any, dict[str, Any]]" = weakref.WeakKeyDictionary()


def lookup(inst: str, md: Any, name: str,
           causalities: Sequence[str] | None = None) -> Any:
    """The variable ``name`` of instance ``inst`` (model description ``md``), or
    FmuError saying it does not exist or has another causality."""
    table = _BY_NAME.get(md)
    if table is None:
        table = {}
        for var in md.modelVariables:
            table.setdefault(var.name, var)
        _BY_NAME[md] = table
    v = table.get(name)
    if v is None:
        import difflib
        near = difflib.get_close_matches(name, [v.name for v in md.modelVariables], n=1)
        raise FmuError(f"{inst} ({md.modelName}) has no variable {name!r}"
                       + (f" (did you mean {near[0]!r}?)" if near else ""))
    if causalities and v.causality not in causalities:
        raise FmuError(f"{inst}.{name} has causality '{v.causality}', expected "
                       f"{' or '.join(causalities)}")
    return v


def start_values(md: Any, causality: str = "parameter") -> dict[str, float]:
    """{name: start} of the numeric (Real, Integer, Enumeration) variables of a
    causality that declare one, as floats: the parameter pipeline's numbers
    (initialize sets each by its type)."""
    return {v.name: float(v.start) for v in md.modelVariables
            if v.causality == causality and v.type in ("Real", "Integer", "Enumeration")
            and v.start is not None}


class Component:
    """What the master steps: an FMU instance or an in-process source.

    Subclasses set ``name``, ``md`` (modelName, guid, modelVariables, as fmpy's
    ModelDescription) and implement initialize(start, stop, parameters),
    port(names) (an object with get(), set(values) and n), do_step(t, h) and
    close().
    """

    name: str
    md: Any

    def vr(self, name: str, causalities: Sequence[str] | None = None) -> int:
        return lookup(self.name, self.md, name, causalities).valueReference

    def names(self, causality: str, numeric: bool = False) -> list[str]:
        """The variables of a causality; ``numeric``: without String variables
        (a system's trace and connections carry numbers)."""
        return [v.name for v in self.md.modelVariables if v.causality == causality
                and not (numeric and v.type == "String")]

    def start_values(self, causality: str = "parameter") -> dict[str, float]:
        return start_values(self.md, causality)

    def stepper(self, iport, gather, oport, h):
        """advance(values, t) -> outputs, the master's one call per component and
        step: set ``iport`` (None: no inputs) to ``gather(values)``, step from t
        by h, get ``oport``. Subclasses fuse the three."""
        set_in, do_step, get = iport.set if iport else None, self.do_step, oport.get

        def advance(values, t):
            if set_in:
                set_in(gather(values))
            do_step(t, h)
            return get()
        return advance


class FmuInstance(Component):
    """An instantiated FMU with name-based access and a log of its messages
    (FMI 2.0; an FMI 3.0 FMU's path makes an Fmu3Instance)."""

    # FMI 2.0 getter/setter suffix and ctypes element type of each (FMI 2.0) type
    TYPES = {"Real": ("Real", ctypes.c_double), "Integer": ("Integer", ctypes.c_int),
             "Boolean": ("Boolean", ctypes.c_int), "String": ("String", ctypes.c_char_p)}
    API = "fmi2"          # the prefix of the FMI functions, in messages
    KERNEL = True         # the C stepping kernel (cosim.engine.kernel) may step it
    END = "fmi2Discard"   # how the FMU ends a simulation, in messages

    def __new__(cls, name, path):
        if cls is FmuInstance and load(path)[0].fmiVersion == "3.0":
            cls = Fmu3Instance
        return super().__new__(cls)

    def __init__(self, name, path):
        self.name = name
        self.path = Path(path)
        self.md, unzipdir = load(path)
        self.guid = self.md.guid
        self.messages = []
        self._component = None                 # c_void_p once instantiated
        self._t, self._h = ctypes.c_double(), ctypes.c_double()
        self._instantiated = False
        self._pool_key = None     # set by reusable(): close() keeps the instance for reuse
        self._load(unzipdir)

    def _load(self, unzipdir):
        """Load the binary (fmpy's slave) and bind the per-step raw calls."""
        self._callbacks = fmi2CallbackFunctions()
        # fmpy's logger proxy keeps ONE target logger per process, so every
        # instance shares one dispatcher that routes by componentEnvironment.
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._env = attach_logger(self._callbacks, self)
        self.fmu = self._slave(FMU2Slave, unzipdir)
        self._doStep, self._getReal, self._setReal = (
            self._raw(f) for f in ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal"))

    def _slave(self, slave_class, unzipdir):
        """fmpy's FMU2Slave or FMU3Slave of this FMU, or FmuError why its binary
        does not load."""
        try:
            slave = slave_class(guid=self.md.guid, unzipDirectory=unzipdir,
                                modelIdentifier=self.md.coSimulation.modelIdentifier,
                                instanceName=self.name)
            if "pythonfmu" in (self.md.generationTool or "").lower():
                _release_pythonfmu(slave.dll)
            return slave
        except Exception as exc:  # OSError from dlopen; fmpy raises bare Exceptions
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FmuError(f"{self.path}: cannot load the FMU's shared library for "
                           f"{self.md.coSimulation.modelIdentifier} "
                           f"({text.replace(unzipdir + '/', '').rsplit(': ', 1)[-1]})") from None

    def _raw(self, function):
        """A fresh ctypes function object (fmpy's own carry argtypes) returning
        the status as an unsigned int: a value that no fmi2Status has (-1) is
        then above fmi2Warning like fmi2Error, so every check ``status >
        fmi2Warning`` fails it, the per-step ones at no cost (check() gives
        the signed value back for the message)."""
        fn = self.fmu.dll[function]
        fn.restype = ctypes.c_uint
        return fn

    def accessor(self, direction, kind):
        """The raw fmi2Get or fmi2Set (``direction``) of a TYPES ``kind``:
        (component, vrs, n, values) -> status."""
        return self._raw(f"fmi2{direction}{self.TYPES[kind][0]}")

    def _log(self, status, message, category=None):
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.messages.append((label, message.decode("utf-8", "replace")))

    def last_error(self) -> str | None:
        """The most recent error-level message, or None."""
        for label, text in reversed(self.messages):
            if label in ("error", "fatal", "discard"):
                return text
        return None

    def call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        """Run one FMI call; on failure raise FmuError with the FMU's own reason.
        fmpy raises for the statuses above fmi2Warning only; a value that is
        no fmi2Status (-1) fails here."""
        try:
            result = fn(*args)
        except FMICallException as exc:
            raise self._failure(what, exc) from None
        if type(result) is int and not 0 <= result <= _WARNING:
            raise self._failure(what, FMICallException(function=what, status=result))
        return result

    def check(self, what: str, function: str, status: int) -> None:
        """Raise like call() for the status of a raw call that is neither
        fmi2OK nor fmi2Warning (given unsigned, as _raw returns it, or signed,
        as the stepping kernel reports it)."""
        if not 0 <= status <= _WARNING:
            signed = status - (1 << 32) if status >= 1 << 31 else status
            raise self._failure(what, FMICallException(function=function, status=signed))

    def _failure(self, what, exc):
        reason = self.last_error()
        return FmuError(f"{self.name}: {what} failed ({exc})" + (f": {reason}" if reason else ""))

    def initialize(self, start_time: float, stop_time: float | None,
                   parameters: Mapping[str, Any],
                   typed: Sequence[tuple[Sequence[Any], Sequence[Any]]] = ()) -> None:
        """Instantiate, set parameters, and run the initialization mode.

        The parameter names were checked against the model description before
        anything was instantiated (cosim.setup.experiment); here they are only
        applied. Logging is switched on (pythonfmu forwards no message
        otherwise), and an error the FMU logged during initialization fails it
        even though pythonfmu FMUs can only return fmi2OK from
        exitInitializationMode. An instance that ran before (reusable()) is
        reset with fmi2Reset; if the FMU refuses, it is freed and instantiated
        anew. ``typed``: (variables, values) pairs of any type, set in
        initialization mode after the Real parameters.
        """
        if self._instantiated:
            try:
                self.call(f"{self.API}Reset", self.fmu.reset)
            except FmuError:
                self.free()
        self.messages = []          # this run's messages only
        if not self._instantiated:
            try:
                self._instantiate()
            except Exception:   # fmpy raises a bare Exception for a NULL instance
                raise FmuError(f"{self.name}: {self.API}Instantiate failed"
                               + (f": {self.last_error()}" if self.last_error() else "")) \
                    from None
            self._instantiated = True
            self._component = ctypes.c_void_p(self.fmu.component)
        self._enter_initialization(start_time, stop_time)
        if parameters:      # by type: Reals in one call, whole-number parameters as Integers
            variables = [lookup(self.name, self.md, n) for n in parameters]
            reals = [v for v in variables if v.type == "Real"]
            if reals:
                Port(self, [v.valueReference for v in reals]).set(
                    [float(parameters[v.name]) for v in reals])
            others = [v for v in variables if v.type != "Real"]
            if others:
                TypedPort(self, others).set([typed_value(v, parameters[v.name]) for v in others])
        for typed_variables, values in typed:
            TypedPort(self, typed_variables).set(values)
        self.call(f"{self.API}ExitInitializationMode", self.fmu.exitInitializationMode)
        errors = [text for label, text in self.messages if label in ("error", "fatal")]
        if errors:
            raise FmuError(f"{self.name}: initialization rejected: {'; '.join(errors)}")

    def last_successful_time(self) -> float | None:
        """fmi2GetRealStatus(fmi2LastSuccessfulTime), or None if the FMU cannot say."""
        value = ctypes.c_double()
        fn = self._raw("fmi2GetRealStatus")
        status = fn(self._component, _LAST_SUCCESSFUL_TIME, ctypes.byref(value))
        return value.value if status == 0 else None

    def _call_names(self):
        """The names of the per-step calls (set Real, doStep, get Real), for messages."""
        real = self.TYPES["Real"][0]
        return f"{self.API}Set{real}", f"{self.API}DoStep", f"{self.API}Get{real}"

    def _instantiate(self):
        self.fmu.instantiate(False, self._callbacks, True)

    def _enter_initialization(self, start_time, stop_time):
        self.call("fmi2SetupExperiment", self.fmu.setupExperiment, None, start_time, stop_time)
        self.call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def port(self, names: Sequence[str]) -> "Port | NumericPort":
        """A fixed set of variables for fast repeated get/set: a Port of Reals,
        or a NumericPort when Integer, Enumeration or Boolean variables are among them."""
        variables = [lookup(self.name, self.md, n) for n in names]
        if all(v.type == "Real" for v in variables):
            return Port(self, [v.valueReference for v in variables])
        return NumericPort(self, variables)

    def stepper(self, iport, gather, oport, h):
        """Component.stepper as one closure over the raw calls (the master's
        per-step path): three ctypes calls, a status check each, no method
        lookups. Binds the calls when made, after initialize. Ports of other
        types take Component's generic path."""
        if not isinstance(oport, Port) or (iport is not None and not isinstance(iport, Port)):
            return super().stepper(iport, gather, oport, h)
        comp, set_real, do_step, get_real = self._component, self._setReal, self._doStep, \
            self._getReal
        out_vrs, out_n, out_buf = oport.vrs, oport._n, oport.buf
        in_vrs, in_n, in_buf = (iport.vrs, iport._n, iport.buf) if iport else (None, None, None)
        check = self.check
        set_name, step_name, get_name = self._call_names()
        T, H = ctypes.c_double(), ctypes.c_double(h)

        def advance(values, t):
            if in_buf is not None:
                in_buf[:] = gather(values)
                status = set_real(comp, in_vrs, in_n, in_buf)
                if status > _WARNING:
                    check(set_name, set_name, status)
            T.value = t
            status = do_step(comp, T, H, 1)   # noSetFMUStatePriorToCurrentPoint = true
            if status > _WARNING:
                check(f"{step_name} at t = {t:.6g} s", step_name, status)
            status = get_real(comp, out_vrs, out_n, out_buf)
            if status > _WARNING:
                check(get_name, get_name, status)
            return out_buf[:]
        return advance

    def do_step(self, t: float, h: float) -> None:
        self._t.value = t
        self._h.value = h
        status = self._doStep(self._component, self._t, self._h, 1)  # noSetFMUState... = true
        if status > _WARNING:
            step_name = self._call_names()[1]
            self.check(f"{step_name} at t = {t:.6g} s", step_name, status)

    def close(self) -> None:
        """End this run: free the instance, or keep it for the next run (reusable())."""
        if self._pool_key is not None and self._instantiated:
            _POOL.setdefault(self._pool_key, []).append(self)
            return
        self.free()

    def free(self) -> None:
        if self._instantiated:
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
            self.fmu.freeInstance()
            self._instantiated = False
            self._component = None


class Fmu3Instance(FmuInstance):
    """An FMI 3.0 co-simulation FMU (fmpy's FMU3Slave), driven like an FMI 2.0
    one: its raw calls take the fmi2 calls' arguments (the value count that
    fmi3Get/Set add is the reference count: scalars only; fmi3DoStep's extra
    results go to buffers of this instance), so Port, TypedPort and stepper
    serve both. The native stepping kernel speaks fmi2 (Kernel.supports):
    these take the Python loop."""

    TYPES = {"Real": ("Float64", ctypes.c_double), "Integer": ("Int32", ctypes.c_int32),
             "Boolean": ("Boolean", ctypes.c_bool), "String": ("String", ctypes.c_char_p)}
    API = "fmi3"
    END = "terminateSimulation"

    def _load(self, unzipdir):
        from fmpy.fmi3 import FMU3Slave

        def relay(env, status, category, message):
            self._log(status, message or b"", category)
        self._relay = relay   # FMU3Slave.instantiate wraps it, and keeps the wrapper
        _BY_ENV[next(_IDS)] = self   # freed at exit like the FMI 2.0 ones (_cleanup)
        self.fmu = self._slave(FMU3Slave, unzipdir)
        step = self._raw("fmi3DoStep")
        flags = [ctypes.c_bool() for _ in range(3)]   # event, terminate, early return
        self._last = ctypes.c_double()
        results = [ctypes.byref(f) for f in flags] + [ctypes.byref(self._last)]

        def do_step(comp, t, h, no_set):
            """fmi3DoStep; a request to terminate is FMI 2.0's fmi2Discard (the
            FMU ends the simulation), which the single-FMU run honours."""
            status = step(comp, t, h, no_set, *results)
            return _DISCARD if status <= _WARNING and flags[1].value else status
        self._doStep = do_step
        self._getReal, self._setReal = (self.accessor(d, "Real") for d in ("Get", "Set"))

    def accessor(self, direction, kind):
        raw = self._raw(f"fmi3{direction}{self.TYPES[kind][0]}")
        return lambda comp, vrs, n, values: raw(comp, vrs, n, values, n)

    def last_successful_time(self):
        return self._last.value

    def _instantiate(self):
        self.fmu.instantiate(visible=False, loggingOn=True, logMessage=self._relay)

    def _enter_initialization(self, start_time, stop_time):
        self.call("fmi3EnterInitializationMode", self.fmu.enterInitializationMode, None,
                  start_time, stop_time)


class Port:
    """Preallocated value-reference and value arrays for one get or set call."""

    def __init__(self, inst, vrs):
        self.inst = inst
        self.n = len(vrs)
        self.vrs = (ctypes.c_uint * self.n)(*vrs)
        self.buf = (ctypes.c_double * self.n)()
        self._n = ctypes.c_size_t(self.n)

    def get(self):
        inst = self.inst
        status = inst._getReal(inst._component, self.vrs, self._n, self.buf)
        if status > _WARNING:
            name = inst._call_names()[2]
            inst.check(name, name, status)
        return self.buf[:]

    def set(self, values):
        self.buf[:] = values
        inst = self.inst
        status = inst._setReal(inst._component, self.vrs, self._n, self.buf)
        if status > _WARNING:
            name = inst._call_names()[0]
            inst.check(name, name, status)


# the kind of value (a key of FmuInstance.TYPES: which calls and C type) of each
# modelDescription type
_KIND = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
         "String": "String"}


INT32 = (-2 ** 31, 2 ** 31 - 1)   # fmi2Integer is a C int


def typed_value(variable: Any, text: Any) -> float | int | bool | str:
    """A value for ``variable`` from a string (a --set value, a CSV cell, a start
    attribute): float, int, bool (true/false/1/0) or str by its type."""
    kind = _KIND[variable.type]
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            number = float(text)        # "3", "3.0" and "3e0" are all the integer 3
            if not number.is_integer():
                raise ValueError(text)
            value = int(text) if str(text).strip().lstrip("+-").isdigit() else int(number)
            if not INT32[0] <= value <= INT32[1]:   # ctypes would wrap it without a word
                raise FmuError(f"{variable.name} is {variable.type}: {text!r} is outside "
                               f"the 32-bit range of fmi2Integer [{INT32[0]}, {INT32[1]}]")
            return value
        if kind == "Boolean":
            low = str(text).strip().lower()
            if low in ("true", "1", "1.0"):
                return True
            if low in ("false", "0", "0.0"):
                return False
            raise ValueError(text)
    except ValueError:
        raise FmuError(f"{variable.name} is {variable.type}: cannot use {text!r}") from None
    return str(text)


class TypedPort:
    """Variables of any type read or written in one call per type; values in
    the order given (float, int, bool, str), for FMUs with Integer, Boolean
    and String variables as well as Reals."""

    def __init__(self, inst, variables):
        self.inst, self.n = inst, len(variables)
        groups = {}
        for j, v in enumerate(variables):
            groups.setdefault(_KIND[v.type], []).append((j, v.valueReference))
        self.groups = []
        for kind, members in groups.items():
            ctype = inst.TYPES[kind][1]
            n = len(members)
            self.groups.append((kind, [j for j, _ in members],
                                (ctypes.c_uint * n)(*[vr for _, vr in members]),
                                ctypes.c_size_t(n), (ctype * n)(),
                                inst.accessor("Get", kind), inst.accessor("Set", kind)))

    def get(self):
        out = [None] * self.n
        inst = self.inst
        for kind, index, vrs, n, buf, getter, _ in self.groups:
            call = f"{inst.API}Get{inst.TYPES[kind][0]}"
            inst.check(call, call, getter(inst._component, vrs, n, buf))
            for j, value in zip(index, buf, strict=True):
                out[j] = (value.decode("utf-8", "replace") if kind == "String" else
                          bool(value) if kind == "Boolean" else value)
        return out

    def set(self, values):
        inst = self.inst
        for kind, index, vrs, n, buf, _, setter in self.groups:
            for slot, j in enumerate(index):
                v = values[j]
                buf[slot] = v.encode() if kind == "String" else int(v) if kind != "Real" else v
            call = f"{inst.API}Set{inst.TYPES[kind][0]}"
            inst.check(call, call, setter(inst._component, vrs, n, buf))


class NumericPort(TypedPort):
    """A TypedPort whose values are floats (Booleans 0.0/1.0), for the master's
    numeric connections and trace; a String variable has no place in it."""

    def __init__(self, inst, variables):
        strings = [v.name for v in variables if v.type == "String"]
        if strings:
            raise FmuError(f"{inst.name}.{strings[0]} is a String variable: the co-simulation "
                           "trace holds numbers (cosim run FILE.fmu records strings)")
        super().__init__(inst, variables)

    def get(self):
        return [float(v) for v in super().get()]
