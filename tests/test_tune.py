"""cosim tune: the engine on cheap synthetic objectives whose optimum is known
(found, constraints honoured, resume continues, seeds repeat), the declared
search spaces, the co-simulation metrics, and one short end-to-end run
through the CLI whose preset then runs with `cosim run --controller FILE`."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from cosim.analysis.runs import run_scenario
from cosim.cli import main
from cosim.commands import tune as tune_cmd
from cosim.commands.tune import default_seed
from cosim.errors import UsageError
from cosim.setup import scenario as scenario_mod
from cosim.setup.actuator import Actuator
from cosim.setup.registry import PLANTS, registry
from cosim.setup.scenario import tomllib
from cosim.studies.study import draw_variants, stored_rows
from cosim.studies.tuning import engine, nominal, objective, outputs, searches, space
from shiftact import adaptive, ftac, pid

SPACE = space.from_table({"a": (0.1, 100.0, "log"), "b": (-1.0, 1.0, "linear")})


def bowl(g):
    """Minimum 0 at a = 10, b = 0.3 (a on a log scale)."""
    return {"cost": (math.log10(g["a"]) - 1.0) ** 2 + (g["b"] - 0.3) ** 2, "b": g["b"]}


def tuner(path, constraints=(), seed=1, batch=3, **kw):
    return engine.Tuner(path, SPACE, "cost", constraints, seed=seed, batch=batch,
                        n_startup=4, **kw)


def unit_distance(gain, a, b):
    """|a - b| as a fraction of the gain's range, on its own scale."""
    f = math.log if gain.log else float
    return abs(f(a) - f(b)) / (f(gain.high) - f(gain.low))


def params(records):
    return [(r["a"], r["b"]) for r in records]


# ---------------------------------------------------------------- engine

def test_finds_the_known_optimum(tmp_path):
    best = engine.best(tuner(tmp_path).run(bowl, budget=60))
    assert unit_distance(SPACE.gains[0], best["a"], 10.0) < 0.05
    assert unit_distance(SPACE.gains[1], best["b"], 0.3) < 0.05


def test_a_violating_optimum_is_never_returned(tmp_path):
    """b <= 0 cuts off the unconstrained optimum (b = 0.3): the result sits at
    the boundary, and trials that scored better but violate are passed over."""
    recs = tuner(tmp_path, [engine.Constraint("b_nonpositive", "b", 0.0)]).run(bowl, budget=60)
    best = engine.best(recs)
    assert best["b"] <= 0.0 and best["feasible"]
    assert abs(best["b"]) < 0.1 and unit_distance(SPACE.gains[0], best["a"], 10.0) < 0.05
    assert any(r["objective"] < best["objective"] and not r["feasible"] for r in recs)
    # every trial with b > 0 is marked infeasible
    assert all(not r["feasible"] for r in recs if r["b"] > 0)


def test_strict_constraint_and_nan_metric():
    c = engine.Constraint("x", "m", 0.01, strict=True)
    assert c.violation({"m": 0.01}) > 0 and c.violation({"m": 0.0099}) < 0
    assert c.violation({"m": float("nan")}) == engine.BIG
    assert c.violation({}) == engine.BIG
    assert engine.Constraint("y", "m", 0.0).violation({"m": 0.0}) == 0.0


def test_best_ignores_infeasible_and_unfinished():
    recs = [{"trial": 0, "feasible": False, "objective": 0.1},
            {"trial": 1, "feasible": True, "objective": math.inf},
            {"trial": 2, "feasible": True, "objective": 0.3},
            {"trial": 3, "feasible": True, "objective": 0.3}]
    assert engine.best(recs)["trial"] == 2
    assert engine.best(recs[:2]) is None


def test_same_seed_same_trials_other_seed_other_trials(tmp_path):
    a = tuner(tmp_path / "a", seed=5).run(bowl, budget=9)
    b = tuner(tmp_path / "b", seed=5, batch=3).run(bowl, budget=9)
    c = tuner(tmp_path / "c", seed=6).run(bowl, budget=9)
    assert params(a) == params(b)
    assert params(a) != params(c)


