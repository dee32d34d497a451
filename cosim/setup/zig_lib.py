"""One folder of zig's library (the libc sources and headers it builds each
target's C runtime from) per ziglang version and user, so that every venv's
zig shares one runtime build per target.

zig keys the C runtime it builds for win64 (mingw's: a minute or more of CPU,
the longest part of a first native build) by the absolute path of its library
folder, which lives inside the ziglang package: every new venv, so every fresh
clone, built it again (the linux64 and darwin64 runtimes are shared already).
Pointing ``ZIG_LIB_DIR`` at one folder per ziglang version in the user's cache
makes that path, and so zig's key, the same for every installation of the
version: the runtime is built once per machine and zig cache. The folder holds
hard links to the package's files where the file system allows (no space),
else copies; it is made under a temporary name and renamed into place, so a
folder under the final name is complete.
"""

import importlib.metadata
import importlib.util
import os
from pathlib import Path

from ..engine import files


def package_lib() -> Path | None:
    """The ziglang package's own library folder, or None without ziglang."""
    spec = importlib.util.find_spec("ziglang")
    if spec is None or spec.origin is None:
        return None
    lib = Path(spec.origin).parent / "lib"
    return lib if lib.is_dir() else None


def cache_root() -> Path:
    """The user's cache of this project (that of the FMUs of a plain install)."""
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "shift-actuator-cosim"


def stable_lib(root: Path | None = None) -> Path | None:
    """The shared library folder of the installed ziglang version, made on
    first use; None without ziglang or when it cannot be made (zig then uses
    its own, as before)."""
    lib = package_lib()
    if lib is None:
        return None
    version = importlib.metadata.version("ziglang")
    final = (root or cache_root()) / "zig" / version / "lib"
    if final.is_dir():
        return final
    try:   # hard links where it can: no second copy of the library on disk
        return files.publish_tree(lib, final)
    except files.WriteError:   # no shared folder
        return None
