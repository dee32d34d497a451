"""cosim tune's preset is its best feasible trial that also meets the run's
constraints on the nominal plant (cosim.studies.tuning.nominal): the searches'
variants never include the nominal plant, and the idealised cascade's best
trial overshot there."""

import math

from cosim.studies.tuning import engine, nominal, searches

OVERSHOOT = engine.Constraint("overshoot", "overshoot_max", 0.5e-3)
HOLD = engine.Constraint("hold_at_limit", "hold_at_limit_max", 0.01, strict=True)


def _rec(trial, objective, feasible=True, k=1.0):
    return {"trial": trial, "objective": objective, "feasible": feasible, "k": k,
            "state": "COMPLETE"}


SEARCHES = [[_rec(0, 0.20, k=0.0), _rec(1, 0.15, k=1.0), _rec(2, 0.10, feasible=False, k=2.0)],
            [_rec(0, 0.15, k=3.0), _rec(1, 0.17, k=4.0), _rec(2, math.inf, k=5.0)]]


def test_ranked_is_the_order_of_the_objective_then_search_then_trial():
    order = [(k, r["trial"]) for k, r in searches.ranked(SEARCHES)]
    assert order == [(0, 1), (1, 0), (1, 1), (0, 0)]   # (infeasible and infinite ones out)
    assert searches.overall_best(SEARCHES) == searches.ranked(SEARCHES)[0]


def _evaluator(overshoot_of_k, seen):
    def evaluate_many(batch):
        seen.append([g["k"] for g in batch])
        return [{"overshoot_max": overshoot_of_k[g["k"]], "hold_at_limit_max": 0.0,
                 "pruned": 0.0} for g in batch]
    return evaluate_many


def test_the_best_trial_that_holds_on_the_nominal_plant_is_chosen_a_batch_at_a_time():
    seen = []
    overshoot = {1.0: 0.8e-3, 3.0: 0.6e-3, 4.0: 0.4e-3, 0.0: 0.1e-3}
    k, rec, rejected = nominal.choose(SEARCHES, ["k"], _evaluator(overshoot, seen),
                                      [OVERSHOOT, HOLD], batch=2)
    assert (k, rec["trial"]) == (1, 1)
    assert rejected == [(0, 1, ["overshoot"]), (1, 0, ["overshoot"])]
    assert seen == [[1.0, 3.0], [4.0, 0.0]]   # two batches of two, the second one whole
    assert "search 0 trial 1 (overshoot)" in nominal.note(rejected)[0]


def test_the_best_trial_is_kept_without_a_line_when_it_holds():
    seen = []
    k, rec, rejected = nominal.choose(SEARCHES, ["k"], _evaluator(dict.fromkeys(
        (0.0, 1.0, 3.0, 4.0), 0.0), seen), [OVERSHOOT], batch=4)
    assert (k, rec["trial"], rejected, nominal.note(rejected)) == (0, 1, [], [])
    assert seen == [[1.0, 3.0, 4.0, 0.0]]


def test_a_pruned_nominal_run_rejects_and_the_search_gives_up_at_its_limit():
    def pruned(batch):
        return [{"overshoot_max": 0.0, "pruned": 1.0} for _ in batch]
    k, rec, rejected = nominal.choose(SEARCHES, ["k"], pruned, [OVERSHOOT], batch=1, limit=3)
    assert (k, rec) == (None, None)
    assert [b for *_, b in rejected] == [["pruned"]] * 3


def test_a_metric_the_nominal_runs_did_not_measure_breaks_its_limit():
    def silent(batch):
        return [{"pruned": 0.0} for _ in batch]
    _, rec, rejected = nominal.choose(SEARCHES, ["k"], silent, [OVERSHOOT], batch=4)
    assert rec is None and rejected[0][2] == ["overshoot"]
