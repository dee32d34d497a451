"""Several independent searches of one tuning run (``cosim tune --seeds N``),
and what their spread says about a comparison of tuned laws.

One search gives one random hit of the optimum; N searches with samplers of
their own seeds, on the same variants and constraints, show how far that hit
is from repeating. Search 0 is the run's folder itself with the ``--seed``
sampler (so a folder tuned before --seeds continues as search 0), search k
lives in ``DIR/search-k`` with a sampler seeded by (seed, k); all share the
stored runs of DIR/evals. ``--budget`` counts trials per search.

Only search 0 starts from the given gains (the preset's, and a seed preset's
such as the conventional optimum an FTAC contains): the others start from
nothing, so their bests measure how well an independent search repeats.
Had every search begun with the same start, a start no search improves on
would be every seed's best, and a spread of 0 would hide a search that
cannot find the optimum on its own.

Two tuned laws tie when the gap between their objectives does not exceed
both the spread of the best objective across seeds (the larger of the two
laws') and two communication steps: they differ only when the gap exceeds
both (``tied``).
"""

import math
from pathlib import Path

import numpy as np

from ...setup.scenario import tomllib
from . import engine

SEARCH_DIR = "search-{k}"


def search_seed(seed, k):
    """The sampler seed of search k: ``seed`` for search 0, else one drawn
    from (seed, k)."""
    if k == 0:
        return int(seed)
    return int(np.random.SeedSequence(int(seed), spawn_key=(int(k),)).generate_state(1)[0])


def search_dir(out, k):
    return Path(out) if k == 0 else Path(out) / SEARCH_DIR.format(k=k)


def ranked(searches):
    """[(k, record)] of the feasible finished trials of every search, best
    first: the lowest objective, then the earliest search and trial (a trial
    that violates a constraint is never among them: engine.best's rule)."""
    found = [(r["objective"], k, r["trial"], r) for k, recs in enumerate(searches)
             for r in recs if r["feasible"] and math.isfinite(r["objective"])]
    return [(k, r) for _, k, _, r in sorted(found, key=lambda f: f[:3])]


def overall_best(searches):
    """(k, record) of the best feasible trial over the searches' records (the
    lowest objective, the earliest search of equals), or (None, None)."""
    order = ranked(searches)
    return order[0] if order else (None, None)


def record(searches, stopped):
    """The preset's [tuning] fields of the searches (their records, each
    search's stopping reason): per seed the best objective (nan without a
    feasible trial) and its trial, the finished, feasible, pruned and
    re-centred trials; ``stopped`` is "converged" when every search was,
    "budget" when every search ended one way or the other, else
    "interrupted" (a search's own reason None: it did not end)."""
    bests = [engine.best(recs) for recs in searches]
    finished = [[r for r in recs if r["state"] == "COMPLETE"] for recs in searches]
    return {
        "seeds": len(searches),
        "seed_best": [b["objective"] if b else math.nan for b in bests],
        "seed_best_trial": [b["trial"] if b else -1 for b in bests],
        "seed_trials": [len(f) for f in finished],
        "seed_feasible": [sum(r["feasible"] for r in f) for f in finished],
        "seed_pruned": [sum(bool(r.get("pruned")) for r in f) for f in finished],
        "seed_recentred": [sum(r.get("recentred_on", -1) >= 0 for r in f) for f in finished],
        "seed_stopped": [s or "interrupted" for s in stopped],
        "stopped": "converged" if all(s == "converged" for s in stopped) else
        "budget" if all(s in ("converged", "budget") for s in stopped) else "interrupted",
    }


def seed_spread(tuning):
    """The spread (max - min) of the best objective across a [tuning]
    record's seeds; 0 for a record of one search (or one from before
    --seeds, which says nothing of it)."""
    values = [v for v in tuning.get("seed_best", []) if math.isfinite(v)]
    return max(values) - min(values) if len(values) >= 2 else 0.0


def tied(a, b, step, metric="settling_mean"):
    """Whether two tuned laws ([tuning] records ``a``, ``b``) tie on
    ``metric``: their gap does not exceed both the larger seed spread and two
    communication steps of ``step`` s."""
    gap = abs(a[metric] - b[metric])
    return gap <= max(seed_spread(a), seed_spread(b), 2.0 * step)


def tuning_record(path):
    """The [tuning] table of a preset file ({} for a preset written by hand)."""
    with open(path, "rb") as fh:
        return tomllib.load(fh).get("tuning", {})


def verdict_rows(records, step):
    """One row per preset of ``records`` ({name: [tuning] record}) for the
    report's verdict (cosim.analysis.report.VERDICT_HEAD): its objective, each
    search's best and their spread (ms), how the searches stopped, its worst
    tuning variant (settling ms, force N, energy J, engagement m/s), and the
    presets it is slower than beyond the tie rule (tied, on ``step`` s)."""
    rows = []
    for name, rec in records.items():
        slower = [o for o, other in records.items() if o != name
                  and other["settling_mean"] < rec["settling_mean"]
                  and not tied(rec, other, step)]
        rows.append((name, f"{rec['settling_mean'] * 1e3:.2f}",
                     " / ".join(f"{b * 1e3:.2f}" for b in rec.get("seed_best", [])),
                     f"{seed_spread(rec) * 1e3:.2f}", rec.get("stopped", "n/a"),
                     f"{rec['settling_max_ideal'] * 1e3:.1f}", f"{rec['peak_force_max']:.0f}",
                     f"{rec['energy_max']:.1f}", f"{rec['engage_speed_max']:.3f}",
                     ", ".join(slower) or "none"))
    return rows