def test_resume_continues_where_it_stopped(tmp_path):
    calls = []

    def counted(g):
        calls.append(g)
        return bowl(g)

    first = tuner(tmp_path / "r").run(counted, budget=6)
    assert len(calls) == 6
    again = tuner(tmp_path / "r").run(counted, budget=6)   # nothing left to do
    assert len(calls) == 6 and params(again) == params(first)
    more = tuner(tmp_path / "r").run(counted, budget=12)
    assert len(calls) == 12 and params(more)[:6] == params(first)
    # and it is the run that never stopped (TPE past its 4 random start trials)
    assert params(more) == params(tuner(tmp_path / "whole").run(bowl, budget=12))


def test_interrupted_batch_is_evaluated_again_with_its_gains(tmp_path):
    calls = []

    def dies_once(g):
        calls.append(g)
        if len(calls) == 8:   # second trial of the third batch
            raise KeyboardInterrupt
        return bowl(g)

    with pytest.raises(KeyboardInterrupt):
        tuner(tmp_path / "i").run(dies_once, budget=12)
    resumed = tuner(tmp_path / "i").run(dies_once, budget=12)
    assert params(resumed) == params(tuner(tmp_path / "whole").run(bowl, budget=12))
    assert len(calls) == 8 + 6   # the interrupted batch (3 trials) again, then one more


def test_start_gains_are_the_first_trial(tmp_path):
    recs = tuner(tmp_path, start={"a": 2.0, "b": -0.5}).run(bowl, budget=3)
    assert (recs[0]["a"], recs[0]["b"]) == (2.0, -0.5)
    with pytest.raises(UsageError):
        tuner(tmp_path / "x", start={"a": 1000.0, "b": 0.0})


def test_one_run_per_folder_at_a_time(tmp_path):
    first = tuner(tmp_path)
    with pytest.raises(engine.TuneStateError, match="in use"):
        tuner(tmp_path)
    del first
    tuner(tmp_path)   # the lock went with the first run


def test_other_settings_refused_unless_forced(tmp_path):
    tuner(tmp_path, seed=1).run(bowl, budget=3)
    with pytest.raises(engine.TuneStateError, match="different seed"):
        tuner(tmp_path, seed=2)
    with pytest.raises(engine.TuneStateError, match="different settings"):
        tuner(tmp_path, seed=1, settings={"samples": 2})
    fresh = tuner(tmp_path, seed=2, force=True)
    assert fresh.records() == []


# ---------------------------------------------------------------- spaces

@pytest.mark.parametrize("module", [ftac, adaptive, pid])
def test_declared_spaces_hold_the_shipped_gains(module):
    sp = space.from_table(module.TUNABLE, module.INTERFACE)
    assert sp.contains(module.INTERFACE.defaults())


def test_ftac_space_contains_the_conventional_law():
    sp = space.controller_space("ftac")[0]
    beta = next(g for g in sp.gains if g.name == "beta")
    assert beta.high == 1.0
    assert set(space.controller_space("adaptive")[0].names) == {"k1", "k2", "k3"}
    assert "beta" not in adaptive.INTERFACE.by_name


def test_space_checks_bounds():
    with pytest.raises(ValueError, match="log scale"):
        space.Gain("k", 0.0, 1.0, "log")
    with pytest.raises(ValueError, match="valid range"):
        space.from_table({"beta": (0.4, 1.0, "linear")}, ftac.INTERFACE)
    with pytest.raises(ValueError, match="no parameter"):
        space.from_table({"nope": (1.0, 2.0, "log")}, ftac.INTERFACE)


# ---------------------------------------------------------------- co-simulation metrics

def rows(settle, over, hold, steady, status=("ok",) * 4, unsettled=(0,) * 4):
    """Four runs of one gain set on two variants: samples 0..3 = (variant, load)."""
    return pd.DataFrame({"sample": range(4), "status": list(status),
                         "settling_time_max": settle, "overshoot_max": over,
                         "hold_at_limit_max": hold, "steady_error_max": steady,
                         "n_unsettled": list(unsettled), "wall_time": [1.0] * 4})


