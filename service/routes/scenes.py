"""``GET /scenes``: the scenes and their parameter schemas."""

from __future__ import annotations

from fastapi import APIRouter

from ..planning import find_scene, scenes
from ..schemas import SceneInfo, error_responses

router = APIRouter(tags=["scenes"], responses=error_responses(400, 401, 422, 503))


def scene_info(scene) -> dict:
    """A scene's schema with its headline quantities at the default parameters."""
    return {**scene.schema(), "headline": list(scene.headline(scene.make_config({})))}


@router.get("/scenes", response_model=list[SceneInfo])
def list_scenes() -> list[dict]:
    """All scenes with their parameters (defaults, units, ranges, choices)."""
    return [scene_info(s) for s in scenes().values()]


@router.get("/scenes/{name}", response_model=SceneInfo)
def get_scene(name: str) -> dict:
    """One scene's parameter schema."""
    return scene_info(find_scene(name))
