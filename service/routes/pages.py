"""The results page: ``GET /`` and the sweep, job and submit pages, their static files,
and the routes the page needs (``GET /jobs/{id}/series``, ``GET /jobs/{id}/vtk.zip``,
``GET /overview``, ``GET /sweeps/{id}/reference``).

The pages are one HTML shell (``service/static/index.html``) that a small script
fills in from the JSON routes; the shell and the static files need no token (they
hold no data), the JSON routes do.  The plotting library is a vendored, versioned
uPlot file: nothing is loaded from another host, and the Content-Security-Policy
of the shell forbids it.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI, HTTPException
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.background import BackgroundTask

from workbench.errors import short_repr

from ..deps import SettingsDep, StoreDep
from ..schemas import error_responses
from ..store import TERMINAL
from ..views import counts_of, sweep_state
from .jobs import load_job

STATIC = Path(__file__).resolve().parents[1] / "static"
SWAGGER = "/static/vendor/swagger-ui-5.36.0"
#: The shell may load scripts, styles, images and data from the service only.
CSP = ("default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
       "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'")

pages = APIRouter(tags=["pages"], include_in_schema=False)
api = APIRouter(tags=["pages"], responses=error_responses(400, 401, 403, 404, 503))


def shell() -> FileResponse:
    """The page shell, which the script turns into the page its address names."""
    return FileResponse(STATIC / "index.html", media_type="text/html",
                        headers={"Content-Security-Policy": CSP, "Cache-Control": "no-cache",
                                 "X-Content-Type-Options": "nosniff"})


@pages.get("/")
def index() -> FileResponse:
    """The list of sweeps."""
    return shell()


@pages.get("/ui/new")
def new_sweep_page() -> FileResponse:
    """The form that submits a sweep."""
    return shell()


@pages.get("/ui/sweeps/{sweep_id}")
def sweep_page(sweep_id: str) -> FileResponse:
    """A sweep's progress, table and plots."""
    return shell()


@pages.get("/ui/jobs/{job_id}")
def job_page(job_id: str) -> FileResponse:
    """A job's parameters, state, error and time series."""
    return shell()


def _finite(values) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in values.tolist()]


@api.get("/jobs/{job_id}/series")
def get_series(job_id: str, store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    """The time series of the job's result (``series["time"]`` holds the times; NaN is null)
    the published reference values of its quantities and the address of the zip of its VTK
    files (``null`` if it wrote none); 404 while the job has no result."""
    job = load_job(store, job_id)
    results = settings.results_dir.resolve()
    path = (results / f"{job['id']}.h5").resolve()
    if not job["has_result"] or path.parent != results or not path.is_file():
        raise HTTPException(status_code=404, detail=f"job {short_repr(job_id)} has no "
                            f"result yet (state {job['state']}), so no series")
    from workbench.result import Result

    result = Result.from_hdf5(path)
    series = {name: _finite(values.reshape(-1)) for name, values in result.series.items()}
    vtk = f"/jobs/{job['id']}/vtk.zip" if vtk_files(settings, job) else None
    return {"job_id": job["id"], "status": result.status, "series": series,
            "reference": result.metadata.get("reference") or {}, "vtk": vtk}


def _reference(path: Path) -> dict[str, float]:
    """The published values a result was compared with (its metadata's ``reference``)."""
    import h5py

    with h5py.File(path, "r") as f:
        metadata = json.loads(f.attrs["metadata"])
    return metadata.get("reference") or {}


#: the files of a job's output directory that ParaView reads
VTK_SUFFIXES = (".pvd", ".vtu", ".pvtu", ".vtk", ".vtp")


def vtk_files(settings, job: dict) -> list[Path]:
    """The VTK files a job's scene wrote (``data/outputs/<job>/``), if any."""
    outputs = (settings.data_dir / "outputs").resolve()
    folder = (outputs / job["id"]).resolve()
    if folder.parent != outputs or not folder.is_dir():
        return []
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix in VTK_SUFFIXES)


@api.get("/jobs/{job_id}/vtk.zip", response_class=FileResponse,
         responses={200: {"content": {"application/zip": {}}}})