def test_aggregate_takes_the_right_runs():
    ideal = rows([0.1, 0.5, 0.2, 0.6], [1e-4, 9, 2e-4, 9], [0.0, 0.02, 0.0, 0.0],
                 [9, 1e-5, 9, 3e-5])
    delay = rows([0.3, 0.5, 0.4, 0.6], [3e-4, 9, 1e-4, 9], [0.0, 0.0, 0.0, 0.005],
                 [9, 2e-5, 9, 5e-5])
    m = objective.aggregate({"gauss-seidel": ideal, "jacobi": delay})
    assert m["settling_mean"] == pytest.approx(0.15)      # no-load, no-delay runs only
    assert m["settling_mean_delay"] == pytest.approx(0.35)
    assert m["overshoot_max"] == 3e-4                     # no-load runs, both algorithms
    assert m["steady_error_max"] == 5e-5                  # load runs, both algorithms
    assert m["hold_at_limit_max"] == 0.02                 # every run
    assert m["bad_runs"] == 0


def test_aggregate_counts_failed_and_unsettled_runs():
    ideal = rows([0.1, 0.5, math.nan, 0.6], [1e-4] * 4, [0.0] * 4, [1e-5] * 4,
                 status=("ok", "ok", "failed", "ok"))
    delay = rows([math.inf, 0.5, 0.4, 0.6], [1e-4] * 4, [0.0] * 4, [1e-5] * 4,
                 unsettled=(1, 0, 0, 0))
    m = objective.aggregate({"gauss-seidel": ideal, "jacobi": delay})
    assert m["bad_runs"] == 2 and m["settling_mean"] == math.inf
    assert engine.best([{"trial": 0, "objective": 0.1, "feasible": all(
        c.violation(m) <= 0 for c in objective.CONSTRAINTS)}]) is None


def test_every_controller_meets_the_same_plants(fmu_paths):
    scen = scenario_mod.load("bench")
    tables = [draw_variants([c], scen, 3, 11)[0] for c in ("ftac", "adaptive", "pid")]
    assert all(t.equals(tables[0]) for t in tables[1:])
    assert "plant.J_equ" in tables[0] and tables[0]["plant.J_equ"].nunique() == 3


def test_scenario_too_short_to_measure_is_refused():
    with pytest.raises(UsageError, match="longer --stop-time"):
        objective.check_scenario(scenario_mod.load("bench"), 5.8)


# ---------------------------------------------------------------- end to end

SHORT = """name = "short"
stop_time = 3.0
step = 0.001
[reference]
type = "square"
low = 0.0164
high = 0.0466
period = 3.0
first_edge = 0.2
[disturbance]
type = "none"
[parameters.plant]
x0 = 0.0164
"""


