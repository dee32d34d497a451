"""Import this FMU's own copy of the model package, whatever the host holds.

pythonfmu imports slave code into the host's single interpreter, so a second
FMU (or a second extraction of the same FMU, after the first was deleted)
would otherwise reuse the first one's cached ``shiftact`` modules. Inside
``isolated(__file__)`` imports come from the FMU's resources; afterwards the
host's ``sys.path`` and ``sys.modules`` are as they were.
"""

import contextlib
import sys
from pathlib import Path

PACKAGE = "shiftact"


def _ours(name):
    return name == PACKAGE or name.startswith(PACKAGE + ".")


# pythonfmu 0.7.0 executes the slave script afresh for every fmi2Instantiate
# and never frees the result; reusing one import per resources folder (and
# content) keeps that per-instance leak to the slave class alone.
_LOADED = {}


def _key(here):
    pkg = Path(here) / PACKAGE
    files = sorted(pkg.rglob("*.py")) if pkg.is_dir() else []
    return here, tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files)


@contextlib.contextmanager
def isolated(slave_file):
    here = str(Path(slave_file).resolve().parent)
    key = _key(here)
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if _ours(k)}
    sys.modules.update(_LOADED.get(key, {}))
    sys.path.insert(0, here)
    try:
        yield
    finally:
        sys.path.remove(here)
        _LOADED[key] = {k: sys.modules.pop(k) for k in list(sys.modules) if _ours(k)}
        sys.modules.update(saved)
