"""The shipped tuned presets (cosim/presets/): each is what `cosim tune` found
(its recorded metrics come back when its gains are evaluated again on the
same variants), all of one set were tuned with the same budget, seed and
variants, and each meets the tuning constraints in `cosim compare bench`."""

import csv
import shlex

import pandas as pd
import pytest

from cosim.cli import main
from cosim.setup.registry import PRESET_DIR, registry
from cosim.setup.scenario import tomllib
from cosim.studies.tuning import objective

# (preset names, base controllers) of each set tuned with one budget
SETS = {"ideal": ("ftac-tuned", "adaptive-tuned", "pid-tuned", "cascade-tuned"),
        "real": ("ftac-tuned-real", "adaptive-tuned-real", "pid-tuned-real", "cascade-tuned-real")}
# the effort a set shares: its settings (a search's trial count is its outcome: it stops
# after `patience` trials without improvement, at most `budget`)
EFFORT = ("scenario", "stop_time", "budget", "patience", "seeds", "seed", "samples", "corners",
          "batch", "sensing", "loads", "plant", "fmus")


def _sets():
    return [pytest.param(names, id=key) for key, names in SETS.items()]


def _names():
    return [pytest.param(n, id=n) for names in SETS.values() for n in names]


def record(name):
    return tomllib.loads((PRESET_DIR / f"{name}.toml").read_text())["tuning"]


def reproduce(name):
    """The preset's `cosim tune` command (its header's Reproduce line) as a list,
    without what names the controller and the files (controller, --name, --out)."""
    line = next(t for t in (PRESET_DIR / f"{name}.toml").read_text().splitlines()
                if t.startswith("# Reproduce: "))
    words = shlex.split(line[len("# Reproduce: "):])
    assert words[:2] == ["cosim", "tune"], line
    rest, out = words[3:], []
    while rest:
        word = rest.pop(0)
        if word in ("--name", "--out"):
            rest.pop(0)
        else:
            out.append(word)
    return out


@pytest.mark.parametrize("names", _sets())
def test_one_set_one_effort(names):
    efforts = {n: tuple(record(n).get(k) for k in EFFORT) for n in names}
    assert len(set(efforts.values())) == 1, efforts
    fmus = [registry().presets[n].fmu for n in names]
    assert len(set(fmus)) == len(names) and set(fmus) >= {
        "FiniteTimeAdaptiveController", "AdaptiveController", "PIDController"}


@pytest.mark.parametrize("names", _sets())
def test_one_set_one_command(names):
    """The same scenario, budget, seed, variants, corners and constraints for the
    three: their commands differ only in the controller and the file names."""
    commands = {n: reproduce(n) for n in names}
    assert len({tuple(c) for c in commands.values()}) == 1, commands


@pytest.mark.parametrize("names", _sets())
def test_the_ftac_is_no_worse_than_the_conventional_law_it_contains(names):
    """The FTAC with beta = 1 is the conventional law: its search, seeded with
    the conventional preset of the set, scores that preset on the shared
    objective as a trial, so the FTAC preset can only be as good or better."""
    ftac_name, conv_name = names[0], names[1]
    ftac_rec, conv_rec = record(ftac_name), record(conv_name)
    assert reproduce(ftac_name) == reproduce(conv_name)     # one objective for the two
    assert ftac_rec["seed_from"] == conv_name
    assert ftac_rec["settling_mean"] <= conv_rec["settling_mean"]


@pytest.mark.parametrize("name", _names())
def test_each_record_meets_the_constraints_of_its_command(name):
    """The recorded metrics (which the slow test below shows come back) are
    within every bound the preset's own command set: the defaults of cosim
    tune and its --max-* limits."""
    rec, args = record(name), reproduce(name)
    given = {args[i][len("--max-"):].replace("-", "_"): float(args[i + 1])
             for i in range(len(args) - 1) if args[i].startswith("--max-")}
    bounds = {c.metric: c for c in objective.constraints(given.pop("steady_error", None),
                                                         **given)}
    for metric, c in bounds.items():
        if metric != "bad_runs":   # (a metric missing from the record violates: BIG)
            assert c.violation(rec) <= 0, (name, metric, rec.get(metric), c.bound)


@pytest.mark.slow
@pytest.mark.parametrize("name", _names())
def test_the_recorded_trial_comes_back(name, tmp_path, fmu_paths):
    """Trial 0 of a tuning run that starts from the preset is the preset's gains
    on the same seeded variants (its own command: plant, loads, corners,
    constraints): its metrics must be the recorded ones."""
    rec = record(name)
    args = reproduce(name)
    for flag, value in (("--budget", "1"), ("--batch", "1")):
        args[args.index(flag) + 1] = value
    cmd = ["tune", name, *args, "--seed-from", "none", "--workers", "2", "--quiet", "--out",
           str(tmp_path / "t")]
    assert main(cmd) == 0
    trial = pd.read_parquet(tmp_path / "t" / "trials.parquet").iloc[0]
    keys = ["settling_mean", "settling_max_ideal", "settling_mean_delay", "overshoot_max",
            "hold_at_limit_max", "steady_error_max"]
    keys += [k for k in ("engage_speed_max", "peak_force_max", "energy_max") if k in rec]
    for key in keys:
        assert trial[key] == pytest.approx(rec[key], rel=1e-12, abs=1e-15), key


@pytest.mark.slow
def test_the_ideal_set_meets_its_constraints_in_compare_bench(tmp_path):
    """Nominal plant, ideal sensing, loads off, with and without one sample of
    delay: overshoot <= 0.5 mm, < 1 % of hold samples at the limit, every
    shift settled; issue 14's bar: mean settling <= 0.18 s."""
    out = tmp_path / "cmp"
    assert main(["compare", "bench", "--controllers", ",".join(SETS["ideal"]), "--fmus",
                 "native", "--samples", "0", "--out", str(out)]) == 0
    with open(out / "scorecard.csv") as fh:
        card = {row["controller"]: row for row in csv.DictReader(fh)}
    for name in SETS["ideal"]:
        row = {k.split(" [")[0]: float(v) for k, v in card[name].items() if k != "controller"}
        for tag in ("", "delay_"):
            assert row[f"{tag}settling_mean"] <= 0.18, (name, tag)
            assert row[f"{tag}overshoot_max"] <= 0.5, (name, tag)      # mm
            assert row[f"{tag}hold_at_limit_share"] < 1.0, (name, tag)  # %
        assert row["load_offset"] <= 0.1, name                         # mm, under 100 N