@pytest.mark.slow
def test_cli_tune_end_to_end(tmp_path, capsys, fmu_paths):
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    out = tmp_path / "tune"
    cmd = ["tune", "ftac", str(scen), "--budget", "3", "--samples", "1", "--workers", "1",
           "--seed", "3", "--seeds", "1", "--out", str(out)]
    assert main(cmd) == 0
    trials = pd.read_parquet(out / "trials.parquet")
    assert list(trials["trial"]) == [0, 1, 2] and (trials["state"] == "COMPLETE").all()
    assert (out / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "tune.json").exists() and (out / "optuna.journal").exists()
    # trial 0 is the preset's gains: the shipped FTAC meets every constraint here
    assert trials.loc[0, "k2"] == ftac.DEFAULT_GAINS["k2"] and trials.loc[0, "feasible"]

    preset = registry().read_preset(out / "ftac-tuned-short.toml")
    name, (fmu, params) = str(preset), preset.entry()
    best = trials[trials["feasible"]].sort_values(["objective", "trial"]).iloc[0]
    assert name == "ftac-tuned-short" and fmu == "FiniteTimeAdaptiveController"
    assert {g: params[g] for g in ftac.TUNABLE} == {g: best[g] for g in ftac.TUNABLE}
    record = tomllib.loads((out / "ftac-tuned-short.toml").read_text())["tuning"]
    assert (record["budget"], record["seed"], record["samples"]) == (3, 3, 1)
    # the best one holds on the nominal plant too (its runs kept for a rerun)
    assert record["nominal_rejected"] == 0 and any((out / "nominal" / "evals").iterdir())

    # the load run's steady error, measured here from a trace of our own
    variants = draw_variants(["ftac"], scenario_mod.load(scen), 1, 3)[0]
    values = variants.iloc[0].to_dict()
    data = dict(scenario_mod.load(scen).data, disturbance={"type": "step", "time": 0.0,
                                                           "force": objective.LOAD_FORCE})
    overrides = {"controller": dict(params)}
    for k, v in values.items():
        overrides.setdefault(k.split(".")[0], {})[k.split(".")[1]] = v
    _, frame, _, _ = run_scenario(scenario_mod.Scenario(data, scen), controller="ftac",
                                  overrides=overrides)
    t, e = frame["time"].to_numpy(), (frame["plant.x"] - frame["reference.x_ref"]).to_numpy()
    # segments [0.2, 1.7) and [1.7, 3]: the 0.5 s up to each one's last sample
    steady = max(abs(np.mean(e[(t > last - 0.5 - 1e-6) & (t < last + 1e-6)]))
                 for last in (1.699, 3.0))
    assert best["steady_error_max_ideal"] == pytest.approx(steady, rel=1e-9)
    assert 0 < steady < 0.1e-3

    # the preset runs by file
    capsys.readouterr()
    assert main(["run", str(scen), "--controller", str(out / "ftac-tuned-short.toml"), "--out",
                 str(tmp_path / "run"), "--quiet"]) == 0
    side = json.loads((tmp_path / "run" / "short.json").read_text())
    assert side["parameters"]["controller"]["k1"] == best["k1"]
    assert "ftac-tuned-short" not in registry().presets   # the registry is never changed

    # rerun: continues (nothing left), other settings: refused, exit 2
    journal = (out / "optuna.journal").read_bytes()
    assert main(cmd) == 0
    assert (out / "optuna.journal").read_bytes() == journal
    capsys.readouterr()
    assert main(cmd[:-2] + ["--samples", "2", "--out", str(out)]) == 2
    assert "different settings" in capsys.readouterr().err


def test_a_best_trial_the_nominal_plant_rejects_is_not_the_preset(tmp_path, capsys, fmu_paths,
                                                                   monkeypatch):
    """The nominal check's verdict (cosim.studies.tuning.nominal, tested
    there) decides the preset: the next trial when the best breaks a limit on
    the nominal plant, none at all when every candidate does."""
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    out = tmp_path / "tune"
    cmd = ["tune", "ftac", str(scen), "--budget", "3", "--samples", "1", "--workers", "1",
           "--seed", "3", "--seeds", "1", "--out", str(out), "--name", "n"]
    real_choose = nominal.choose

    def reject_the_best(per_search, names, evaluate_many, constraints, batch):
        ranked = searches.ranked(per_search)
        best = ranked[0][1]["trial"]
        def no_best(batch_gains):
            metrics = evaluate_many(batch_gains)
            for gains, m in zip(batch_gains, metrics, strict=True):
                if gains == {g: float(ranked[0][1][g]) for g in names}:
                    m["overshoot_max"] = 1.0
            return metrics
        chosen = real_choose(per_search, names, no_best, constraints, batch)
        assert chosen[2] == [(0, best, ["overshoot"])]
        return chosen

    monkeypatch.setattr(tune_cmd.nominal, "choose", reject_the_best)
    assert main(cmd) == 0
    text = (out / "n.toml").read_text()
    assert "# Nominal check: the better feasible trials break a limit" in text
    assert tomllib.loads(text)["tuning"]["nominal_rejected"] == 1
    monkeypatch.setattr(tune_cmd.nominal, "choose", lambda *a: (None, None, [(0, 1, ["x"])]))
    (out / "n.toml").unlink()
    capsys.readouterr()
    assert main(cmd) == 1 and not (out / "n.toml").exists()
    assert "on the nominal plant; no preset written" in capsys.readouterr().err


