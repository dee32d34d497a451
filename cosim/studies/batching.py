"""Batches of study runs: how many runs one Dask task carries, and the task's
payload.

A task is worth batching because Dask's handling of one (scheduling,
messages to and from the worker, the future here) costs milliseconds of
CPU on a machine the runs share, while a native run of a few seconds
simulated steps in about as long. A batch is sized from the runs' expected
cost to about BATCH_SECONDS of work, long enough that the handling is a few
per cent of it and short enough that a killed worker loses little, and
shrinking towards the end of a study (``sizes``) so that no worker waits
long for another's last batch.

The payload names what every run of the batch shares (scenario, settings,
FMU digests, each controller's preset values) once, and then each run's
sample, controller and sampled values: the job dicts of ``Study.jobs()``
are rebuilt from it on the worker (``unpack``), so a run is the same run
whatever batch it travels in.
"""

import math

BATCH_SECONDS = 0.15       # target work of one task
BATCHES_PER_WORKER = 4     # at least this many batches a worker (if runs allow)
# Expected cost of a run: around the stepping, and a step (every FMU of the
# system), by flavour; what other FMUs cost is unknown, so a run of those is
# counted as one of Python FMUs (one run a batch, as before batches).
RUN_SECONDS = 1e-3
STEP_SECONDS = {"native": 0.6e-6, "python": 80e-6}
SHARED = ("scenario", "source", "settings", "fmus")


def run_seconds(steps, flavour):
    """Expected seconds of one run of ``steps`` steps with ``flavour`` FMUs."""
    return RUN_SECONDS + steps * STEP_SECONDS.get(flavour, STEP_SECONDS["python"])


def batch_size(seconds_per_run):
    """The most runs a batch carries: about BATCH_SECONDS of work."""
    return max(1, int(BATCH_SECONDS / seconds_per_run))


def sizes(n_runs, workers, cap, after=0):
    """Batch sizes for ``n_runs`` runs on ``workers`` workers, at most ``cap``
    each: guided, each batch a share of the runs still to hand out (at least
    BATCHES_PER_WORKER batches a worker), so they shrink towards the end and
    the workers finish together instead of one waiting for another's last
    large batch. ``after``: runs submitted behind these (another study's),
    which count as still to hand out. A small study gets one run a batch,
    as before batches."""
    out, left = [], n_runs
    while left > 0:
        share = math.ceil((left + after) / (BATCHES_PER_WORKER * max(1, workers)))
        size = max(1, min(cap, share, left))
        out.append(size)
        left -= size
    return out


def pack(jobs, batch_sizes):
    """The payloads of ``jobs`` (Study.jobs() dicts of one study) in
    consecutive batches of ``batch_sizes``: [(jobs of the batch, payload)]."""
    out, start = [], 0
    for size in batch_sizes:
        part = jobs[start:start + size]
        start += size
        shared = {k: part[0][k] for k in SHARED}
        presets = {j["controller"]: j["preset"] for j in part}
        payload = {"shared": shared, "presets": presets,
                   "runs": [(j["sample"], j["controller"], j["values"]) for j in part]}
        out.append((part, payload))
    return out


def unpack(payload):
    """The job dicts of a payload, in order."""
    shared, presets = payload["shared"], payload["presets"]
    return [dict(shared, sample=sample, controller=c, values=values, preset=presets[c])
            for sample, c, values in payload["runs"]]
