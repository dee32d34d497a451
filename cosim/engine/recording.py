"""Trace recording: rows streamed to CSV in chunks, the JSON sidecar, and the
files put in place only when the run has ended.

The CSV and JSON are written as hidden temporary files next to their final
names (cosim.engine.files.temporary: O_EXCL, never through a planted link) and
renamed into place by ``publish`` (CSV first, then the JSON that describes
it), so a run that stops, fails or is interrupted leaves either the previous
pair or the new complete one, and a run that cannot start leaves the
previous results untouched.
"""

import json
import os
import platform
from pathlib import Path

import numpy as np

from . import files

# Bytes per value in the CSV (%.17g: up to 24 characters and a comma, about
# 21 on average over a trace): the estimate the size check uses.
CSV_BYTES_PER_VALUE = 22


_PENDING = {}   # final path -> the temporary file it is written under until publish()


def temporary(path):
    """The hidden temporary file ``path`` is written under until publish()
    (made on first use)."""
    path = Path(path)
    if path not in _PENDING:
        _PENDING[path] = files.temporary(path)
    return _PENDING[path]


def publish(*paths):
    """Rename each path's temporary file into place, in the order given; if
    one cannot be, the rest are discarded and WriteError names it."""
    for i, path in enumerate(paths):
        try:
            os.replace(temporary(path), path)
        except OSError as exc:
            discard(*paths[i:])
            raise files.WriteError(path, exc) from None
        del _PENDING[Path(path)]


def discard(*paths):
    for path in paths:
        tmp = _PENDING.pop(Path(path), None)
        if tmp is not None:
            tmp.unlink(missing_ok=True)


class Recorder:
    """An observer of the master's loop (cosim.engine.master): the first row at
    begin, one row per step, every ``decimate``-th row kept; ``csv_path`` is
    written (under its temporary name) in chunks of ``chunk`` rows.

    ``keep``: True keeps every column in memory (``frame()``), a list of
    column names keeps only those (what the summary needs), False none.
    ``nonfinite`` lists the columns in which a NaN or inf was recorded.
    """

    def __init__(self, columns, csv_path=None, keep=True, chunk=5000, decimate=1):
        self.columns = ["time"] + list(columns)
        self.csv_path = Path(csv_path) if csv_path else None
        if keep is True:
            self._keep_idx = None
        else:
            self._keep_idx = [self.columns.index(c) for c in (keep or ()) if c in self.columns]
        self.kept_columns = self.columns if keep is True else \
            [self.columns[i] for i in self._keep_idx]
        self.keep = bool(self.kept_columns) and keep is not False
        self.chunk = chunk
        self.decimate = int(decimate)
        self._pending = []
        self._kept = []              # blocks, when rows are added without begin()
        self._store, self._filled = None, 0
        self._finite = np.ones(len(self.columns), bool)
        self._seen = 0
        self.rows = 0
        if self.csv_path:
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(temporary(self.csv_path), "w", newline="")
            self._fh.write(",".join(self.columns) + "\n")
        else:
            self._fh = None

    def add(self, t, values):
        self._seen += 1
        if (self._seen - 1) % self.decimate:
            return
        self._pending.append([t] + list(values))
        self.rows += 1
        if len(self._pending) >= self.chunk:
            self.flush()

    observe = add

    def begin(self, t0, step, steps, values):
        if self.keep:   # the rows to come are known: one array, no copies at the end
            self._store = np.empty((steps // self.decimate + 1, len(self.kept_columns)))
        self.add(t0, values)

    def end(self):
        self.flush()

    def flush(self):
        if not self._pending:
            return
        block, self._pending = np.array(self._pending, dtype=float), []
        self._finite &= np.isfinite(block).all(axis=0)
        if self._fh:
            write_rows(self._fh, block)
            self._fh.flush()
        if self.keep:
            kept = block if self._keep_idx is None else block[:, self._keep_idx]
            if self._store is not None:
                self._store[self._filled:self._filled + len(kept)] = kept
                self._filled += len(kept)
            else:
                self._kept.append(kept)

    @property
    def nonfinite(self):
        self.flush()
        return [c for c, ok in zip(self.columns, self._finite) if not ok]

    def close(self):
        self.flush()
        if self._fh:
            self._fh.close()
            self._fh = None

    def frame(self):
        """The kept rows as a pandas DataFrame (the kept columns, as in the CSV)."""
        import pandas as pd
        self.flush()
        if self._store is not None:
            data = self._store[:self._filled]
        else:
            data = np.vstack(self._kept) if self._kept else np.empty((0, len(self.kept_columns)))
            self._kept = [data]
        return pd.DataFrame(data, columns=self.kept_columns, copy=False)


def write_rows(fh, block):
    """The rows of ``block`` (2-D floats) as CSV lines, each value as "%.17g"
    (repr-exact: identical runs give byte-identical files; the text of
    np.savetxt(fmt="%.17g")), formatted by one %-operation for the whole block:
    per-row formatting cost more than a native FMU step."""
    rows, cols = block.shape
    line = ",".join(["%.17g"] * cols) + "\n"
    fh.write((line * rows) % tuple(block.ravel().tolist()))


def write_sidecar(path, result, **info):
    """JSON with everything needed to reproduce and audit the run, written
    under the temporary name (publish() puts it in place)."""
    import fmpy
    doc = {
        "status": result.status,
        "reason": result.reason,
        "steps_done": result.steps_done,
        "wall_time_s": round(result.wall_time, 6),
        "fmu_guids": result.guids,
        "parameters": result.parameters,
        "environment": {"python": platform.python_version(), "fmpy": fmpy.__version__,
                        "platform": platform.platform()},
    }
    doc.update(info)
    temporary(path).write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n")
    return doc
