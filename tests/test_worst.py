"""The scorecard's worst case (cosim.studies.worst): which variants each
controller is judged on, each worst_* column against separate `cosim run`s of
those variants, and the verdict lines that say whether a nominal best holds on
the worst variant."""

import json
import math

import pytest

from cosim import cli
from cosim.setup import scenario
from cosim.setup.actuator import Actuator
from cosim.setup.registry import registry
from cosim.studies import scorecard, worst
from cosim.studies.tuning import variants

# the -real set's actuator: the plant it was tuned on (its presets' `plant`)
REAL = Actuator(sensing="position", loads="real",
                plant=registry().presets["ftac-tuned-real"].plant)


def test_a_tuned_preset_is_judged_on_its_own_tuning_variants():
    own = variants.settings("ftac-tuned-real", REAL)
    assert own == {"uncertainty": str(variants.ROOT / "cosim/uncertainty/real.toml"),
                   "samples": 4, "seed": 0}
    # tuned on another actuator: its variants there are other plants
    assert variants.settings("ftac-tuned-real", Actuator()) is None
    assert variants.settings("ftac-tuned", Actuator()) == {"uncertainty": None, "samples": 4,
                                                           "seed": 0}
    assert variants.settings("ftac", REAL) is None          # no tuning run wrote it


def test_untuned_presets_share_the_first_tuned_ones_variants():
    groups = worst.groups(["ftac", "ftac-tuned-real", "pid-tuned-real", "pid-tuned"], REAL)
    assert groups == [(variants.settings("ftac-tuned-real", REAL),
                       ["ftac", "ftac-tuned-real", "pid-tuned-real", "pid-tuned"])]
    assert worst.groups(["ftac", "pid"], REAL) == [(worst.DEFAULT, ["ftac", "pid"])]


def test_the_verdict_says_whether_a_nominal_best_holds_on_the_worst_variant():
    rows = [("a", {"settling_mean": 0.130, "worst_settling": 0.200, "peak_force_max": 900.0,
                   "worst_peak_force": 2000.0}),
            ("b", {"settling_mean": 0.150, "worst_settling": 0.160, "peak_force_max": 1000.0,
                   "worst_peak_force": 1500.0})]
    md = scorecard.best_markdown(rows)
    assert "- `settling_mean` (lower is better): a (0.13 s); not on the worst variant: best " \
        "on `worst_settling` is b\n" in md
    assert "- `peak_force_max` (lower is better): a (900 N); not on the worst variant: best " \
        "on `worst_peak_force` is b\n" in md
    rows[0][1]["worst_settling"] = 0.155
    md = scorecard.best_markdown(rows)
    assert "- `settling_mean` (lower is better): a (0.13 s); holds on the worst variant " \
        "(`worst_settling`)\n" in md
    # the gentlest on the worst variant is read beside its worst-variant settling time
    assert "- `worst_peak_force` (lower is better): b (1500 N); settles 0.005 s slower " in md
    rows[1][1]["worst_settling"] = math.inf
    assert "`worst_peak_force` (lower is better): b (1500 N); does not settle every shift " \
        "on every variant" in scorecard.best_markdown(rows)


@pytest.mark.slow
def test_each_worst_column_is_the_max_over_separately_run_variants(tmp_path, fmu_paths):
    """The real set's tuning variants (4 corners, 4 draws), one shift each:
    each worst_* equals the largest per-shift value over `cosim run`s of the
    variants, each with the variant's values as --set."""
    bench, stop, name = scenario.load("bench"), 6.0, "ftac-tuned-real"
    got = worst.worst_case(bench, [name], tmp_path / "worst", stop_time=stop, flavour="native",
                           actuator=REAL, workers=1, progress=False)[name]
    table = variants.draw([name], bench, 4, 0, variants.settings(name, REAL)["uncertainty"],
                          flavour="native", actuator=REAL)[0]
    assert len(table) == 8 and list(table["plant.T_amb"][:4]) == [-40.0, -40.0, 125.0, 125.0]
    steps = []
    for i, values in enumerate(table.to_dict("records")):
        out = tmp_path / f"v{i}"
        sets = sum((["--set", f"{k}={v!r}"] for k, v in values.items()), [])
        assert cli.main(["run", "bench", "--controller", name, "--plant", REAL.plant,
                         "--loads", "real", "--sensing", "position", "--fmus", "native",
                         "--stop-time", str(stop), "--quiet", "--out", str(out), *sets]) == 0
        run = json.loads((out / "bench.json").read_text())
        assert run["status"] == "ok"
        steps += run["summary"]["steps"]
    assert len(steps) == 8
    settle = [math.inf if math.isnan(s["settling_time"]) else s["settling_time"] for s in steps]
    assert got["worst_settling"] == max(settle)
    for column, key in (("worst_peak_force", "peak_force"), ("worst_energy", "energy"),
                        ("worst_engage_speed", "engage_speed"), ("worst_temp_rise",
                                                                 "temp_rise")):
        assert got[column] == max(s[key] for s in steps), column
    assert got["worst_energy"] > 0.0 and got["worst_peak_force"] > 1000.0
    # (the catalogue motor has no thermal set, docs/model.md 6: no heating to compare)
    assert (got["worst_temp_rise"] > 0.0) == (REAL.plant != "catalogue")
