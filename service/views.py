"""From database rows to API answers: job and sweep views, sweep state and the sweep table."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

from .store import CANCELLED, FAILED, QUEUED, RUNNING, STATES, SUCCEEDED, TERMINAL


def job_progress(job: dict[str, Any]) -> dict[str, Any]:
    """Simulated time, end time and their ratio (``None`` before the first report)."""
    t, t_end = job.get("sim_time"), job.get("end_time")
    if job["state"] == SUCCEEDED:
        t = t_end if t_end is not None else t
    fraction = None
    if t is not None and t_end:
        fraction = min(1.0, max(0.0, t / t_end))
    elif job["state"] == SUCCEEDED:
        fraction = 1.0
    return {"sim_time": t, "end_time": t_end, "fraction": fraction}


def job_view(job: dict[str, Any]) -> dict[str, Any]:
    """The ``GET /jobs/{id}`` answer of a job row."""
    keys = ("id", "sweep_id", "scene", "params", "varied", "state", "attempts", "worker",
            "created_at", "started_at", "finished_at", "quantities", "error", "wall_time_s",
            "ndof", "cancel_requested")
    out = {k: job[k] for k in keys}
    out["progress"] = job_progress(job)
    out["result"] = f"/jobs/{job['id']}/result" if job["has_result"] else None
    return out


def counts_of(states: Sequence[str] | dict[str, int]) -> dict[str, int]:
    """Number of jobs per state, from a list of states or a partial count."""
    counts = dict.fromkeys(STATES, 0)
    if isinstance(states, dict):
        counts.update(states)
    else:
        for s in states:
            counts[s] += 1
    return counts


def sweep_state(counts: dict[str, int]) -> str:
    """The state of a sweep from its job counts.

    Queued while no job started, running while any job is unfinished, then
    succeeded if all jobs succeeded, failed if any failed, else cancelled.
    """
    total = sum(counts.values())
    if counts[QUEUED] == total:
        return QUEUED
    if counts[QUEUED] or counts[RUNNING]:
        return RUNNING
    if counts[SUCCEEDED] == total:
        return SUCCEEDED
    return FAILED if counts[FAILED] else CANCELLED


def sweep_summary(sweep: dict[str, Any], counts: dict[str, int]) -> dict[str, Any]:
    """One entry of ``GET /sweeps``."""
    counts = counts_of(counts)
    return {"id": sweep["id"], "scene": sweep["scene"], "state": sweep_state(counts),
            "created_at": sweep["created_at"], "done": sum(counts[s] for s in TERMINAL),
            "total": sum(counts.values()), "counts": counts}


def sweep_view(sweep: dict[str, Any], jobs: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``GET /sweeps/{id}`` answer."""
    summary = sweep_summary(sweep, counts_of([j["state"] for j in jobs]))
    running = [{"id": j["id"], **job_progress(j)} for j in jobs if j["state"] == RUNNING]
    errors = [{"id": j["id"], "varied": j["varied"], "error": j["error"]}
              for j in jobs if j["state"] == FAILED]
    return {"id": sweep["id"], "scene": sweep["scene"], "base": sweep["base"],
            "vary": sweep["vary"], "state": summary["state"], "created_at": sweep["created_at"],
            "cancel_requested": sweep["cancel_requested"],
            "progress": {"done": summary["done"], "total": summary["total"],
                         "counts": summary["counts"], "running": running},
            "errors": errors, "job_ids": [j["id"] for j in jobs]}


def table(sweep: dict[str, Any], jobs: list[dict[str, Any]]) -> tuple[list[str], list[dict]]:
    """Columns and rows of a sweep table: varied parameters, headline quantities, status, time.

    One row per job, in sweep order; quantities are empty (``None``) until the
    job has finished, so finished rows fill in while others still run.
    """
    varied = list(sweep["vary"])
    quantities: list[str] = []
    for job in jobs:
        quantities += [q for q in job["headline"] if q not in quantities]
    columns = [*varied, *quantities, "status", "wall_time_s", "job_id"]
    rows = []
    for job in jobs:
        row = {name: job["params"].get(name) for name in varied}
        values = job["quantities"] or {}
        row.update({q: values.get(q) for q in quantities})
        row.update(status=job["state"], wall_time_s=job["wall_time_s"], job_id=job["id"])
        rows.append(row)
    return columns, rows


def to_csv(columns: list[str], rows: list[dict[str, Any]]) -> str:
    """CSV text with a header line; ``None`` becomes an empty field."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()
