"""Every registered scene runs its coarse preset: a scene no test covers cannot land."""

import math

import pytest

from models import SCENES


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_coarse_preset_runs(name):
    scene = SCENES[name]
    assert scene.coarse, f"scene {name} has no coarse preset for smoke tests"
    config = scene.make_config(dict(scene.coarse))
    result = scene.run(config)
    assert result.status == "succeeded"
    headline = scene.headline(config)
    assert headline and set(headline) <= set(result.quantities)
    assert all(result.quantities[k] is None or math.isfinite(result.quantities[k])
               for k in headline)
    assert result.ndof > 0


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_schema_is_complete(name):
    schema = SCENES[name].schema()
    for p in schema["parameters"]:
        assert p["doc"], f"{name}.{p['name']} has no description"
        assert p["allowed"]
