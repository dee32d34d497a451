"""A run's summary: the one implementation, fed a run's rows as they come
(a Recorder's sink) or a whole trace at once (``summarise``), with the same
values bit for bit however the rows are cut, and in memory bounded by the
scenario's edge spacing instead of the run's length.

The per-shift metrics (step, shift phase, hold phase) only look at one segment
between two reference edges and the one before it, so only those rows are
kept: a segment is judged by metrics' own functions when the first row of the
next one arrives, and the rows before it are dropped. The whole-run sums
(IAE, ISE, ITAE, effort, total variation, energy, time at the duty limit) are
exact sums rounded once (cosim.analysis.exact_sum, = math.fsum), which have no
order: chunks of any size give the same double, and no numpy version changes
it.

What still grows with the run: the summary itself (a dict per shift). A
segment longer than the others (a last hold to the end of a long run) is held
whole: its hold phase's standard deviation takes two passes over it.
"""

import numpy as np

from ..engine.master import RunStopped
from . import metrics, shift, verdict
from .exact_sum import ExactSum

SUMS = ("IAE", "ISE", "ITAE", "control_effort", "u_tv", "energy", "saturated")


class _Columns:
    """Where the summary's columns are in a row (None: not in the trace)."""

    def __init__(self, columns):
        col = {c: j for j, c in enumerate(columns)}
        self.ok = "plant.x" in col and "reference.x_ref" in col
        self.x = col.get(metrics.position_column(col))
        self.xr = col.get("reference.x_ref")
        self.u = col.get("controller.u")
        self.i = col.get("plant.i")
        self.nut = col["plant.x"] if "plant.x_fork" in col else None   # with backlash
        self.shift = {c: col[c] for c in metrics.SHIFT_COLUMNS + shift.OPTIONAL if c in col} \
            if all(c in col for c in metrics.SHIFT_COLUMNS) else None


