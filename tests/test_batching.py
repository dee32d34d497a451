"""Batched studies (cosim.studies.batching): several runs a Dask task, one
store file a batch. The rows do not depend on the batching or the workers
(a one-worker run of one run a task equals a two-worker batched run bit for
bit), a rerun resumes per run from batch files and from the per-run files of
studies made before batches, and a worker killed mid-batch loses nothing."""

import json

import pandas as pd
import pytest

from cosim.studies import batching
from cosim.studies.study import ResultStore, execute, execute_many, local_cluster
from test_study import comparable, mc_study, worker_killer

pytest.importorskip("distributed")


def native_study(n, seed=5):
    study = mc_study(n, seed=seed, controllers=["ftac", "ftac-paper"])
    return type(study)("montecarlo", study.scenario, study.controllers, study.samples,
                       study.design, skipped=study.skipped, flavour="native")


@pytest.fixture(scope="module")
def two_workers():
    from distributed import Client
    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


def test_guided_sizes_cover_every_run_and_shrink_to_one():
    for n, workers, cap in ((1000, 1, 32), (64, 2, 9), (7, 3, 50), (1, 1, 1)):
        sizes = batching.sizes(n, workers, cap)
        assert sum(sizes) == n and max(sizes) <= cap and sizes[-1] == 1
        assert sizes == sorted(sizes, reverse=True)
    assert batching.sizes(6, 2, 40) == [1] * 6          # small study: a run a task
    # runs of a study submitted behind these keep these batches large
    assert batching.sizes(64, 2, 9)[:3] == [8, 7, 7]
    assert batching.sizes(64, 2, 9, after=64) == [9] * 7 + [1]
    assert batching.batch_size(batching.run_seconds(6000, "native")) > 10
    assert batching.batch_size(batching.run_seconds(6000, "python")) == 1


def test_a_payload_gives_back_the_jobs(fmu_paths):
    jobs = list(mc_study(3).jobs())
    packed = batching.pack(jobs, [4, 2])
    assert [len(part) for part, _ in packed] == [4, 2]
    assert [j for _, payload in packed for j in batching.unpack(payload)] == jobs


@pytest.mark.slow
def test_batched_two_workers_equal_one_worker_one_run_a_task(two_workers, tmp_path,
                                                            native_fmu_paths):
    from distributed import Client
    with local_cluster(1) as cluster, Client(cluster) as one:
        single = execute(native_study(7), tmp_path / "one", client=one, progress=False, batch=1)
    batched = execute(native_study(7), tmp_path / "two", client=two_workers, progress=False,
                      batch=3)
    pd.testing.assert_frame_equal(comparable(single), comparable(batched))
    assert len(batched) == 14 and (batched["status"] == "ok").all()
    files = sorted((tmp_path / "two" / "runs").glob("*.json"))
    rows = [r for f in files for r in json.loads(f.read_text())]
    assert len(files) < 14 and len(rows) == 14          # batches, not a file a run
    assert len(list((tmp_path / "one" / "runs").glob("*.json"))) == 14


def test_the_store_resumes_per_run_from_batch_and_older_files(tmp_path, fmu_paths):
    study = mc_study(3)
    store = ResultStore(tmp_path, study.identity())
    store.open()
    row = {"sample": 1, "controller": "ftac", "status": "ok", "error": None,
           "wall_time": 0.1}
    (tmp_path / "runs" / "000001-ftac.json").write_text(json.dumps(row))     # before batches
    store.add([dict(row, sample=0), dict(row, sample=2, controller="ftac-paper")])
    again = ResultStore(tmp_path, study.identity())
    done = {(s, c) for s in range(3) for c in study.controllers if again.done(s, c)}
    assert done == {(0, "ftac"), (1, "ftac"), (2, "ftac-paper")}
    assert list(again.table(study)["sample"]) == [0, 1, 2]
    assert not ResultStore(tmp_path, study.identity(), force=True).done(0, "ftac")


@pytest.mark.slow
def test_two_studies_at_once_equal_each_alone(two_workers, tmp_path, native_fmu_paths):
    a, b = native_study(4, seed=1), native_study(3, seed=2)
    together = execute_many([(a, tmp_path / "a"), (b, tmp_path / "b")], client=two_workers,
                            progress=False)
    for study, table, name in ((a, together[0], "a1"), (b, together[1], "b1")):
        alone = execute(study, tmp_path / name, client=two_workers, progress=False, batch=1)
        pd.testing.assert_frame_equal(comparable(table), comparable(alone))


@pytest.mark.slow
def test_a_worker_killed_mid_batch_loses_no_run(two_workers, tmp_path, native_fmu_paths):
    kill_a_busy_worker, killed = worker_killer(two_workers)

    # ten batches of 4 on two workers: when the first comes back, the others are still
    # assigned to the workers (with 3 batches of milliseconds each, all could be done)
    table = execute(native_study(40), tmp_path / "k", client=two_workers, progress=False,
                    batch=4, on_row=kill_a_busy_worker)
    assert killed, "no worker was busy to be killed"
    two_workers.wait_for_workers(2, timeout=60)
    clean = execute(native_study(40), tmp_path / "c", client=two_workers, progress=False)
    pd.testing.assert_frame_equal(comparable(table), comparable(clean))
    assert (table["status"] == "ok").all()


def test_the_collection_loop_ticks_the_meter_while_no_run_is_done(two_workers, tmp_path,
                                                                  monkeypatch, capsys,
                                                                  fmu_paths):
    """A log gets its plain line while the runs are still going: the loop that
    waits for the batches ticks the meter (here on a clock that moves 6 s a
    look), not only when a batch comes back."""
    from cosim.engine import progress
    from cosim.studies import study as study_mod
    events, now = [], [0.0]

    def clock():
        now[0] += 6.0
        return now[0]

    class Recording(progress.Meter):
        def tick(self):
            events.append(("tick", self.done))
            super().tick()

    monkeypatch.setattr(study_mod, "Meter",
                        lambda *a, **kw: Recording(*a, **dict(kw, clock=clock, tty=False)))
    execute(mc_study(1, controllers=["ftac"]), tmp_path, client=two_workers)
    assert events[0] == ("tick", 0)               # waiting, before the run came back
    assert "montecarlo: 0/1 runs" in capsys.readouterr().err


def test_a_callers_meter_counts_the_runs_and_stays_open(two_workers, tmp_path, fmu_paths):
    """``cosim tune`` counts every trial's runs into one meter, across its studies."""
    import io

    from cosim.engine import progress
    log = io.StringIO()
    meter = progress.Meter("tune", 4, stream=log, tty=False)
    for name in ("a", "b"):
        execute(mc_study(1), tmp_path / name, client=two_workers, progress=False, meter=meter)
    assert meter.done == 4 and meter.enabled     # 2 x (1 sample x 2 controllers), not closed
    meter.close()