def get_vtk_zip(job_id: str, store: StoreDep, settings: SettingsDep) -> FileResponse:
    """A zip of the VTK files the job wrote (for ParaView: open its ``.pvd``); 404 if none."""
    job = load_job(store, job_id)
    files = vtk_files(settings, job)
    if not files:
        raise HTTPException(status_code=404, detail=f"job {short_repr(job_id)} wrote no VTK "
                            "files (run it with the scene's vtk parameter where it has one)")
    folder = files[0].parent if len(files) == 1 else Path(os.path.commonpath(files))
    handle, name = tempfile.mkstemp(suffix=".zip", dir=settings.data_dir)
    os.close(handle)
    with zipfile.ZipFile(name, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in files:
            archive.write(path, f"{job['id']}/{path.relative_to(folder).as_posix()}")
    return FileResponse(name, media_type="application/zip", filename=f"{job['id']}-vtk.zip",
                        background=BackgroundTask(os.unlink, name))


@api.get("/sweeps/{sweep_id}/reference")
def get_reference(sweep_id: str, store: StoreDep,
                  settings: SettingsDep) -> dict[str, dict[str, float]]:
    """Per finished job of the sweep, the published reference values of its quantities
    (the scene's validation reference, e.g. Turek-Hron's benchmark values); jobs without
    a result or a reference are left out."""
    if store.sweep(sweep_id) is None:
        raise HTTPException(status_code=404, detail=f"no sweep {short_repr(sweep_id)}")
    results = settings.results_dir.resolve()
    out = {}
    for job in store.sweep_jobs(sweep_id):
        path = results / f"{job['id']}.h5"
        if job["has_result"] and path.is_file():
            reference = _reference(path)
            if reference:
                out[job["id"]] = reference
    return out


@api.get("/overview")
def overview(store: StoreDep) -> list[dict[str, Any]]:
    """All sweeps, newest first: scene, varied parameters, state, jobs done / total,
    started (first job's start), wall time (first start to last finish, or to now)."""
    out = []
    now = time.time()
    for sweep in store.sweeps():
        jobs = store.sweep_jobs(sweep["id"])
        counts = counts_of([j["state"] for j in jobs])
        starts = [j["started_at"] for j in jobs if j["started_at"] is not None]
        ends = [j["finished_at"] for j in jobs if j["finished_at"] is not None]
        done = sum(counts[s] for s in TERMINAL)
        started = min(starts) if starts else None
        finished = done == len(jobs)
        wall = None
        if started is not None:
            wall = (max(ends) if finished and ends else now) - started
        out.append({"id": sweep["id"], "scene": sweep["scene"], "vary": sweep["vary"],
                    "base": sweep["base"], "state": sweep_state(counts),
                    "created_at": sweep["created_at"], "started_at": started,
                    "wall_time_s": wall, "done": done, "total": len(jobs), "counts": counts})
    return out


@pages.get("/docs")
def swagger_ui() -> HTMLResponse:
    """FastAPI's Swagger UI, with its script and styles from the service (not a CDN)."""
    return get_swagger_ui_html(openapi_url="/openapi.json",
                               title="fsi-workbench service API",
                               swagger_js_url=f"{SWAGGER}/swagger-ui-bundle.js",
                               swagger_css_url=f"{SWAGGER}/swagger-ui.css",
                               swagger_favicon_url=f"{SWAGGER}/favicon-32x32.png",
                               swagger_ui_parameters={"validatorUrl": None})  # no badge


def install(app: FastAPI, dependencies: list) -> None:
    """Add the pages, their static files and their JSON routes (behind ``dependencies``).

    FastAPI's own ``/docs`` and ``/redoc`` load their scripts from a CDN and show a
    blank page offline: ``/docs`` is replaced by one served from the vendored
    Swagger UI, ``/redoc`` is dropped.
    """
    app.router.routes[:] = [r for r in app.router.routes
                            if getattr(r, "path", None) not in ("/docs", "/redoc")]
    app.include_router(pages)
    app.include_router(api, dependencies=dependencies)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
