"""The native FMUs outside Python: the C host with an empty environment, a
closed-loop C host cross-compiled for Windows running the win64 DLLs under
wine, and what the binaries link against (readelf/objdump)."""

import importlib.util
import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from cosim.compliance.loading import BARE_ENV, FMI2_CS, FMI2_ME
from cosim.setup import compilers, native_fmus, native_header
from test_hosts import EXERCISE, HOST_SOURCE, STEP, STOP

pytestmark = pytest.mark.native   # the C FMUs or their cores

NAMES = native_fmus.available()
LOOP_SOURCE = Path(HOST_SOURCE).with_name("loop.c")
CONTROLLERS = ("FiniteTimeAdaptiveController", "AdaptiveController", "PIDController")
BENCH_STOP = 25.0                         # the defaults of all three FMUs are the bench
ALLOWED_SO = {"libc.so.6", "libm.so.6"}
MAX_GLIBC = (2, 17)


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    """name -> (folder, model description) of every native FMU, built once."""
    out = {}
    for name, path in native_fmus.ensure().items():
        folder = tmp_path_factory.mktemp(f"native_{name}")
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
        out[name] = folder, read_model_description(str(path), validate=False)
    return out


def _compile_linux(source, exe):
    cc = compilers.system()
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) to compile fmu_sources/hosts/*.c")
    subprocess.run([*cc, "-std=c11", "-Wall", "-Werror", "-O1", "-o", str(exe), str(source),
                    "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return _compile_linux(HOST_SOURCE, tmp_path_factory.mktemp("c_host") / "host")


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return _compile_linux(LOOP_SOURCE, tmp_path_factory.mktemp("c_loop") / "loop")


def _rows(stdout):
    return np.loadtxt(stdout.strip().splitlines(), delimiter=",")


@pytest.mark.parametrize("name", NAMES)
def test_c_host_runs_every_native_fmu_with_an_empty_environment_like_fmpy(host, unzipped, name):
    folder, md = unzipped[name]
    starts = {v.name: EXERCISE[v.name] for v in md.modelVariables
              if v.name in EXERCISE and v.causality in ("input", "parameter")}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    argv = [str(host), str(folder), name, md.guid, repr(STOP), repr(STEP),
            ",".join(str(v.valueReference) for v in outputs)]
    argv += [f"{vr[n]}={x!r}" for n, x in starts.items()]
    proc = subprocess.run(argv, capture_output=True, text=True, env=BARE_ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr
    theirs = _rows(proc.stdout)
    assert theirs.shape == (round(STOP / STEP) + 1, 1 + len(outputs))
    ref = simulate_fmu(str(folder), stop_time=STOP, step_size=STEP, output_interval=STEP,
                       start_values=starts, output=[v.name for v in outputs])
    ours = np.column_stack([ref["time"]] + [ref[v.name] for v in outputs])
    np.testing.assert_array_equal(theirs, ours)
    assert any(np.ptp(ours[:, 1 + j]) > 0 for j in range(len(outputs)))


def _loop_fmus(controller):
    return ["ReferenceSource", controller, "ShiftActuatorPlant"]


def _loop_outputs(controller):
    """(FMU, output) of each printed column after the time, in loop.c's order."""
    return [(n, o) for n in _loop_fmus(controller)
            for o in native_header.interfaces()[n][1].names("output")]


def _loop_argv(unzipped, controller, prefix=""):
    """Arguments of loop.c for ReferenceSource, the controller and the plant wired
    as cosim/systems/default.toml (defaults: the bench), printing every output."""
    names = _loop_fmus(controller)
    itfs = [native_header.interfaces()[n][1] for n in names]
    argv = [repr(BENCH_STOP), repr(STEP)]
    argv += [f"{prefix}{unzipped[n][0]},{n},{unzipped[n][1].guid}" for n in names]
    argv.append("--")
    wires = [(0, "x_ref", 1, "x_ref"), (0, "x_ref_dot", 1, "x_ref_dot"),
             (0, "x_ref_ddot", 1, "x_ref_ddot"), (2, "x", 1, "x"), (2, "v", 1, "v"),
             (2, "a", 1, "a"), (1, "u", 2, "u"), (0, "F_dist", 2, "F_dist")]
    argv += [f"{i}.{itfs[i].vr(a)}>{j}.{itfs[j].vr(b)}" for i, a, j, b in wires]
    argv += [f"@{i}.{itf.vr(n)}" for i, itf in enumerate(itfs) for n in itf.names("output")]
    return argv


@pytest.fixture(scope="module")
def linux_loops(loop, unzipped):
    out = {}
    for controller in CONTROLLERS:
        proc = subprocess.run([str(loop)] + _loop_argv(unzipped, controller), capture_output=True,
                              text=True, env=BARE_ENV, timeout=300)
        assert proc.returncode == 0, proc.stderr
        out[controller] = _rows(proc.stdout)
    return out


def test_c_loop_runs_the_bench_with_every_controller(linux_loops):
    for controller, rows in linux_loops.items():
        assert rows.shape[0] == round(BENCH_STOP / STEP) + 1
        x = rows[:, 1 + _loop_outputs(controller).index(("ShiftActuatorPlant", "x"))]
        # four shifts: the fork reaches gear 2 after 5 s and is back in gear 1 after 10 s
        assert abs(x[round(9.9 / STEP)] - 0.0466) < 1e-3, controller
        assert abs(x[round(14.9 / STEP)] - 0.0164) < 1e-3, controller


def test_c_loop_reads_a_file_of_arguments_with_relative_folders_and_names_columns(
        loop, unzipped, linux_loops, tmp_path):
    """-f FILE (comments, line breaks) in place of the words, FMU folders relative
    to the current one (as the bundle's loops/*.txt have them), and
    @i.vr=NAME: a header line, then the same rows as the plain arguments."""
    controller = CONTROLLERS[0]
    argv = _loop_argv(unzipped, controller)
    names = [f"{fmu}.{out}" for fmu, out in _loop_outputs(controller)]
    for i, name in enumerate(names):
        argv[-len(names) + i] += f"={name}"
    base = Path(os.path.commonpath([str(unzipped[n][0]) for n in _loop_fmus(controller)]))
    words = [os.path.relpath(w, base) if w.startswith(str(base)) else w for w in argv]
    (tmp_path / "args.txt").write_text("# the bench\n" + "\n".join(
        f"{w}  # word {i}" if i % 2 else w for i, w in enumerate(words)) + "\n")
    proc = subprocess.run([str(loop), "-f", str(tmp_path / "args.txt")], capture_output=True,
                          text=True, env=BARE_ENV, cwd=base, timeout=300)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    header, *rows = proc.stdout.splitlines()
    assert header.split(",") == ["time"] + names
    np.testing.assert_array_equal(_rows("\n".join(rows)), linux_loops[controller])


@pytest.mark.parametrize("target", [None, "x86_64-linux-gnu", "x86_64-windows-gnu",
                                    "x86_64-macos"])
@pytest.mark.parametrize("source", ["host.c", "loop.c"])
def test_c_hosts_are_c99_without_warnings(source, target, tmp_path):
    """gcc for this machine, and clang (zig cc) for Linux, Windows and macOS:
    -std=c99 -Wall -Wextra -Werror (MSVC itself is not at hand)."""
    if target is None:
        if shutil.which("gcc") is None:
            pytest.skip("gcc not found")
        cc = ["gcc"]
    else:
        if importlib.util.find_spec("ziglang") is None:
            pytest.skip("ziglang is not installed: no clang for other targets")
        cc = native_fmus.toolchain().cc + ["-target", target]
    proc = subprocess.run(cc + ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-c", "-o",
                                str(tmp_path / "x.o"), str(LOOP_SOURCE.with_name(source))],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_c_loop_gauss_seidel_gives_the_masters_trace_bit_for_bit(tmp_path):
    """loop.c -g (the floor of cosim bench) over the native FMUs, the scenario's
    signals from ReferenceSource: the master's whole 25 s bench trace."""
    from cosim.analysis import bench, native_loops
    from cosim.setup.experiment import prepare
    setup = prepare("bench", flavour="native")
    _, frame, _, _ = bench.run_master(setup)
    argv, columns = native_loops.loop_arguments(setup)
    _, rows = native_loops.run_loop(native_loops.build_loop(tmp_path), argv)
    ours = rows[:, [columns.index(c) for c in frame.columns]]
    assert ours.shape == (25001, len(frame.columns))
    np.testing.assert_array_equal(ours, frame.to_numpy())


def _wine():
    for candidate in (shutil.which("wine64"), shutil.which("wine"), "/usr/lib/wine/wine64"):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    return None


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    """(wine command, environment) with a fresh prefix, started once (slow the first time)."""
    exe = _wine()
    if exe is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine64): no win64 host test")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path_factory.mktemp("wine_home")),
           "WINEPREFIX": str(tmp_path_factory.mktemp("wineprefix")), "WINEDEBUG": "-all"}
    proc = subprocess.run([exe, "cmd", "/c", "exit"], capture_output=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return exe, env


@pytest.fixture(scope="module")
def loop_exe(tmp_path_factory):
    if importlib.util.find_spec("ziglang") is None:
        pytest.skip("ziglang is not installed: no compiler for the win64 host")
    exe = tmp_path_factory.mktemp("c_loop_win64") / "loop.exe"
    # the FMUs' zig with its environment and win64 runtime (WIN64_CRT, no mingw runtime to
    # build first): a second or two
    tc = native_fmus.toolchain()
    target = "x86_64-windows-gnu"
    subprocess.run(tc.cc + ["-target", target, "-std=c11", "-Wall", "-Werror", "-O2", "-s",
                            "-o", str(exe), str(LOOP_SOURCE)] + tc.program_flags(target),
                   check=True)
    return exe


def _worst_relative(a, b):
    scale = np.max(np.abs(a), axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


# Measured on 2026-12-25 with the DLLs on the Universal CRT's maths (wine's): at most 3.1e-13
# (the FTAC duty after a shift, where the finite-time law amplifies last-bit differences of
# the two libms), the plant outputs within 7.0e-14. (With mingw's static maths the FTAC duty
# needed 2e-12.)
WINE_TOLERANCE = 1e-12


@pytest.mark.slow
@pytest.mark.wine
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_win64_dlls_under_wine_match_the_linux_bench(wine, loop_exe, unzipped, linux_loops,
                                                     controller):
    """Every win64 DLL (all five FMUs take part in the three loops) gives the
    linux trace within 1e-12 relative, output by output: other compiler
    target, other libm."""
    exe, env = wine
    proc = subprocess.run([exe, str(loop_exe)] + _loop_argv(unzipped, controller, prefix="Z:"),
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs, ours = _rows(proc.stdout), linux_loops[controller]
    assert theirs.shape == ours.shape
    np.testing.assert_array_equal(theirs[:, 0], ours[:, 0])
    names = _loop_outputs(controller)
    for j, (fmu, output) in enumerate(names, start=1):
        assert _worst_relative(ours[:, [j]], theirs[:, [j]]) <= WINE_TOLERANCE, (fmu, output)


# ---- what the binaries need ----------------------------------------------------

def _tool(name):
    if shutil.which(name) is None:
        pytest.skip(f"{name} not found (binutils)")
    return name


@pytest.mark.parametrize("name", NAMES)
def test_linux_binary_needs_only_libc_and_libm_of_glibc_2_17(unzipped, name):
    so = unzipped[name][0] / "binaries" / "linux64" / f"{name}.so"
    dynamic = subprocess.run([_tool("readelf"), "-dW", str(so)], capture_output=True, text=True,
                             check=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic))
    assert needed and needed <= ALLOWED_SO, needed
    symbols = subprocess.run(["readelf", "--dyn-syms", "-W", str(so)], capture_output=True,
                             text=True, check=True).stdout
    versions = {tuple(int(p) for p in v.split("."))
                for v in re.findall(r"@GLIBC_([0-9.]+)", symbols)}
    assert versions and max(versions) <= MAX_GLIBC, sorted(versions)
    # exported: the FMI functions and nothing else (the cores and the glue stay private)
    exported = {line.split()[-1] for line in symbols.splitlines()
                if re.search(r"\b(FUNC|OBJECT)\s+GLOBAL\s+DEFAULT\s+\d+\s", line)}
    assert exported == _fmi_functions(unzipped[name][1]), exported ^ _fmi_functions(
        unzipped[name][1])


@pytest.mark.parametrize("name", NAMES)
def test_windows_dll_needs_no_compiler_runtime(unzipped, name):
    dll = unzipped[name][0] / "binaries" / "win64" / f"{name}.dll"
    dump = subprocess.run([_tool("objdump"), "-p", str(dll)], capture_output=True, text=True)
    if "file format not recognized" in dump.stderr:
        pytest.skip("this objdump cannot read PE files")
    imports = {n.lower() for n in re.findall(r"DLL Name: (\S+)", dump.stdout)}
    # Windows itself: KERNEL32 and the Universal CRT (part of Windows 10 and later)
    assert imports and all(n == "kernel32.dll" or n.startswith("api-ms-win-crt-")
                           for n in imports), imports
    exported = set(re.findall(r"\]\s+(fmi2\w+)", dump.stdout))
    assert exported == _fmi_functions(unzipped[name][1]), exported ^ _fmi_functions(
        unzipped[name][1])


def _fmi_functions(md):
    """The FMI 2.0 functions an FMU of this description exports: the co-simulation
    ones, and the Model Exchange ones where it offers Model Exchange (the plant)."""
    return set(FMI2_CS) | (set(FMI2_ME) if md.modelExchange is not None else set())


MACHO_64 = 0xFEEDFACF
CPU = {0x01000007: "x86_64", 0x0100000C: "arm64"}
LC_ID_DYLIB, LC_VERSION_MIN_MACOSX, LC_BUILD_VERSION = 0x0D, 0x24, 0x32
# the oldest macOS each slice must load on (docs/hosts.md)
MIN_MACOS = {"x86_64": (10, 13), "arm64": (11, 0)}


def _load_commands(body):
    """(cmd, bytes) of each load command of a thin 64-bit Mach-O."""
    ncmds = struct.unpack("<I", body[16:20])[0]
    at, out = 32, []
    for _ in range(ncmds):
        cmd, size = struct.unpack("<2I", body[at:at + 8])
        out.append((cmd, body[at:at + size]))
        at += size
    return out


def _macho_facts(body):
    """(install name, minimum macOS as (major, minor)) from the load commands."""
    name = minos = None
    for cmd, data in _load_commands(body):
        if cmd == LC_ID_DYLIB:
            offset = struct.unpack("<I", data[8:12])[0]
            name = data[offset:].split(b"\0", 1)[0].decode()
        elif cmd in (LC_VERSION_MIN_MACOSX, LC_BUILD_VERSION):
            v = struct.unpack("<I", data[8:12] if cmd == LC_VERSION_MIN_MACOSX else data[12:16])[0]
            minos = (v >> 16, (v >> 8) & 0xFF)
    return name, minos


@pytest.mark.parametrize("name", NAMES)
def test_darwin_binary_is_a_macho_dylib_for_x86_64_and_arm64_when_lipo_exists(unzipped, name):
    data = (unzipped[name][0] / "binaries" / "darwin64" / f"{name}.dylib").read_bytes()
    if struct.unpack(">I", data[:4])[0] == 0xCAFEBABE:       # universal: big-endian fat header
        count = struct.unpack(">I", data[4:8])[0]
        archs = [struct.unpack(">5I", data[8 + 20 * k: 28 + 20 * k]) for k in range(count)]
        slices = {CPU[cpu]: data[offset:offset + size] for cpu, _, offset, size, _ in archs}
    else:
        slices = {CPU[struct.unpack("<I", data[4:8])[0]]: data}
    expected = {"x86_64", "arm64"} if native_fmus.lipo() else {"x86_64"}
    assert set(slices) == expected
    for arch, body in slices.items():
        magic, cpu, _, filetype = struct.unpack("<4I", body[:16])
        assert magic == MACHO_64 and CPU[cpu] == arch and filetype == 6   # MH_DYLIB
        for fn in ("_fmi2Instantiate", "_fmi2DoStep", "_fmi2SerializeFMUstate"):
            assert fn.encode() in body
        # loads on old macOS, and no path of the build machine is in the binary
        assert _macho_facts(body) == (f"@rpath/{name}.dylib", MIN_MACOS[arch])
