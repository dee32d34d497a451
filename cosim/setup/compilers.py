"""The C compilers cosim uses, found in one place and preferred in one order.

``ORDER``: the system ``cc``, then ``gcc``, then ``clang``, then ``zig cc``
of the ziglang package. A compiler of this machine comes first: what is
compiled here for here (the C host of the compliance suite, the C loop of the
bench, the sanitized build, the tests' cores) starts at once with it, while
zig cc builds a target's C runtime the first time it meets it (linux64's: several
seconds). zig
cc is the fallback that a plain ``pip install`` always has.

Two builds pick from this order by what they need, not by another order:

- the native FMUs (cosim.setup.native_fmus.Toolchain) need win64 and darwin64
  binaries, which only zig cc cross-compiles: ``zig()`` when it is installed,
  else ``system()`` for linux64 alone;
- the sanitized build of ``cosim check --sanitize`` takes the first compiler
  with an AddressSanitizer runtime (``sanitizing()``), else zig cc's UBSan.
"""

import importlib.util
import os
import shutil
import subprocess
import sys

ORDER = ("cc", "gcc", "clang", "zig")
SYSTEM = ORDER[:-1]   # the ones on PATH


def zig() -> list[str] | None:
    """The command of zig cc from the ziglang package, or None without it."""
    if importlib.util.find_spec("ziglang") is None:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def system() -> list[str] | None:
    """The first of cc, gcc and clang on PATH (its absolute path), or None."""
    return next(([found] for found in map(shutil.which, SYSTEM) if found), None)


def candidates() -> list[list[str]]:
    """The command of every C compiler here, in ``ORDER``."""
    systems = [[found] for found in map(shutil.which, SYSTEM) if found]
    return systems + [cmd for cmd in [zig()] if cmd]


def find() -> list[str] | None:
    """The preferred C compiler for a build that runs on this machine, or None."""
    return system() or zig()


def asan_runtime(command: list[str]) -> str | None:
    """The AddressSanitizer runtime (libasan.so) of a gcc-like compiler, for
    LD_PRELOAD into a host that was not built with it; None if it has none."""
    try:
        lib = subprocess.run([*command, "-print-file-name=libasan.so"], capture_output=True,
                             text=True, timeout=60).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return lib if os.path.isabs(lib) and os.path.exists(lib) else None


def sanitizing() -> tuple[list[str], str] | None:
    """(command, libasan path) of the first compiler in ``ORDER`` that has an
    AddressSanitizer runtime, or None."""
    for command in candidates():
        if command != zig():
            lib = asan_runtime(command)
            if lib:
                return command, lib
    return None
