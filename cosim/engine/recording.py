"""Trace recording: rows streamed to CSV in chunks (nothing lost if a run
stops early), optionally kept in memory, plus the JSON sidecar."""

import json
import platform
from pathlib import Path

import numpy as np


class Recorder:
    """Collects rows; writes ``csv_path`` in chunks of ``chunk`` rows. An
    observer of the master's loop (cosim.engine.master): the first row at
    begin, one row per step."""

    def __init__(self, columns, csv_path=None, keep=True, chunk=5000):
        self.columns = ["time"] + list(columns)
        self.csv_path = Path(csv_path) if csv_path else None
        self.keep = keep
        self.chunk = chunk
        self._pending = []
        self._kept = []
        self.rows = 0
        if self.csv_path:
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.csv_path, "w", newline="")
            self._fh.write(",".join(self.columns) + "\n")
        else:
            self._fh = None

    def add(self, t, values):
        self._pending.append([t] + list(values))
        self.rows += 1
        if len(self._pending) >= self.chunk:
            self.flush()

    observe = add

    def begin(self, t0, step, steps, values):
        self.add(t0, values)

    def end(self):
        self.flush()

    def flush(self):
        if not self._pending:
            return
        block = np.array(self._pending, dtype=float)
        if self._fh:
            write_rows(self._fh, block)
            self._fh.flush()
        if self.keep:
            self._kept.append(block)
        self._pending = []

    def close(self):
        self.flush()
        if self._fh:
            self._fh.close()
            self._fh = None

    def frame(self):
        """The kept rows as a pandas DataFrame (columns as in the CSV)."""
        import pandas as pd
        self.flush()
        data = np.vstack(self._kept) if self._kept else np.empty((0, len(self.columns)))
        return pd.DataFrame(data, columns=self.columns)


def write_rows(fh, block):
    """The rows of ``block`` (2-D floats) as CSV lines, each value as "%.17g"
    (repr-exact: identical runs give byte-identical files; the text of
    np.savetxt(fmt="%.17g")), formatted by one %-operation for the whole block:
    per-row formatting cost more than a native FMU step."""
    rows, cols = block.shape
    line = ",".join(["%.17g"] * cols) + "\n"
    fh.write((line * rows) % tuple(block.ravel().tolist()))


def write_sidecar(path, result, **info):
    """JSON with everything needed to reproduce and audit the run."""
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
    Path(path).write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n")
    return doc
