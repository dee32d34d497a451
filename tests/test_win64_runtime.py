"""The C runtime zig builds for each target (cosim.setup.native_fmus): none for
win64, whose binaries import the Universal CRT directly and take their entry
point, printf family and stack probe from fmu_sources/platform/win64_crt.c;
the stepping kernel shares the linux64 FMUs' runtime."""

import platform
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.setup import native_fmus

WIN64 = "x86_64-windows-gnu"


def _zig():
    tc = native_fmus.toolchain()
    if not tc.zig:
        pytest.skip("ziglang is not installed")
    return tc


def test_a_win64_build_in_an_empty_zig_cache_builds_no_mingw_runtime(tmp_path, monkeypatch):
    """Only import libraries of Windows' own DLLs appear in a cold cache: no
    startup objects (crt2, dllcrt2) and no static mingw libraries."""
    tc = _zig()
    monkeypatch.setenv("ZIG_GLOBAL_CACHE_DIR", str(tmp_path / "global"))
    monkeypatch.setenv("ZIG_LOCAL_CACHE_DIR", str(tmp_path / "local"))
    todo = native_fmus.plan("ReferenceSource", force=True, base=tmp_path / "fmus", toolchain=tc)
    src = tmp_path / "src"
    src.mkdir()
    for name, data in todo.files.items():
        (src / name).write_bytes(data)
    out = tmp_path / "ReferenceSource.dll"
    tc.compile(WIN64, [src / f for f in todo.cfiles], src, out, tc.platforms["win64"][2])
    assert out.read_bytes()[:2] == b"MZ"
    made = {p.name for p in tmp_path.rglob("*") if p.suffix in (".lib", ".obj", ".a")}
    libraries = {n for n in made if n.endswith(".lib")}
    own = {Path(f).stem + ".lib" for f in todo.cfiles}   # the DLL's own import library
    foreign = {n for n in libraries - own
               if n != "kernel32.lib" and not n.startswith("api-ms-win-crt-")}
    assert libraries and not foreign, sorted(foreign)
    assert not made & {"crt2.obj", "dllcrt2.obj"}, sorted(made)


PROBE = r"""
#include <stdio.h>
#include <string.h>

static int deep(int n)      /* a frame of 64 KiB: 16 pages for the stack probe */
{
    volatile char page[65536];
    memset((char *)page, n, sizeof page);
    return page[0] + page[sizeof page - 1];
}

int main(int argc, char **argv)
{
    char small[4];
    int year = 0, got;
    double x = 0.0;
    int wanted = snprintf(small, sizeof small, "%d", 123456);
    got = sscanf("2026 0.25", "%d %lf", &year, &x);
    printf("%d|%s|%d|%d|%.17g|%.17g|%d|%s|", wanted, small, got, year, x, 0.1, deep(1),
           argc > 1 ? argv[1] : "-");
    printf("%.0f|%.2f|%.16g\n", 2.5, 0.125, 589825 / 65536.0);   /* exact ties */
    fprintf(stderr, "to stderr\n");
    return 3;
}
"""


def test_a_win64_program_runs_on_the_runtime_under_wine(tmp_path):
    """A program built with program_flags: arguments, C99 snprintf (the length
    it would have written), sscanf, printf of doubles (correctly rounded, ties
    included), stderr, the exit code, and a 64 KiB frame (the stack probe)
    under wine."""
    from test_native_hosts import _wine
    tc = _zig()
    wine = _wine()
    if wine is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine64)")
    source = tmp_path / "probe.c"
    source.write_text(PROBE)
    exe = tmp_path / "probe.exe"
    subprocess.run(tc.cc + ["-target", WIN64, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2",
                            "-o", str(exe), str(source)] + tc.program_flags(WIN64), check=True)
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path / "home"),
           "WINEPREFIX": str(tmp_path / "prefix"), "WINEDEBUG": "-all"}
    proc = subprocess.run([wine, str(exe), "two words"], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 3, proc.stderr[-2000:]
    # exact binary ties round to even, as glibc does (the CRT's standard rounding)
    assert proc.stdout.strip() == ("6|123|2|2026|0.25|0.10000000000000001|2|two words|"
                                   "2|0.12|9.000015258789062")
    assert "to stderr" in proc.stderr


def test_program_flags_add_the_runtime_for_windows_only():
    tc = _zig()
    flags = tc.program_flags(WIN64)
    assert str(native_fmus.WIN64_CRT) in flags and "-nostdlib" in flags
    assert "-DCOSIM_WIN64_EXE" in flags
    assert tc.program_flags(native_fmus.PLATFORMS["linux64"][0][0]) == []


def test_the_runtime_source_is_part_of_the_toolchain_identity(monkeypatch, tmp_path):
    """A changed win64_crt.c rebuilds every FMU (the flags name it by path only)."""
    _zig()
    before = native_fmus.Toolchain().identity
    changed = tmp_path / "win64_crt.c"
    changed.write_text(Path(native_fmus.WIN64_CRT).read_text() + "\n/* changed */\n")
    monkeypatch.setattr(native_fmus, "WIN64_CRT", changed)
    assert native_fmus.Toolchain().identity != before


def test_the_toolchain_identity_holds_no_installation_path(monkeypatch, tmp_path):
    """Two checkouts or venvs (another runtime path, another ziglang folder) build
    the same bytes, so they share FMUs in the user's cache: the identity is equal."""
    _zig()
    before = native_fmus.Toolchain().identity
    runtime = str(native_fmus.WIN64_CRT)
    assert runtime not in before
    assert str(native_fmus.windows_headers()) not in before
    moved = tmp_path / "elsewhere" / "win64_crt.c"
    moved.parent.mkdir()
    moved.write_bytes(Path(runtime).read_bytes())
    monkeypatch.setattr(native_fmus, "WIN64_CRT", moved)
    monkeypatch.setattr(native_fmus, "WIN64_LINK", [str(moved) if f == runtime else f
                                                   for f in native_fmus.WIN64_LINK])
    monkeypatch.setenv("ZIG_LIB_DIR", str(tmp_path / "zig-lib"))
    assert native_fmus.Toolchain().identity == before


def test_the_stepping_kernel_shares_the_linux64_fmus_runtime(tmp_path, monkeypatch):
    """On x86_64 Linux the kernel is compiled for the linux64 FMUs' target (glibc
    2.17), not zig's "native", so zig builds no runtime of its own for it."""
    from cosim.setup import kernel_build
    tc = native_fmus.toolchain()
    if not (tc.zig and sys.platform.startswith("linux") and platform.machine() == "x86_64"):
        pytest.skip("zig on x86_64 Linux only")
    targets = []
    real = tc.compile

    def spy(target, *args):
        targets.append(target)
        return real(target, *args)

    monkeypatch.setattr(tc, "compile", spy)
    assert kernel_build.library(base=tmp_path).is_file()
    assert targets == [native_fmus.PLATFORMS["linux64"][0][0]]
