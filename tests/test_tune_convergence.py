"""cosim tune to convergence: a search stops after --patience trials without
improvement (where an uninterrupted one does), re-centres when too few trials
are feasible, several searches record their spread, and the tie rule of two
tuned laws; and pruning: a run stopped at its first broken limit, and a pruned
trial evaluation with the feasible trials and metrics of the full one."""

import json
import math

import pandas as pd
import pytest

from cosim.analysis.runs import run_scenario
from cosim.cli import main
from cosim.engine import kernel
from cosim.setup import scenario as scenario_mod
from cosim.setup.registry import PRESET_DIR, registry
from cosim.setup.scenario import tomllib
from cosim.studies.study import draw_variants
from cosim.studies.tuning import engine, objective, searches, space
from test_tune import SHORT  # a 3 s square wave: a tuning trial of a few runs

SPACE = space.from_table({"a": (0.1, 100.0, "log"), "b": (-1.0, 1.0, "linear")})


def bowl(g):
    """Minimum 0 at a = 10, b = 0.3 (a on a log scale)."""
    return {"cost": (math.log10(g["a"]) - 1.0) ** 2 + (g["b"] - 0.3) ** 2, "b": g["b"],
            "a": g["a"]}


def tuner(path, constraints=(), seed=1, **kw):
    return engine.Tuner(path, SPACE, "cost", constraints, seed=seed, batch=3, n_startup=4, **kw)


def test_patience_stops_a_search_that_no_longer_improves(tmp_path):
    with tuner(tmp_path / "p") as t:
        recs = t.run(bowl, budget=200, patience=6)
    assert t.stopped == "converged" and len(recs) < 200
    best = engine.best(recs)
    # stopped at the first batch boundary with 6 trials after the best, none better
    assert len(recs) - (best["trial"] + 1) >= 6
    assert len(recs) - (best["trial"] + 1) < 6 + 3
    assert all(r["objective"] >= best["objective"] for r in recs[best["trial"]:])
    # the same trials as a search with no patience, up to where it stopped
    whole = tuner(tmp_path / "w").run(bowl, budget=len(recs))
    assert [(r["a"], r["b"]) for r in whole] == [(r["a"], r["b"]) for r in recs]
    with tuner(tmp_path / "s") as short:
        short.run(bowl, budget=5, patience=50)
    assert short.stopped == "budget"


def test_no_feasible_trial_never_converges():
    recs = [{"trial": n, "state": "COMPLETE", "feasible": False, "objective": 0.1}
            for n in range(100)]
    assert not engine.converged(recs, 5)
    recs[3]["feasible"] = True
    assert engine.converged(recs, 96) and not engine.converged(recs, 97)
    assert not engine.converged(recs, None)


def test_a_search_with_few_feasible_trials_recentres(tmp_path):
    """a >= 60 is feasible (about 7 % of the log range): after 8 trials with
    under 10 % feasible the next batch is drawn within 10 % of each range
    around the least violating trial, and it says so; without re-centring no
    trial does."""
    feasible_a = [engine.Constraint("a_large", "minus_a", -60.0)]

    def cost(g):
        return dict(bowl(g), minus_a=-g["a"])

    recs = tuner(tmp_path / "r", feasible_a, recentre=True).run(cost, budget=30)
    moved = [r for r in recs if r["recentred_on"] >= 0]
    assert moved and moved[0]["trial"] >= 8
    for r in moved:
        centre = recs[r["recentred_on"]]
        assert abs(math.log(r["a"] / centre["a"])) <= 0.1 * math.log(1000) + 1e-12
        assert abs(r["b"] - centre["b"]) <= 0.1 * 2 + 1e-12
    with tuner(tmp_path / "n", feasible_a) as t:
        plain = t.run(cost, budget=30)
    assert all(r["recentred_on"] < 0 for r in plain)
    # re-centring joins the identity: a folder searched without it is refused
    with pytest.raises(engine.TuneStateError, match="different recentre"):
        tuner(tmp_path / "n", feasible_a, recentre=True)


def test_search_seeds_and_folders(tmp_path):
    assert searches.search_seed(7, 0) == 7
    seeds = {searches.search_seed(7, k) for k in range(1, 5)}
    assert len(seeds) == 4 and 7 not in seeds
    assert searches.search_dir(tmp_path, 0) == tmp_path
    assert searches.search_dir(tmp_path, 2) == tmp_path / "search-2"


def _rec(trial, objective, feasible=True, **kw):
    return dict(trial=trial, objective=objective, feasible=feasible, state="COMPLETE", **kw)


