"""The nominal plant's word on a tuning result.

The searches judge a gain set on M plant variants drawn from the uncertainty
file (and on its corners), never on the nominal plant itself, and a set that
meets every limit on its variants can break one there: the idealised
cascade's best trial overshot 0.5 mm on the nominal plant with one step of
delay. Every shipped preset is held to its own limits on its nominal plant in
both couplings (cosim.studies.coupling, tests/test_preset_coupling.py), so the
preset a tuning run writes is its best feasible trial that also meets the
run's constraints on the nominal plant, with and without the load and the
delay: the feasible trials in order of objective, one batch at a time, at
most CANDIDATES of them. The objective stays the variants' (the nominal runs
only accept or reject), so every law is ranked by the same measure.
"""

import pandas as pd

from . import searches

CANDIDATES = 12   # feasible trials tried on the nominal plant before giving up
FOLDER = "nominal"   # under the tuning folder: the nominal runs (a rerun reuses them)


def frame():
    """The one-row variants table of the nominal plant (no field varied)."""
    return pd.DataFrame([{}], index=pd.RangeIndex(1, name="sample"))


def choose(per_search, names, evaluate_many, constraints, batch, limit=CANDIDATES):
    """(k, record, rejected) of the best feasible trial whose gains ``names``
    meet every constraint on the nominal plant (``evaluate_many`` of a
    CosimObjective on frame()), tried ``batch`` at a time up to ``limit``;
    ``rejected`` lists (k, trial, [broken constraints]) of the better ones
    that did not. (None, None, rejected) when none of them holds."""
    candidates, rejected, batch = searches.ranked(per_search)[:limit], [], max(1, batch)
    for start in range(0, len(candidates), batch):
        part = candidates[start:start + batch]
        results = evaluate_many([{g: float(r[g]) for g in names} for _, r in part])
        for (k, rec), metrics in zip(part, results, strict=True):
            broken = [c.name for c in constraints if c.violation(metrics) > 0]
            if metrics.get("pruned") and not broken:
                broken = ["pruned"]
            if not broken:
                return k, rec, rejected
            rejected.append((k, int(rec["trial"]), broken))
    return None, None, rejected


def note(rejected):
    """The preset header's line on the better trials the nominal plant
    rejected (none: no line)."""
    if not rejected:
        return []
    said = "; ".join(f"search {k} trial {t} ({', '.join(b)})" for k, t, b in rejected)
    return [f"Nominal check: the better feasible trials break a limit on the nominal plant, "
            f"so this is the best one that does not: {said}."]

