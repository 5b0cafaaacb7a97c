"""The SQLite queue: atomic claims across processes, leases, requeue limits, cancels."""

from __future__ import annotations

import multiprocessing
import subprocess
import time
from pathlib import Path

import pytest

from service.config import Settings
from service.executors.local import LocalExecutor
from service.planning import RequestError, plan_sweep
from service.store import JobSpec, Lease, Store


def spec(i: int = 0) -> JobSpec:
    return JobSpec(scene="turek_hron", params={"case": "CSM1", "order": 2, "level": i},
                   varied={"level": i}, headline=["ux_A", "uy_A"])


@pytest.fixture
def store(tmp_path: Path) -> Store:
    return Store(tmp_path / "service.sqlite3")


def _claim_all(path: str, worker: str, out) -> None:
    store = Store(path)
    while (job := store.claim(worker)) is not None:
        out.put(job["id"])
    out.put(None)


def test_wal_and_concurrent_claims_from_processes(store):
    assert store.journal_mode() == "wal"
    _sweep, ids = store.create_sweep("turek_hron", {}, {"level": [0]}, [spec(i) for i in range(60)])
    ctx = multiprocessing.get_context("spawn")
    out = ctx.Queue()
    procs = [ctx.Process(target=_claim_all, args=(str(store.path), f"w{i}", out))
             for i in range(4)]
    for p in procs:
        p.start()
    claimed, finished = [], 0
    while finished < len(procs):
        item = out.get(timeout=60)
        if item is None:
            finished += 1
        else:
            claimed.append(item)
    for p in procs:
        p.join()
    assert sorted(claimed) == sorted(ids)  # every job once, none twice
    assert store.state_counts()["running"] == 60


def test_lease_guards_progress_and_finish(store, tmp_path):
    job_id = store.create_job(spec())
    job = store.claim("a")
    assert job["id"] == job_id and job["attempts"] == 1 and store.claim("b") is None
    lease = Lease(job_id, "a", 1)
    assert store.progress(lease, 0.5, 2.0) is False
    assert store.job(job_id)["sim_time"] == 0.5
    # the worker is declared lost: its job goes back to the queue, attempt counted
    assert store.requeue(3, "lost", workers=["a"]) == [job_id]
    again = store.claim("b")
    assert again["attempts"] == 2 and again["sim_time"] is None
    # the old worker's late reports are refused, and its file is discarded
    stale = tmp_path / "stale.h5"
    stale.write_bytes(b"old")
    assert store.progress(lease, 1.0, 2.0) is True
    assert store.finish(lease, {"state": "succeeded"}, stale, tmp_path / "final.h5") is False
    assert not stale.exists() and not (tmp_path / "final.h5").exists()
    fresh = tmp_path / "fresh.h5"
    fresh.write_bytes(b"new")
    outcome = {"state": "succeeded", "quantities": {"ux_A": 1.0}, "wall_time_s": 0.1, "ndof": 7}
    assert store.finish(Lease(job_id, "b", 2), outcome, fresh, tmp_path / "final.h5")
    done = store.job(job_id)
    assert done["state"] == "succeeded" and done["has_result"] and done["quantities"]["ux_A"] == 1
    assert (tmp_path / "final.h5").read_bytes() == b"new"


def test_requeue_gives_up_after_max_attempts(store):
    job_id = store.create_job(spec())
    for attempt in (1, 2):
        assert store.claim(f"w{attempt}")["attempts"] == attempt
        store.requeue(2, "service restarted")
    job = store.job(job_id)
    assert job["state"] == "failed" and job["error"]["reason"] == "worker_lost"
    assert store.claim("w3") is None


def test_requeue_honours_pending_cancel(store):
    job_id = store.create_job(spec())
    store.claim("a")
    store.cancel_job(job_id)
    store.requeue(3, "worker lost", workers=["a"])
    assert store.job(job_id)["state"] == "cancelled"


def test_release_does_not_count_the_attempt(store):
    job_id = store.create_job(spec())
    store.claim("a")
    assert store.release(Lease(job_id, "a", 1))
    assert store.job(job_id)["state"] == "queued" and store.job(job_id)["attempts"] == 0


def test_cancel_queued_and_running(store):
    sweep_id, ids = store.create_sweep("turek_hron", {}, {"level": [0, 1, 2]},
                                       [spec(i) for i in range(3)])
    running = store.claim("a")
    assert store.cancel_sweep(sweep_id)
    states = {j["id"]: j for j in store.sweep_jobs(sweep_id)}
    assert states[running["id"]]["state"] == "running"
    assert states[running["id"]]["cancel_requested"]
    assert [states[i]["state"] for i in ids if i != running["id"]] == ["cancelled"] * 2
    assert store.progress(Lease(running["id"], "a", 1), 0.1, 1.0) is True  # told to stop
    assert store.cancel_requested(ids) == [running["id"]]
    assert store.cancel_job("nope") is None


def test_supervisor_kills_a_worker_that_ignores_cancel(store, tmp_path):
    settings = Settings(data_dir=tmp_path, workers=1, cancel_grace_s=0.01)
    executor = LocalExecutor(settings, store)
    slot = executor.slots[0]
    slot.worker_id = "stuck"
    deaf = slot.proc = subprocess.Popen(["sleep", "60"])  # a worker deaf to cancel requests
    job_id = store.create_job(spec())
    store.claim("stuck")
    store.cancel_job(job_id)
    time.sleep(0.05)
    try:
        executor._stop_overdue_cancels()
        assert deaf.poll() is not None  # killed
        job = store.job(job_id)
        assert job["state"] == "cancelled" and "by force" in job["error"]["message"]
        assert slot.worker_id != "stuck" and slot.proc.poll() is None  # replaced
    finally:
        executor.stop()


def test_plan_sweep_is_the_cartesian_product():
    jobs = plan_sweep("turek_hron", {"case": "CSM1"}, {"order": [2, 3], "level": [0, 1, 2]}, 10)
    assert [(j.varied["order"], j.varied["level"]) for j in jobs] == [
        (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)]
    assert all(j.params["case"] == "CSM1" and j.headline == ["ux_A", "uy_A"] for j in jobs)
    with pytest.raises(RequestError) as err:
        plan_sweep("turek_hron", {}, {"order": [2, 3], "level": [0, 1, 2]}, 5)
    assert "6 jobs" in err.value.message
