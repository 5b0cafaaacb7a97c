"""``GET /healthz``."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ..deps import StoreDep
from ..schemas import Health, error_responses

router = APIRouter(tags=["health"], responses=error_responses(400, 503))


@router.get("/healthz", response_model=Health)
def healthz(request: Request, store: StoreDep) -> dict:
    """Liveness: the executor's workers and the number of jobs per state (no token needed)."""
    return {"status": "ok", "executor": request.app.state.executor.status(),
            "jobs": store.state_counts()}
