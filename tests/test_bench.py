"""The benchmark harness in its CI mode: short, no thresholds, complete JSON."""

import json

import pytest

from cosim import cli
from cosim.analysis import bench

NATIVE_KEYS = ("rtf_master_native", "rtf_lean_native", "rtf_libcosim_native", "rtf_c_native",
               "rtf_master_python_native", "rtf_run_native", "rtf_run_parquet_native")


def _short(capsys, *extra):
    assert cli.main(["bench", "--short", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_short_json(capsys):
    r = _short(capsys)
    for key in ("rtf_master", "rtf_libcosim", "rtf_bare", "us_per_step_master") + NATIVE_KEYS:
        assert r[key] > 0
    assert r["steps"] == round(bench.SHORT_STOP / r["step_s"])
    # the parts of (a), (d0) and (d) add up to their totals
    for key, total_name in (("breakdown_us_per_step", "total (CPU, median of (a))"),
                            ("breakdown_native_us_per_step", "total (CPU, median of (d0))"),
                            ("breakdown_kernel_us_per_step", "total (CPU, median of (d))")):
        parts = r[key]
        total = parts.pop(total_name)
        assert sum(parts.values()) == pytest.approx(total)
    # the native keys are CPU-time based
    assert r["rtf_master_native"] == r["cpu_rtf_master_native"] == \
        r["contenders"]["master_native"]["cpu_rtf"]
    # libcosim ran the same FMUs: at rest before the first shift, both hold x0 exactly
    assert r["libcosim_final_x_minus_master"] == 0.0
    # every repetition checked (d), (e) and (g) against (a), bit for bit
    assert r["targets"]["master native == lean == C loop (bit-identical)"]
    assert r["targets"]["kernel == Python loop (bit-identical)"]
    for key in ("ratio_master_native_over_c_cpu", "ratio_run_parquet_native_over_master_native",
                "ratio_csv_run_overhead_over_csv_write_cpu"):
        assert r[key] > 0
    assert r["targets"]["native traces == Python trace (bit-identical)"]


def test_one_flavour_only(capsys):
    r = _short(capsys, "--fmus", "native", "--no-libcosim")
    assert r["fmus"] == "native" and "rtf_master" not in r and "rtf_libcosim_native" not in r
    assert all(r[k] > 0 for k in NATIVE_KEYS if k != "rtf_libcosim_native")


@pytest.mark.slow
def test_studies_json_has_the_rates_and_their_ratios(capsys, native_fmu_paths):
    assert cli.main(["bench", "--studies", "--json", "--mc-samples", "2", "6",
                     "--tune-budgets", "1", "2"]) == 0
    r = json.loads(capsys.readouterr().out)
    # (marginal rates of so few runs may come out of any sign on a busy machine: no timing here)
    for key in ("mc_runs_per_s", "mc_runs_per_cpu_s", "tune_trials_per_s",
                "tune_trials_per_cpu_s"):
        assert isinstance(r[key], float), key
    assert r["mc_limit_runs_per_s"] > 0 and r["mc_limit_runs_per_cpu_s"] > 0
    assert r["ratio_mc_over_limit"] == pytest.approx(r["mc_runs_per_s"] / r["mc_limit_runs_per_s"])
    assert r["ratio_tune_runs_over_mc"] == pytest.approx(
        r["tune_runs_per_s"] / r["mc_runs_per_s"])
    assert r["mc_samples"] == [2, 6] and r["workers"] == 1


@pytest.mark.parametrize("argv", [["--mc-samples", "5", "5"], ["--tune-budgets", "3", "1"]])
def test_studies_sizes_are_checked(argv, capsys):
    assert cli.main(["bench", "--studies", *argv]) == 2
    assert "FEW < MANY" in capsys.readouterr().err
