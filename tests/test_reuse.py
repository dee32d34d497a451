"""Instances reused from run to run (studies: cosim.engine.instance.reusable)
give the trace of fresh ones bit for bit, for every FMU in both flavours,
also after a run that failed to start and after one that failed mid-run."""

import json

import numpy as np
import pytest

from cosim.analysis.runs import run_scenario
from cosim.engine import instance
from cosim.engine.instance import FmuError
from cosim.setup.actuator import Actuator

STOP = 1.5
CASES = [("ftac", None), ("adaptive", None), ("pid", None),
         ("ftac", Actuator(sensing="position"))]          # + the StateEstimator


def frame(controller, actuator, flavour, reuse, **kw):
    res, f, summary, _ = run_scenario("square", controller, stop_time=STOP, flavour=flavour,
                                      actuator=actuator, reuse=reuse, **kw)
    return res, f.to_numpy().view(np.int64), summary


def same(a, b):
    """Equal summaries, value for value (repr: a metric that does not apply is NaN,
    which == never finds equal to itself)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@pytest.mark.parametrize("flavour", ["native", "python"])
@pytest.mark.parametrize("controller,actuator", CASES)
def test_a_reused_instance_gives_the_fresh_trace(probe, flavour, controller, actuator):
    instance._POOL.clear()
    _, fresh, s_fresh = frame(controller, actuator, flavour, False)
    assert not instance._POOL                  # fresh instances are freed, not kept
    _, first, _ = frame(controller, actuator, flavour, True)
    kept = {k: list(v) for k, v in instance._POOL.items()}
    assert kept, "nothing was kept for reuse"
    res, again, s_again = frame(controller, actuator, flavour, True)
    assert res.status == "ok"
    assert {k: list(v) for k, v in instance._POOL.items()} == kept   # the same objects
    assert np.array_equal(fresh, first) and np.array_equal(fresh, again)
    assert same(s_fresh, s_again)
    # a run the plant refuses to start, one a third-party FMU fails mid-run, then ours again
    with pytest.raises(FmuError, match="cannot start"):
        frame(controller, actuator, flavour, True, overrides={"plant": {"R_a": -1.0}})
    system = probe if actuator is None else probe.with_name("probe-position.toml")
    res, _, _ = frame(controller, actuator, flavour, True, system_file=system,
                      overrides={"probe": {"t_bad": 0.7, "mode": 3.0}})
    assert res.status == "failed" and "probe failing on purpose" in res.reason
    res, after, _ = frame(controller, actuator, flavour, True)
    assert res.status == "ok" and np.array_equal(fresh, after)
    instance._POOL.clear()