def test_record_of_several_searches():
    a = [_rec(0, 0.2), _rec(1, 0.15), _rec(2, 0.1, feasible=False, pruned=True)]
    b = [_rec(0, 0.3, feasible=False), _rec(1, 0.12, recentred_on=0)]
    c = [_rec(0, 0.5, feasible=False)]
    r = searches.record([a, b, c], ["converged", "budget", "budget"])
    assert r["seeds"] == 3 and r["seed_best"][:2] == [0.15, 0.12] and math.isnan(r["seed_best"][2])
    assert r["seed_best_trial"] == [1, 1, -1] and r["seed_trials"] == [3, 2, 1]
    assert r["seed_feasible"] == [2, 1, 0] and r["seed_pruned"] == [1, 0, 0]
    assert r["seed_recentred"] == [0, 1, 0] and r["stopped"] == "budget"
    assert searches.record([a], ["converged"])["stopped"] == "converged"
    cut = searches.record([a, b], ["converged", None])
    assert cut["stopped"] == "interrupted" and cut["seed_stopped"] == ["converged", "interrupted"]
    assert searches.overall_best([a, b, c])[0] == 1
    assert searches.overall_best([c]) == (None, None)


def test_two_laws_tie_within_the_seed_spread_or_two_steps():
    h = 1e-3
    a = {"settling_mean": 0.1200, "seed_best": [0.1200, 0.1230, 0.1260]}   # spread 6 ms
    b = {"settling_mean": 0.1250, "seed_best": [0.1250, 0.1251]}
    assert searches.seed_spread(a) == pytest.approx(0.006)
    assert searches.tied(a, b, h)                         # 5 ms gap < 6 ms spread
    one = {"settling_mean": 0.1200}                       # a record from before --seeds
    assert searches.seed_spread(one) == 0.0
    assert searches.tied(one, {"settling_mean": 0.1219}, h)       # under two steps
    assert not searches.tied(one, {"settling_mean": 0.1221}, h)   # over both
    assert not searches.tied(one, b, h) and searches.tied(one, b, 3e-3)


def test_presets_without_the_seed_fields_still_load(tmp_path):
    """A preset written before --seeds (no seeds fields) loads, with a spread of 0;
    the shipped idealised set records three searches and their spread."""
    text = (PRESET_DIR / "ftac-tuned.toml").read_text()
    old = "\n".join(line for line in text.splitlines()
                    if not line.startswith(("seeds", "seed_", "stopped", "patience")))
    path = tmp_path / "ftac-tuned.toml"
    path.write_text(old + "\n")
    record = searches.tuning_record(path)
    assert "seeds" not in record and searches.seed_spread(record) == 0.0
    assert registry().read_preset(path) == "ftac-tuned"
    for name in ("ftac-tuned", "pid-tuned"):
        record = searches.tuning_record(PRESET_DIR / f"{name}.toml")
        best = record["seed_best"]
        assert record["seeds"] == 3 == len(best)
        assert searches.seed_spread(record) == max(best) - min(best) > 0.0
    # the -real set too: three searches, every one converged
    for name in registry().preset_sets("-tuned-real"):
        record = searches.tuning_record(PRESET_DIR / f"{name}.toml")
        assert record["seeds"] == 3 == len(record["seed_best"]), name
        assert record["stopped"] == "converged" and searches.seed_spread(record) > 0.0, name


# ---------------------------------------------------------------- pruning

def test_a_run_stops_at_its_first_broken_limit(fmu_paths):
    """With an overshoot limit the first shift breaks, the run stops once its
    segment is judged (at the next edge, 10 s, in the stepping chunk of that
    row): the shifts it judged are the full run's, bit for bit."""
    scen = scenario_mod.load("bench")
    kw = dict(controller="ftac", keep=False, flavour="native")
    full, _, whole, _ = run_scenario(scen, **kw)
    first = whole["steps"][0]
    limit = first["overshoot"] / 2 if first["overshoot"] > 0 else None
    limits = {"overshoot": limit} if limit else {"steady_error": abs(
        first["steady_state_error"]) / 2}
    res, _, part, _ = run_scenario(scen, limits=limits, **kw)
    assert full.status == "ok" and res.status == "stopped" and "shift at 5 s" in res.reason
    assert res.steps_done < full.steps_done
    assert same(part["steps"], whole["steps"][:1])
    assert same(part["hold"], [dict(h, to=part["hold"][i]["to"]) for i, h in
                               enumerate(whole["hold"][:len(part["hold"])])])
    again, _, every, _ = run_scenario(scen, limits={"overshoot": 1.0}, **kw)   # never broken
    assert again.status == "ok" and same(every["steps"], whole["steps"])


