"""The ``pneunet`` scene on coarse meshes: real NGSolve solves, seconds each.

The coarse chamber (``chamber2d``) is the 2D single chamber with 1 mm
elements in the silicone and 2 mm in the air; the coarse section has three
chambers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from models import get_scene
from workbench.errors import InputError

COARSE = {"h": 0.001, "h_air": 0.002}


def _run(**values):
    scene = get_scene("pneunet")
    return scene.run(scene.make_config({**COARSE, **values}))


def test_chamber_inflates_and_its_walls_move_outward():
    res = _run(variant="chamber2d", model="fsi", ramp_time=0.5, steps=5)
    s, q = res.series, res.quantities
    assert res.status == "succeeded"
    # the cavity walls move away from the cavity, more with every pressure step
    assert s["wall_outward"][0] < 1e-6
    assert (np.diff(s["wall_outward"][1:]) > 0).all()
    assert q["wall_outward"] > 2e-5
    assert q["tip_dy"] > 1e-4  # the top wall's free corner at the inlet rises
    assert q["peak_pressure"] == pytest.approx(50e3)
    # the air flows in while the chamber grows
    assert min(s["inlet_velocity"][1:]) > 0


def test_fsi_and_fem_agree_at_a_slow_ramp():
    fsi = _run(variant="chamber2d", model="fsi", ramp_time=1.0, steps=4).quantities
    fem = _run(variant="chamber2d", model="fem", ramp_time=1.0, steps=4).quantities
    assert fem["dP_ave_max"] == 0.0
    for key in ("tip_dx", "tip_dy", "wall_outward"):
        assert fsi[key] == pytest.approx(fem[key], rel=2e-3), key


def test_fast_ramp_has_larger_pressure_differences():
    slow = _run(variant="chamber2d", model="fsi", ramp_time=1.0, steps=4).quantities
    fast = _run(variant="chamber2d", model="fsi", ramp_time=0.05, steps=4).quantities
    assert slow["dP_ave_max"] > 0
    assert fast["dP_ave_max"] > 5 * slow["dP_ave_max"]
    assert fast["inlet_velocity_max"] > 5 * slow["inlet_velocity_max"]


@pytest.mark.parametrize("name, value", [("variant", "chamber3d"), ("model", "cfd"),
                                         ("ramp_time", 0.0), ("peak_pressure", -1.0),
                                         ("order", 1), ("chambers", 1), ("steps", 0)])
def test_bad_parameters_are_rejected(name, value):
    scene = get_scene("pneunet")
    with pytest.raises(InputError) as info:
        scene.make_config({name: value})
    assert info.value.param == name


def test_coarse_preset_is_quick_and_finite():
    scene = get_scene("pneunet")
    res = scene.run(scene.make_config(dict(scene.coarse)))
    assert res.metadata["wall_time_s"] < 30
    for key in scene.headline(scene.make_config(dict(scene.coarse))):
        assert math.isfinite(res.quantities[key])
