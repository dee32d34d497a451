"""Several instances: two in one process and two in two threads give the
trace of one instance alone (no shared mutable state, FMI 2.0 §2.1.5
canBeInstantiatedOnlyOncePerProcess = false)."""

import threading

from . import FAIL, NA, PASS, probe
from .driver import OK, Dut

STEPS = 200


def _fresh(fmu, name):
    dut = Dut(fmu, name=name)
    if not dut.c or dut.initialize() != OK:
        dut.close()
        return None
    return dut


def _alone(fmu):
    dut = _fresh(fmu, "alone")
    if dut is None:
        return None
    trace = dut.run(STEPS)
    dut.close()
    return trace


def _baseline(f):
    """One instance's trace, which two instances must each reproduce, or the
    (status, why) row when the probe cannot compare."""
    if f.md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
        return NA, "declares canBeInstantiatedOnlyOncePerProcess"
    alone = _alone(f)
    if not isinstance(alone, list):
        return FAIL, f"one instance alone: {alone or 'could not initialize'}"
    return alone


@probe("two-instances", "FMI 2.0 §4.3.1 (canBeInstantiatedOnlyOncePerProcess)")
def two_instances(ctx):
    """Two instances stepped alternately in one process equal one instance alone."""
    f = ctx.fmu
    alone = _baseline(f)
    if not isinstance(alone, list):
        return alone
    a, b = _fresh(f, "a"), _fresh(f, "b")
    if a is None or b is None:
        return FAIL, "a second instance could not be initialized"
    traces = ([], [])
    for _ in range(STEPS):
        for dut, trace in zip((a, b), traces, strict=True):
            y = dut.run(1)
            trace.extend(y if isinstance(y, list) else [y])
    a.close()
    b.close()
    same = [t == alone for t in traces]
    return (PASS, f"{STEPS} steps each, identical") if all(same) else \
        (FAIL, "interleaved instances differ from one alone")


@probe("threads", "FMI 2.0 §2.1.5 (instances are independent; thread safety per instance)")
def threads(ctx):
    """Two instances in two threads equal one instance alone."""
    f = ctx.fmu
    alone = _baseline(f)
    if not isinstance(alone, list):
        return alone
    duts = [_fresh(f, f"thread{k}") for k in range(2)]
    if None in duts:
        return FAIL, "a second instance could not be initialized"
    results = [None, None]

    def work(k):
        results[k] = duts[k].run(STEPS)
    workers = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()   # a hang is the suite's child-process timeout
    for dut in duts:
        dut.close()
    return (PASS, f"{STEPS} steps in each thread, identical") if results == [alone, alone] \
        else (FAIL, "the threads' traces differ from one instance alone")