def test_ftac_tuning_contains_the_conventional_optimum(tmp_path, capsys, fmu_paths):
    """The FTAC with beta = 1 is the conventional law: seeded with the tuned
    conventional preset, its search runs that very law on the same variants
    (the same objective, to the last bit) and its best can only be as good or
    better. Budget 2: trial 0 is each law's own preset, trial 1 the seed. Both
    searches run on one cluster (--scheduler: the same trials as a local one,
    test_cli_tune_on_an_existing_scheduler_gives_the_local_trials)."""
    from distributed import Client

    from cosim.studies.study import local_cluster
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    common = ["--budget", "2", "--samples", "1", "--seed", "3", "--quiet"]
    with local_cluster(1) as cluster, Client(cluster):
        common += ["--scheduler", cluster.scheduler_address]
        assert main(["tune", "adaptive", str(scen), *common, "--seed-from", "adaptive-tuned",
                     "--out", str(tmp_path / "conv")]) == 0
        conv = pd.read_parquet(tmp_path / "conv" / "trials.parquet")
        conv_best = conv[conv["feasible"]].sort_values(["objective", "trial"]).iloc[0]
        preset = tmp_path / "conv" / "adaptive-tuned-short.toml"
        assert main(["tune", "ftac", str(scen), *common, "--seed-from", str(preset),
                     "--name", "ftac-seeded", "--out", str(tmp_path / "ftac")]) == 0
    fin = pd.read_parquet(tmp_path / "ftac" / "trials.parquet")
    seed = fin.loc[1]   # trial 0: the ftac preset's own gains, trial 1: the seed
    assert seed["beta"] == 1.0 and all(seed[k] == conv_best[k] for k in ("k1", "k2", "k3"))
    assert (seed["s1"], seed["s2"], seed["s3"]) == tuple(adaptive.INTERFACE.defaults()[k]
                                                         for k in ("s1", "s2", "s3"))
    assert seed["objective"] == conv_best["objective"] and seed["feasible"]
    for metric in ("settling_max_ideal", "settling_mean_delay", "overshoot_max",
                   "steady_error_max", "hold_at_limit_max"):
        assert seed[metric] == conv_best[metric]
    fin_best = fin[fin["feasible"]].sort_values(["objective", "trial"]).iloc[0]
    assert fin_best["objective"] <= conv_best["objective"]
    record = tomllib.loads((tmp_path / "ftac" / "ftac-seeded.toml").read_text())["tuning"]
    assert record["seed_from"] == "adaptive-tuned-short"


def test_the_default_seed_is_a_conventional_preset_made_for_the_plant_tuned():
    """An FTAC search off the bench starts from the conventional -tuned-real preset
    only on the plant that preset was made for: on another motor its gains are no
    optimum (the ironless set chatters on the catalogue plant, docs/tuning.md)."""
    reg = registry()
    seed = reg.conventional().base + "-tuned-real"
    made_for = reg.presets[seed].plant
    other = next(plant for plant in PLANTS if plant != made_for)
    real = {"sensing": "position", "loads": "real"}
    assert default_seed(reg.proposed().fmu, Actuator(**real, plant=made_for)) == seed
    assert default_seed(reg.proposed().fmu, Actuator(**real, plant=other)) is None
    assert default_seed(reg.proposed().fmu, Actuator()) == reg.conventional().base + "-tuned"
    assert default_seed(reg.conventional().fmu, Actuator(**real, plant=made_for)) is None


def test_seed_from_refuses_what_is_not_the_same_law(tmp_path, capsys):
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    assert main(["tune", "pid", str(scen), "--seed-from", "adaptive-tuned", "--out",
                 str(tmp_path / "x")]) == 2
    assert "cannot seed" in capsys.readouterr().err