def same(a, b):
    """Equal summaries, NaN included (the second bump of a shift without one)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_a_chattering_hold_stops_the_run_as_soon_as_its_share_is_certain(fmu_paths,
                                                                          monkeypatch):
    """The paper's k2 = k3 = 2000 limit-cycle at 1 ms: the hold after the
    first shift (from 6 s to the next at 10 s) has over 1 % of its 4000
    samples at the limit long before it ends, and the run stops at the row
    where that is certain (the 42nd at the limit: 1 % of at most 4002, plus
    one): the hold so far in the summary with a share above 1 %, as the full
    run's has, the shift not judged; the same row with the kernel's chunks as
    with the Python loop's blocks of 1000 rows."""
    scen = scenario_mod.load("bench")
    kw = dict(controller="ftac", keep=False, flavour="native", stop_time=12.0,
              overrides={"controller": {"k2": 2000.0, "k3": 2000.0}})
    _, _, whole, _ = run_scenario(scen, **kw)
    assert whole["hold"][0]["at_limit_share"] >= 0.01
    res, _, part, _ = run_scenario(scen, limits={"hold_at_limit": 0.01}, **kw)
    assert res.status == "stopped"
    assert res.reason.startswith("hold from 6 s: 42 of its at most 4002 samples")
    assert res.steps_done < 10000 and part["steps"] == [] and "run" not in part
    assert len(part["hold"]) == 1 and part["hold"][0]["at_limit_share"] >= 0.01
    assert 6.0 < part["hold"][0]["to"] < 10.0
    py_res, _, python_loop, _ = run_scenario(scen, limits={"hold_at_limit": 0.01},
                                             loop="python", **kw)
    assert same(python_loop, part)
    # the steps counted are those up to the deciding row, whatever the chunks' lengths
    # (the kernel sizes them by wall time: one chunk may reach the end of the run)
    monkeypatch.setattr(kernel, "CHUNK_S", 1e3)
    big, _, _, _ = run_scenario(scen, limits={"hold_at_limit": 0.01}, **kw)
    assert big.steps_done == py_res.steps_done == res.steps_done
    assert res.steps_done == round(part["hold"][0]["to"] / scen.step) + 1


@pytest.mark.slow
def test_pruning_keeps_the_feasible_trials_and_their_metrics(tmp_path, fmu_paths):
    """The same gain sets evaluated in full and pruned (stages, runs stopped
    at a broken limit): the same feasible ones with the same metrics to the
    last bit, every pruned one infeasible in full too, and fewer runs made."""
    from distributed import Client

    from cosim.studies.study import local_cluster
    scen_path = tmp_path / "short.toml"
    scen_path.write_text(SHORT)
    scen = scenario_mod.load(scen_path)
    variants = draw_variants(["ftac"], scen, 2, 3, flavour="native")[0]
    _, _, preset, start = space.controller_space("ftac")
    batch = [dict(start), dict(start, k2=2000.0, k3=2000.0), dict(start, k1=900.0),
             dict(start, beta=0.6, k3=1500.0)]
    cons = objective.constraints()
    with local_cluster(2) as cluster, Client(cluster) as client:
        def evaluate(out, constraints):
            return objective.CosimObjective("ftac", scen, variants, tmp_path / out, client,
                                            flavour="native",
                                            constraints=constraints).evaluate_many(batch)
        full, pruned = evaluate("full", None), evaluate("pruned", cons)
    made = {d: sum(1 for _ in (tmp_path / d / "evals").rglob("runs/*.json")) for d in
            ("full", "pruned")}
    feasible = [all(c.violation(m) <= 0 for c in cons) for m in full]
    assert any(feasible) and not all(feasible)
    for ok, f, p in zip(feasible, full, pruned, strict=True):
        if ok:
            assert p["pruned"] == 0.0
            assert same({k: v for k, v in p.items() if not k.startswith("run_wall")},
                        {k: v for k, v in f.items() if not k.startswith("run_wall")})
        else:
            assert p["pruned"] == 1.0 and p["settling_mean"] == math.inf
            assert objective.broken(p, cons)   # the broken constraint, measured
    assert made["pruned"] <= made["full"]
    rows = [pd.read_json(f) for f in (tmp_path / "pruned" / "evals").rglob("runs/*.json")]
    assert (pd.concat(rows)["status"] == "stopped").any()


def test_cli_seeds_record_and_resume(tmp_path, capsys, fmu_paths):
    """Two searches of three trials: the record names both, each stopped at
    its budget; the rerun continues nothing; search 1 lives in search-1."""
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    out = tmp_path / "t"
    cmd = ["tune", "ftac", str(scen), "--budget", "3", "--samples", "1", "--seeds", "2",
           "--workers", "1", "--fmus", "native", "--seed", "3", "--out", str(out), "--quiet"]
    assert main(cmd) == 0
    rec = tomllib.loads((out / "ftac-tuned-short.toml").read_text())["tuning"]
    assert rec["seeds"] == 2 and rec["seed_trials"] == [3, 3] and rec["stopped"] == "budget"
    assert rec["seed_stopped"] == ["budget", "budget"] and rec["pruned"] is True
    trials = pd.read_parquet(out / "trials.parquet")
    assert sorted(trials["search"].unique()) == [0, 1] and len(trials) == 6
    assert rec["seed_feasible"] == [int(trials[trials["search"] == k]["feasible"].sum())
                                    for k in (0, 1)]
    assert (out / "search-1" / "tune.json").exists()
    # only search 0 starts from the preset (search 1 repeats nothing of it: searches.py)
    search1 = trials[trials["search"] == 1]
    assert not (search1["k1"] == trials.loc[0, "k1"]).any()
    assert "--seeds 2 --patience 50" in (out / "ftac-tuned-short.toml").read_text()
    journal = (out / "search-1" / "optuna.journal").read_bytes()
    assert main(cmd) == 0 and (out / "search-1" / "optuna.journal").read_bytes() == journal
    # a folder of an unpruned search continues only unpruned
    assert main(cmd + ["--no-prune"]) == 2
    assert "different settings" in capsys.readouterr().err
