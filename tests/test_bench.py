"""The benchmark harness in its CI mode: short, no thresholds, complete JSON."""

import json

import pytest

from cosim import cli
from cosim.analysis import bench


def test_short_json(capsys):
    assert cli.main(["bench", "--short", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("rtf_master", "rtf_libcosim", "rtf_bare", "us_per_step_master"):
        assert r[key] > 0
    assert r["steps"] == round(bench.SHORT_STOP / r["step_s"])
    # the parts of (a) add up to its total
    parts = r["breakdown_us_per_step"]
    total = parts.pop("total (CPU, median of (a))")
    assert sum(parts.values()) == pytest.approx(total)
    # libcosim ran the same FMUs: at rest before the first shift, both hold x0 exactly
    assert r["libcosim_final_x_minus_master"] == 0.0
