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


@contextlib.contextmanager
def isolated(slave_file):
    here = str(Path(slave_file).resolve().parent)
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if _ours(k)}
    sys.path.insert(0, here)
    try:
        yield
    finally:
        sys.path.remove(here)
        for k in [k for k in sys.modules if _ours(k)]:
            del sys.modules[k]
        sys.modules.update(saved)
