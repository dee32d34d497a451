"""Fixed-step co-simulation master over components with the FMI 2.0 CS
interface: FMU instances (fmpy) and in-process sources.

Row k of the trace holds, at t_k = t_0 + k h, every component output readable
at t_k (after the doStep that ended there), which is the usual FMI master
convention: a sampled controller's ``u`` in row k is the duty the plant held
over [t_{k-1}, t_k]. A source's outputs after the step that ended at t_k are
its signals at t_k.

One loop over stages serves both orders; they differ only in which values a
stage reads:
- gauss-seidel: the values as they are now, so each component reads the
  outputs its predecessors in the execution order just produced (controller
  then plant: the duty computed from the samples at t_k drives the plant over
  [t_k, t_{k+1}]; sources step last, so everyone reads their values at t_k);
- jacobi: the values of t_k, copied before the first stage.

The steps run in Python (the reference) or, over compiled FMUs, in the
native stepping kernel (cosim.engine.kernel), bit for bit the same. Either
way, recording, pacing and progress are observers of the loop: each gets
begin(t_0, h, n, values) once, rows(block) with the rows of the steps since
the last call (an array: t_k, then the values in column order) and end() when
the loop stops, however it stops. An observer with ``per_step = True`` (the
pacer) gets every step as its own block.

An output that becomes NaN or infinite fails the run at that step (after its
row was delivered): a result built on it would look valid. An observer that
has seen enough (a tuning run's verdict, cosim.analysis.streamed) raises
RunStopped from rows(): the loop ends after that block, status ``stopped``,
and ``steps_done`` counts the steps up to the row it stopped at (the stepping
may have gone on to the end of the block, whose length depends on timing).
"""

import math
import operator
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import CosimError
from .instance import FmuError, NonFinite
from .interrupts import PENDING, reason
from .protocols import Component, Observer

ALGORITHMS = ("gauss-seidel", "jacobi")
BLOCK_ROWS = 1000   # rows the Python loop hands its observers at once


class MasterError(CosimError, ValueError):
    """The run cannot start: bad step, time, algorithm or connection."""


class RunStopped(Exception):
    """Raised by an observer's rows(): the run needs no more steps (its message
    says why); the loop stops after the block it was handed. ``steps``: how
    many steps the run needed, up to the row that decided it (None: the whole
    block), so that a stopped run's step count does not depend on how the
    stepping chunked its rows."""

    def __init__(self, why, steps=None):
        super().__init__(why)
        self.steps = steps


class RunResult:
    def __init__(self):
        self.status = "not started"
        self.reason = None
        self.steps_done = 0
        self.wall_time = 0.0       # s, initialization included
        self.stepping_time = 0.0   # s, the stepping loop only
        self.stepping_cpu_time = 0.0   # s of this process's CPU in the loop (load-robust)
        self.guids = {}
        self.parameters = {}
        self.realtime = None   # pacing report of a --realtime run
        self.nonfinite = []    # the column whose non-finite value failed the run
        self.loop = None       # the stepping loop that ran: "kernel" or "python"


def _gather(idx):
    """vals -> the values at the indices idx, as a tuple (itemgetter of one index
    would return a bare value)."""
    if len(idx) == 1:
        i = idx[0]
        return lambda vals: (vals[i],)
    return operator.itemgetter(*idx)


def steps_for(start: float, stop: float, h: float) -> int:
    if not (h > 0 and math.isfinite(h)):
        raise MasterError(f"step must be a positive number of seconds, got {h!r}")
    if not math.isfinite(stop):
        raise MasterError(f"stop time must be a finite number of seconds, got {stop!r}")
    if not stop > start:
        raise MasterError(f"stop time {stop!r} must be after the start time {start!r}")
    span = stop - start
    n = round(span / h)
    if n < 1:
        raise MasterError(f"stop time {stop!r} is less than one step of {h!r} s after the "
                          f"start time {start!r}")
    # relative to the run's length: an absolute slack would let a run shorter
    # than a few ns be rounded to whole steps of anything
    if abs(n * h - span) > 1e-9 * span:
        raise MasterError(f"stop time {stop!r} is not a whole number of steps of {h!r} s")
    return n


