"""The Dask executor against a real local cluster (scheduler and worker processes on loopback)."""

from __future__ import annotations

import pytest
from service_fixtures import (  # noqa: F401
    STEADY,
    UNSTEADY,
    dask_cluster,
    http,
    start_service,
    wait_for,
    wait_job,
    wait_sweep,
)


@pytest.fixture
def dask_service(start_service, dask_cluster):  # noqa: F811
    svc = start_service(workers=0, args=["--executor", "dask", "--scheduler", dask_cluster])
    with http(svc) as api:
        yield svc, api


def test_sweep_on_dask_cluster(dask_service, dask_cluster):  # noqa: F811
    svc, api = dask_service
    health = api.get("/healthz").json()["executor"]
    assert health["executor"] == "dask" and health["scheduler"] == dask_cluster
    assert [w["nthreads"] for w in health["workers"]] == [1]
    created = api.post("/sweeps", json={"scene": "turek_hron", "base": STEADY,
                                        "vary": {"case": ["CSM1", "CSM2"]}}).json()
    sweep = wait_sweep(api, created["id"])
    assert sweep["state"] == "succeeded", sweep["errors"]
    rows = api.get(f"/sweeps/{created['id']}/table").json()["rows"]
    from models import get_scene

    scene = get_scene("turek_hron")
    for row in rows:
        expected = scene.run(scene.make_config({**STEADY, "case": row["case"]})).quantities
        assert row["uy_A"] == pytest.approx(expected["uy_A"], rel=1e-9)
        assert row["job_id"] + ".h5" in {p.name for p in (svc.data_dir / "results").iterdir()}
        job = api.get(f"/jobs/{row['job_id']}").json()
        assert job["worker"].startswith("dask-") and job["attempts"] == 1


def test_cancel_and_progress_on_dask_cluster(dask_service):
    _svc, api = dask_service
    job_id = api.post("/jobs", json={"scene": "turek_hron", "params": UNSTEADY}).json()["id"]
    job = wait_for(lambda: (j := api.get(f"/jobs/{job_id}").json())["progress"]["sim_time"]
                   and j, 60, what="progress events from the Dask worker")
    assert job["state"] == "running" and job["progress"]["end_time"] == UNSTEADY["end_time"]
    api.post(f"/jobs/{job_id}/cancel")
    job = wait_job(api, job_id, timeout=20)
    assert job["state"] == "cancelled" and job["progress"]["sim_time"] < UNSTEADY["end_time"]
    # the cluster's only thread is free again
    nxt = api.post("/jobs", json={"scene": "turek_hron", "params": STEADY}).json()["id"]
    assert wait_job(api, nxt)["state"] == "succeeded"