class StreamingSummary:
    """The summary of a run from its rows as they come (a Recorder's sink:
    begin(columns, rows), then rows(block) of those columns, time first,
    blocks it may keep; once per run);
    ``result()`` gives the summary dict ({"steps", "hold", "run"}), or None
    for a trace that has none (fewer than two rows, no position or
    reference). ``limits`` (cosim.analysis.verdict): each segment closed
    while the run goes on is judged against them, and the first that breaks
    one stops the run (RunStopped); the summary then holds the segments
    judged up to it."""

    def __init__(self, scen, parameters, limits=None):
        self.scen = scen
        self.limits = verdict.check(limits) if limits else None
        self._stopped = False   # by the limits: the whole-run figures depend on the chunks
        self.plant = parameters.get("plant", {})
        self.u_max = parameters.get("controller", {}).get("u_max", 1.0)
        self.columns = []
        self._c = _Columns(())          # until begin() names the columns
        self.planned = 0                # rows the run will have
        self.n = 0                      # rows seen
        self._blocks, self._base = [], 0  # rows kept, from row _base (the last segment's start)
        self._last = None               # the last row seen
        self._t0 = self._x_initial = self._dt = None   # from the first rows
        self.edges = None               # once two rows give the sample interval
        self._marks = None              # ITAE's restarts (metrics.edge_marks)
        self._next = 0                  # the next edge whose first row is not seen yet
        self._open = None               # (k, t_edge, first row) of the open segment
        self.steps, self.holds, self._hold_ends = [], [], []
        self._sums = {name: ExactSum() for name in SUMS}
        self._max_e = 0.0
        self._last_whole = None         # the last row folded into the whole-run sums
        self._held = [0, 0]             # hold-phase rows, of which at the limit

    @property
    def ok(self):
        """The trace has a position and a reference (else no summary)."""
        return self._c.ok

    def begin(self, columns, rows):
        self.columns = list(columns)
        self._c = _Columns(self.columns)
        self.planned = rows

    # -- rows in -------------------------------------------------------------
    def rows(self, block):
        if not self.ok or not len(block):
            return
        if self.n == 0:
            self._t0, self._x_initial = block[0, 0], self.plant.get("x0", block[0, self._c.x])
        self._whole_run(block)
        self._blocks.append(block)
        c0 = self.n
        self.n += len(block)
        self._last = block[-1]
        if self.edges is None and self.n >= 2:
            rows = np.concatenate(self._blocks)
            self._dt = rows[1, 0] - rows[0, 0]
            # every edge the planned trace has (a later one has no rows: no segment)
            self.edges = metrics.summary_edges(self.scen, self._t0 + self.planned * self._dt,
                                               self._dt)
            self._marks = metrics.edge_marks(self._t0, self.edges)
            self._whole_run(rows)
            c0 = 0
            block = rows
        if self.edges is not None:
            self._boundaries(block, c0)
            self._hold_so_far(self.n)

    def _whole_run(self, block):
        """Fold ``block`` into the whole-run sums and extremes (after the first
        two rows; before them the rows wait for the edges). The interval from
        the previous block's last row comes first, as a block of two rows."""
        if self.edges is None:
            return
        if self._last_whole is not None:
            self._fold(np.stack([self._last_whole, block[0]]), False)
        self._fold(block, self._last_whole is None)
        self._last_whole = block[-1]

    def _fold(self, rows, first):
        """The terms of the intervals of ``rows`` (``first``: rows from row 0,
        whose duty was held by no interval)."""
        c = self._c
        e = rows[:, c.x] - rows[:, c.xr]
        self._max_e = max(self._max_e, np.max(np.abs(e)))
        if len(rows) < 2:
            return
        t = rows[:, 0]
        u = None if c.u is None else rows[:, c.u]
        i = None if c.i is None else rows[:, c.i]
        terms = metrics.interval_terms(t, e, metrics.time_since_edge(t, self._marks), u, i,
                                       self.u_max)
        for name, values in terms.items():
            self._sums[name].add(values)
        if u is not None and len(rows) > (2 if first else 1):   # the held duty's steps
            self._sums["u_tv"].add(np.abs(np.diff(u[1:] if first else u)))

    # -- segments ------------------------------------------------------------
    def _boundaries(self, block, c0):
        """Close each segment whose next edge's first row is in ``block``
        (rows c0...)."""
        t = block[:, 0]
        while self._next < len(self.edges):
            edge = self.edges[self._next]
            pos = int(np.searchsorted(t, edge - 1e-9))
            if pos == len(t):
                return
            self._hold_so_far(c0 + pos)
            why = self._close(c0 + pos)
            if why:   # the segment starting here is not judged: no rows of it count
                self._stopped = True
                raise RunStopped(why, steps=c0 + pos)
            self._open = (self._next, edge, c0 + pos)
            self._next += 1

    def _hold_so_far(self, upto):
        """Stop the run (RunStopped) at the first row before ``upto`` at which
        the open segment's hold phase has so many samples at the duty limit
        that its share breaks the hold limit however the rest of it goes: at
        least bound x (the most samples it can have) + 1. The hold up to that
        row joins the summary (its share is then over the bound too), the
        segment's step, not judged, does not. Row by row, so the stopping
        row does not depend on how the stepping chunks the rows."""
        if not (self.limits and "hold_at_limit" in self.limits and self._open is not None
                and self._c.u is not None):
            return
        k, t_edge, first = self._open
        rows = self._kept()[first - self._base:upto - self._base]
        j0 = metrics.hold_start(rows[:, 0], t_edge, metrics.HOLD_DELAY)
        if len(rows) - j0 < 2:
            return
        end = self.edges[k + 1] if k + 1 < len(self.edges) else \
            self._t0 + self.planned * self._dt
        most = int((end - rows[j0, 0]) / self._dt) + 2
        counts = np.cumsum(metrics.at_limit(rows[j0:, self._c.u], self.u_max))
        hit = int(np.searchsorted(counts, self.limits["hold_at_limit"] * most + 1))
        if hit == len(counts):
            return
        self._open, self._stopped = None, True
        last = j0 + max(hit, 1)   # (a hold of at least two samples)
        self._hold(k, t_edge, rows[:last + 1])
        t_stop = float(rows[last, 0])
        self.holds[-1]["to"] = self._hold_ends[-1] = t_stop
        raise RunStopped(f"hold from {t_edge + metrics.HOLD_DELAY:g} s: {int(counts[hit])} of "
                         f"its at most {most} samples at the duty limit by {t_stop:g} s",
                         steps=first + last + 1)

    def _kept(self):
        rows = np.concatenate(self._blocks) if len(self._blocks) > 1 else self._blocks[0]
        self._blocks = [rows]
        return rows

    def _close(self, end):
        """Judge the open segment, rows [first, end): row ``end`` (the next
        segment's first, which its shift phase may reach) is kept. Returns why
        it breaks the limits, if it does."""
        if self._open is None:
            return None
        k, t_edge, first = self._open
        self._open = None
        if end - first < 2:
            return None
        rows = self._kept()
        a, b = first - self._base, end - self._base
        seg = rows[a:b]
        t, x, xr = seg[:, 0], seg[:, self._c.x], seg[:, self._c.xr]
        start = metrics.step_start(first == 0, self._x_initial, rows[:a, self._c.xr])
        step = metrics.step_of_segment(k, t_edge, t, x, xr, start)
        if step:
            self.steps.append(step)
            if self._c.shift is not None:
                win = rows[a:]
                metrics.shift_phase(step, metrics.shift_end(step, self.edges), win[:, 0],
                                    win[:, self._c.x], {c: win[:, j] for c, j in
                                                      self._c.shift.items()}, self.plant)
        n_holds = len(self.holds)
        if self._c.u is not None:
            self._hold(k, t_edge, seg)
        self._blocks = [rows[a:]]   # the rows before this segment are done
        self._base = first
        if self.limits is None:
            return None
        return verdict.verdict(self.limits, step,
                               self.holds[-1] if len(self.holds) > n_holds else None)

    def _hold(self, k, t_edge, seg):
        j0 = metrics.hold_start(seg[:, 0], t_edge, metrics.HOLD_DELAY)
        if len(seg) - j0 < 2:
            return
        tail = seg[j0:]
        u = tail[:, self._c.u]
        x = tail[:, self._c.x]
        nut = None if self._c.nut is None else tail[:, self._c.nut]
        next_edge = self.edges[k + 1] if k + 1 < len(self.edges) else np.inf
        self.holds.append(metrics.hold_of_phase(k, t_edge + metrics.HOLD_DELAY, next_edge,
                                                self._dt, u, self.u_max, x, nut, tail[:, 0]))
        self._hold_ends.append(next_edge)
        self._held[0] += len(u)
        self._held[1] += int(np.count_nonzero(metrics.at_limit(u, self.u_max)))

    # -- the summary ---------------------------------------------------------
    def result(self):
        if not self.ok or self.n < 2:
            return None
        self._close(self.n)
        t_last = self._last[0]
        # the last hold ends with the trace
        for hold, end in zip(self.holds, self._hold_ends, strict=True):
            hold["to"] = float(min(end, t_last))
        summary = {"steps": self.steps}
        if self._c.u is None:
            return summary
        summary["hold"] = self.holds
        if self._stopped:   # (its sums end where the stepping chunk of the stop did)
            return summary
        sums = {name: total.total() for name, total in self._sums.items()}
        hold_share = float(np.float64(self._held[1]) / self._held[0]) if self.holds else None
        summary["run"] = metrics.run_result(sums, t_last - self._t0, self._max_e, hold_share,
                                            self.plant.get("V_bat") if self._c.i is not None
                                            else None)
        return summary


def summarise(frame, scen, parameters):
    """Per-step, hold-phase and whole-run metrics of a whole trace (a DataFrame
    with the master's columns) of scenario ``scen`` run with ``parameters``:
    the StreamingSummary of its rows given in one block, or None (as
    ``result()``)."""
    columns = [c for c in metrics.SUMMARY_COLUMNS if c in frame]   # time first
    summary = StreamingSummary(scen, parameters)
    summary.begin(columns, len(frame))
    summary.rows(frame[columns].to_numpy(np.float64))
    return summary.result()