class CoSimulation:
    """Components wired by connections, ready to step.

    ``components`` ({instance: Component}) gives the trace's column order and
    is owned from here on (closed by close(), or at once if wiring fails);
    ``order`` the execution order (default: the same); ``parameters``
    ({instance: {name: value}}) are applied as they are: they were merged and
    checked against the model descriptions before (cosim.setup.experiment).
    """

    def __init__(self, components: Mapping[str, Component],
                 connections: Sequence[tuple[str, str]],
                 parameters: Mapping[str, Mapping[str, Any]], algorithm: str = "gauss-seidel",
                 order: Sequence[str] | None = None) -> None:
        self.instances = dict(components)
        try:
            if algorithm not in ALGORITHMS:
                raise MasterError(f"unknown algorithm {algorithm!r}"
                                  f" (have: {', '.join(ALGORITHMS)})")
            self.algorithm = algorithm
            self.parameters = parameters
            self._wire(connections, list(order or self.instances))
        except Exception:
            self.close()
            raise

    def _wire(self, connections, order):
        # Every output gets a slot in one flat list, in column order; inputs are
        # read from slots by index.
        self.columns, out_ports = [], {}
        for inst, comp in self.instances.items():
            outs = comp.names("output", numeric=True)
            out_ports[inst] = (comp.port(outs), len(self.columns))
            self.columns += [f"{inst}.{n}" for n in outs]
        slot = {c: i for i, c in enumerate(self.columns)}
        wiring = {inst: ([], []) for inst in self.instances}
        for src, dst in connections:
            if src not in slot:
                raise MasterError(f"{src} is not an output")
            inst, var = dst.split(".", 1)
            if inst not in self.instances:
                raise MasterError(f"connection target {dst!r} is not a component input")
            wiring[inst][0].append(var)
            wiring[inst][1].append(slot[src])
        # (component, input port or None, input slots, output port, first output slot)
        self.stages = []
        for inst in order:
            comp, (names, idx) = self.instances[inst], wiring[inst]
            oport, base = out_ports[inst]
            self.stages.append((comp, comp.port(names) if names else None, idx, oport, base))

    def close(self) -> None:
        for comp in self.instances.values():
            comp.close()

    def initialize(self, start_time: float, stop_time: float | None) -> None:
        for inst, comp in self.instances.items():
            comp.initialize(start_time, stop_time, self.parameters.get(inst, {}))

    def result(self) -> RunResult:
        """A RunResult of this simulation before its first step: the GUIDs of
        its FMUs and its parameters."""
        res = RunResult()
        res.guids = {inst: c.guid for inst, c in self.instances.items() if c.guid is not None}
        res.parameters = self.parameters
        return res

    def run(self, stop_time: float, step: float, observers: Sequence[Observer] = (),
            start_time: float = 0.0, kernel: Any = None) -> RunResult:
        """Step from start to stop. A run that cannot start (an FMU refuses its
        initialization) raises FmuError; once stepping, an FMU failure, a
        non-finite output or a signal (cosim.engine.interrupts) ends the loop
        at a step boundary and the result says where and why. ``kernel``
        (cosim.engine.kernel.Kernel) runs the steps in C where it can
        (Kernel.supports), else the Python loop below does (the reference:
        both give the same trace bit for bit); ``result.loop`` says which."""
        n = steps_for(start_time, stop_time, step)
        res = self.result()
        if kernel is not None and not kernel.supports(self):
            kernel = None   # a component it cannot step (Kernel.supports): the Python loop
        res.loop = "kernel" if kernel is not None else "python"
        t_wall = time.perf_counter()
        try:
            self.initialize(start_time, stop_time)
        except FmuError as exc:
            raise FmuError(f"the run cannot start: {exc}") from None
        vals = [0.0] * len(self.columns)
        for _, _, _, oport, base in self.stages:
            vals[base:base + oport.n] = oport.get()
        for obs in observers:
            obs.begin(start_time, step, n, vals)
        deliver = [obs.rows for obs in observers]
        per_step = any(getattr(obs, "per_step", False) for obs in observers)
        res.status = "running"
        done = 0
        t_loop, cpu_loop = time.perf_counter(), time.process_time()
        try:
            for _ in finite_rows(self.columns, [[start_time] + vals]):
                pass   # the first row went to begin(); only its check here
            blocks = (kernel.blocks(self, vals, n, start_time, step, per_step) if kernel
                      else self._python_blocks(vals, n, start_time, step, per_step))
            for block in blocks:
                done += len(block)   # (stepped, also when an observer stops the run here)
                for f in deliver:
                    f(block)
            if PENDING.signum and done < n:
                res.status, res.reason = "interrupted", reason(PENDING.signum)
            else:
                res.status = "ok"
        except RunStopped as exc:
            res.status, res.reason = "stopped", str(exc)
            done = done if exc.steps is None else min(done, exc.steps)
        except NonFinite as exc:
            res.status, res.reason, res.nonfinite = "failed", str(exc), [exc.column]
        except FmuError as exc:
            res.status, res.reason = "failed", str(exc)
        except KeyboardInterrupt:
            res.status, res.reason = "interrupted", "interrupted by the user"
        finally:
            res.steps_done = done
            for obs in observers:
                obs.end()
            res.stepping_time = time.perf_counter() - t_loop
            res.stepping_cpu_time = time.process_time() - cpu_loop
            res.wall_time = time.perf_counter() - t_wall
        return res

    def _python_blocks(self, vals, n, start_time, step, per_step):
        """The loop in Python: rows (time first) of steps 0 .. n - 1 in blocks
        of BLOCK_ROWS (one with a pacing observer), each checked for
        non-finite values; stops at a step boundary on a pending signal."""
        # stages bound once: (advance one step, output slots)
        stages = [(comp.stepper(iport, _gather(idx) if idx else None, oport, step), base,
                   base + oport.n) for comp, iport, idx, oport, base in self.stages]
        jacobi = self.algorithm == "jacobi"
        size = 1 if per_step else BLOCK_ROWS
        pending = PENDING
        rows = []
        try:
            t_next = start_time
            for k in range(n):
                if pending.signum:
                    break
                t = t_next                       # start_time + k * step
                read = list(vals) if jacobi else vals
                for advance, lo, hi in stages:
                    vals[lo:hi] = advance(read, t)
                t_next = start_time + (k + 1) * step
                rows.append([t_next] + vals)
                if len(rows) == size:
                    yield from finite_rows(self.columns, rows)
                    rows = []
        except FmuError:
            if rows:
                yield from finite_rows(self.columns, rows)
            raise
        if rows:
            yield from finite_rows(self.columns, rows)


def finite_rows(columns: Sequence[str], rows: Any) -> Iterator[np.ndarray]:
    """Yield ``rows`` (time, then a value per column) as one array; if a value
    is not finite, yield the rows up to and including its row, then raise
    NonFinite for it (the first in time, then in column order)."""
    block = np.array(rows, dtype=float)
    ok = np.isfinite(block)
    if ok.all():
        yield block
        return
    r, c = np.argwhere(~ok)[0]
    yield block[:r + 1]
    raise NonFinite(columns[c - 1], float(block[r, c]), float(block[r, 0]))