def test_shift_quality_constraints_join_the_identity(tmp_path):
    cons = objective.constraints(engage_speed=0.1, peak_force=None, energy=90.0)
    assert [c.name for c in cons] == [c.name for c in objective.CONSTRAINTS] + [
        "engage_speed", "energy"]
    m = {"engage_speed_max": 0.12, "energy_max": 80.0}
    assert cons[-2].violation(m) == pytest.approx(0.2) and cons[-1].violation(m) < 0
    with pytest.raises(ValueError):
        objective.constraints(speed=1.0)
    ideal = rows([0.1, 0.5, 0.2, 0.6], [1e-4] * 4, [0.0] * 4, [1e-5] * 4)
    delay = rows([0.1, 0.5, 0.2, 0.6], [1e-4] * 4, [0.0] * 4, [1e-5] * 4)
    ideal["engage_speed_max"] = [0.1, 9.0, 0.2, 9.0]     # load runs (odd samples) do not count
    delay["engage_speed_max"] = [0.3, 9.0, 0.1, 9.0]
    for t in (ideal, delay):
        t["peak_force_max"], t["energy_max"] = 100.0, 50.0
    agg = objective.aggregate({"gauss-seidel": ideal, "jacobi": delay})
    assert agg["engage_speed_max"] == 0.3 and agg["engage_speed_max_ideal"] == 0.2
    assert agg["energy_max"] == 50.0 and agg["peak_force_max"] == 100.0


def test_steady_error_bound_is_settable_and_joins_the_identity():
    default = {c.name: c for c in objective.constraints()}
    assert default["steady_error"].bound == objective.STEADY_ERROR == 1e-4
    cons = objective.constraints(2e-4, energy=90.0)
    assert [c.name for c in cons] == [c.name for c in objective.CONSTRAINTS] + ["energy"]
    steady = {c.name: c for c in cons}["steady_error"]
    assert steady.describe() == {"name": "steady_error", "metric": "steady_error_max",
                                 "bound": 2e-4, "strict": False}
    assert steady.violation({"steady_error_max": 1.5e-4}) < 0
    assert default["steady_error"].violation({"steady_error_max": 1.5e-4}) > 0


def test_a_search_from_a_preset_writes_a_preset_on_the_base(tmp_path):
    from cosim.commands.tune import preset_values
    start = tmp_path / "start.toml"       # a preset with a parameter the search leaves alone
    start.write_text('name = "my-start"\ncontroller = "ftac"\n[parameters]\nk1 = 20.0\n'
                     'epsilon = 3.0\n')
    _, fmu, preset, _ = space.controller_space(registry().from_file(start))
    base, values = preset_values({"fmu": fmu, "preset": preset}, {"k1": 50.0, "beta": 0.95})
    assert base == "ftac" and values == {"k1": 50.0, "epsilon": 3.0, "beta": 0.95}
    written = outputs.write_preset(tmp_path / "found.toml", "found", base, values, {"seed": 0})
    read = registry().read_preset(written)
    assert read.fmu == fmu and read.parameters == values


def test_preset_files_are_checked(tmp_path):
    import argparse

    from cosim.commands._options import controller_arg
    clash = tmp_path / "clash.toml"
    clash.write_text('name = "ftac"\ncontroller = "ftac"\n[parameters]\nk1 = 5.0\n')
    with pytest.raises(argparse.ArgumentTypeError, match="already a preset"):
        controller_arg(str(clash))
    bad = tmp_path / "bad.toml"
    bad.write_text('controller = "nope"\n')
    with pytest.raises(argparse.ArgumentTypeError, match="'controller' must name"):
        controller_arg(str(bad))
    same = tmp_path / "paper.toml"   # the paper's set again under its own name: accepted
    same.write_text('name = "ftac-paper"\ncontroller = "ftac-paper"\n')
    assert controller_arg(str(same)) == "ftac-paper"


