"""cosim run --format parquet: the same values as the CSV bit for bit, the
sidecar naming the file; the CSV keeps its bytes."""

import json

import numpy as np
import pyarrow.parquet as pq

from cosim import cli


def test_parquet_trace_holds_the_csv_values_bit_for_bit(tmp_path):
    for fmt in ("csv", "parquet"):
        assert cli.main(["run", "bench", "--fmus", "native", "--stop-time", "12.5", "--quiet",
                         "--format", fmt, "--out", str(tmp_path / fmt)]) == 0
    csv = tmp_path / "csv" / "bench.csv"
    header = csv.read_text().split("\n", 1)[0].split(",")
    values = np.array([[float(v) for v in line.split(",")]           # exact: float() of %.17g
                       for line in csv.read_text().splitlines()[1:]])
    table = pq.read_table(tmp_path / "parquet" / "bench.parquet")
    assert table.column_names == header
    assert all(str(f.type) == "double" for f in table.schema)
    binary = table.to_pandas().to_numpy()
    assert binary.shape == (12501, len(header))
    assert np.array_equal(binary.view(np.int64), values.view(np.int64))
    side = {f: json.loads((tmp_path / f / "bench.json").read_text()) for f in ("csv", "parquet")}
    assert side["parquet"]["trace"] == {"file": "bench.parquet", "format": "parquet"}
    assert side["csv"]["trace"] == {"file": "bench.csv", "format": "csv"}
    assert side["csv"]["summary"] == side["parquet"]["summary"]
    assert not (tmp_path / "parquet" / "bench.csv").exists()
    assert sorted(p.name for p in (tmp_path / "parquet").iterdir()) == ["bench.json",
                                                                          "bench.parquet"]


def test_a_parquet_run_has_its_own_default_folder(tmp_path, monkeypatch):
    """Its JSON names another trace file: it must not land next to a CSV run's files."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "bench", "--fmus", "native", "--stop-time", "0.5", "--quiet",
                     "--format", "parquet"]) == 0
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == \
        ["bench-ftac-stop=0.5-parquet"]   # native is the default: no -native