@pytest.mark.parametrize("argv, message", [
    (["tune", "nope", "bench"], "unknown controller"),
    (["tune", "ftac", "bench", "--budget", "0"], "--budget must be >= 1"),
    (["tune", "ftac", "bench", "--workers", "0"], "--workers must be >= 1"),
    (["tune", "ftac", "bench", "--samples", "0"], "--samples must be >= 1"),
    (["tune", "ftac", "bench", "--estimator", "levant"], "needs --sensing position"),
    (["tune", "ftac", "nope"], "unknown scenario"),
    (["tune", "ftac", "bench", "--seed", "-1"], "--seed must be >= 0"),
    (["tune", "ftac", "bench", "--name", "../x"], "--name '../x'"),
    (["tune", "ftac", "bench", "--max-steady-error", "0"], "--max-steady-error must be > 0"),
    (["tune", "ftac", "bench", "--seeds", "0"], "--seeds must be >= 1"),
    (["tune", "ftac", "bench", "--patience", "0"], "--patience must be >= 1"),
])
def test_cli_tune_bad_input(argv, message, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_cli_tune_takes_the_fmus_flag(tmp_path, capsys, fmu_paths):
    """One trial (the preset's gains) per flavour: the same metrics bit for bit,
    the flavour in tune.json, in the preset's record and in its reproduce line."""
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    trials = {}
    for flavour in ("python", "native"):
        out = tmp_path / flavour
        assert main(["tune", "ftac", str(scen), "--budget", "1", "--samples", "1", "--workers",
                     "1", "--fmus", flavour, "--out", str(out), "--quiet"]) == 0
        assert json.loads((out / "tune.json").read_text())["settings"]["fmus"] == flavour
        text = (out / "ftac-tuned-short.toml").read_text()
        assert tomllib.loads(text)["tuning"]["fmus"] == flavour
        assert f"--fmus {flavour}" in text.split("Reproduce: ")[1].splitlines()[0]
        trials[flavour] = pd.read_parquet(out / "trials.parquet").drop(
            columns=["datetime_start", "datetime_complete", "duration"], errors="ignore")
    metrics = [c for c in trials["python"] if c.startswith(("objective", "settling", "overshoot",
                                                             "steady", "hold"))]
    assert metrics and trials["native"][metrics].equals(trials["python"][metrics])


@pytest.mark.slow
def test_cli_tune_on_an_existing_scheduler_gives_the_local_trials(tmp_path, capsys, fmu_paths):
    """--scheduler: the runs go to a cluster this process did not start (its
    workers read no preset and no scenario file) and the trials are the ones
    a local run gives."""
    pytest.importorskip("distributed")
    from distributed import Client

    from cosim.studies.study import local_cluster
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    cmd = ["tune", "pid", str(scen), "--budget", "2", "--samples", "1", "--seed", "4",
           "--seeds", "1", "--fmus", "native", "--quiet"]
    with local_cluster(1) as cluster, Client(cluster):
        assert main(cmd + ["--scheduler", cluster.scheduler_address,
                           "--out", str(tmp_path / "remote")]) in (0, 1)
    assert main(cmd + ["--workers", "1", "--out", str(tmp_path / "local")]) in (0, 1)
    cols = ["trial", "Kp", "Ti", "Td", "objective", "settling_mean_delay", "overshoot_max",
            "steady_error_max"]
    remote, local = (pd.read_parquet(tmp_path / d / "trials.parquet")[cols]
                     for d in ("remote", "local"))
    assert len(remote) == 2 and remote.equals(local)


# ---------------------------------------------------------------- corners

CORNERS = """[parameters]
"plant.T_amb" = { low = -40.0, high = 125.0 }
"plant.V_bat" = { low = 22.0, high = 32.0 }
"plant.J_equ" = { spread = 0.2 }
[corners]
"plant.T_amb" = [-40.0, 125.0]
"plant.V_bat" = [22.0, 32.0]
"""


def _variant_args(path, samples=2, seed=5):
    from types import SimpleNamespace
    return SimpleNamespace(controller="pid", samples=samples, seed=seed, uncertainty=str(path),
                           system=None, fmus="native")


def test_corners_come_first_with_the_rest_nominal(tmp_path, fmu_paths):
    """Every combination of the [corners] values, the last varying fastest, the
    other drawn parameters at their nominal, then the random draws that cosim
    montecarlo draws too; each corner has a sensor-noise seed of its own."""
    from cosim.commands.tune import tuning_variants
    from cosim.setup.actuator import Actuator
    path = tmp_path / "u.toml"
    path.write_text(CORNERS)
    scen, act = scenario_mod.load("bench"), Actuator(sensing="position")
    variants, dists, _, corners = tuning_variants(_variant_args(path), scen, act)
    assert corners == {"plant.T_amb": [-40.0, 125.0], "plant.V_bat": [22.0, 32.0]}
    assert list(variants.index) == list(range(6)) and variants.index.name == "sample"
    head, tail = variants.iloc[:4], variants.iloc[4:]
    assert list(zip(head["plant.T_amb"], head["plant.V_bat"], strict=True)) == [
        (-40.0, 22.0), (-40.0, 32.0), (125.0, 22.0), (125.0, 32.0)]
    nominal = {d.name: d.nominal for d in dists}
    assert (head["plant.J_equ"] == nominal["plant.J_equ"]).all()
    drawn = draw_variants(["pid"], scen, 2, 5, str(path), actuator=act)[0]
    assert tail.reset_index(drop=True).equals(drawn.reset_index(drop=True))
    seeds = list(variants["plant.seed"])
    assert len(set(seeds)) == 6 and all(s == int(s) and 0 <= s < 2 ** 32 for s in seeds)
    again = tuning_variants(_variant_args(path), scen, act)[0]
    assert again.equals(variants)


@pytest.mark.parametrize("corners, message", [
    ('"plant.R_a" = [0.1]', r"not among the \[parameters\] drawn"),
    ('"plant.T_amb" = []', "non-empty list of numbers"),
    ('"plant.T_amb" = -40.0', "non-empty list of numbers"),
])
def test_corners_are_checked(tmp_path, corners, message):
    from cosim.studies import sampling
    path = tmp_path / "u.toml"
    path.write_text(CORNERS.split("[corners]")[0] + "[corners]\n" + corners + "\n")
    with pytest.raises(UsageError, match=message):
        sampling.load_corners(path)


@pytest.mark.slow
def test_corners_join_the_identity_and_the_record(tmp_path, capsys, fmu_paths):
    scen = tmp_path / "short.toml"
    scen.write_text(SHORT)
    # mild corners: what is checked is the identity and the record, and a preset is
    # written only when the trial meets the constraints (the shipped pid gains
    # overshoot 0.6 mm on this short scenario; the ftac's meet them)
    mild = '[parameters]\n"plant.T_amb" = { low = 20.0, high = 30.0 }\n'
    with_corners = tmp_path / "c.toml"
    with_corners.write_text(mild + '[corners]\n"plant.T_amb" = [20.0, 30.0]\n')
    out = tmp_path / "t"
    cmd = ["tune", "ftac", str(scen), "--budget", "1", "--batch", "1", "--samples", "1",
           "--seeds", "1", "--workers", "1", "--quiet", "--out", str(out)]   # one search
    assert main(cmd + ["--uncertainty", str(with_corners)]) == 0
    assert json.loads((out / "tune.json").read_text())["settings"]["corners"] == {
        "plant.T_amb": [20.0, 30.0]}
    record = tomllib.loads((out / "ftac-tuned-short.toml").read_text())["tuning"]
    assert (record["samples"], record["corners"]) == (1, 2)
    assert sum(len(list(stored_rows(runs))) for runs in (out / "evals").glob("*/runs")) \
        == 2 * 3 * 2   # 2 corners + 1 draw
    without = tmp_path / "n.toml"
    without.write_text(mild)
    capsys.readouterr()
    assert main(cmd + ["--uncertainty", str(without)]) == 2
    assert "different settings" in capsys.readouterr().err
