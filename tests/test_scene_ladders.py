"""The accuracy ladders of pneunet, robotic_fish and soft_eel, and the actuator's stability cases.

Only what runs in seconds: the ladders and cases build valid configurations, a
rejected case starts no solve, and the two coarsest pneunet rungs run.
"""

import math

import pytest

from models import SCENES
from studies.stability import pneunet_cases, run_case
from workbench.ladder import analyse, run_ladder


@pytest.mark.parametrize("name", ["pneunet", "robotic_fish", "soft_eel"])
def test_ladder_rungs_are_valid_configs_and_the_sequence_is_among_them(name):
    scene = SCENES[name]
    spec = scene.ladder({})
    labels = [label for label, _ in spec.rungs]
    assert len(set(labels)) == len(labels) >= 4
    assert len(spec.sequence) == 3 and set(spec.sequence) <= set(labels)
    for _, values in spec.rungs:
        cfg = scene.make_config({**spec.base, **values})
        if name == "robotic_fish":
            assert cfg.dim == 2 and not cfg.fluid
        if name == "soft_eel":
            assert not cfg.fluid
    assert spec.reference is None  # no published value: against the finest rung


def test_the_eel_water_ladder_refines_the_time_step_on_one_mesh_at_the_specified_drive():
    scene = SCENES["soft_eel"]
    spec = scene.ladder({"fluid": "true"})
    assert set(spec.sequence) <= {label for label, _ in spec.rungs}
    cfgs = {label: scene.make_config({**spec.base, **values}) for label, values in spec.rungs}
    for cfg in cfgs.values():
        assert cfg.fluid and cfg.mode == "imposed" and cfg.calibration == "muscle_length"
        assert cfg.remesh_below == 0  # one mesh: the rungs differ only by what they list
    steps = [cfgs[label].steps_per_cycle for label in spec.sequence]
    assert steps == [40, 80, 160] and len({cfgs[lab].body_h for lab in spec.sequence}) == 1
    assert "mean_axial_force" in spec.quantities
    assert spec.variant == "water" and scene.ladder({}).variant == ""  # files of their own


def test_pneunet_ladder_takes_the_base_and_its_coarse_rungs_run():
    scene = SCENES["pneunet"]
    spec = scene.ladder({"model": "fsi", "steps": 2})
    assert spec.base["model"] == "fsi" and spec.base["variant"] == "chamber2d"
    for _, values in spec.rungs:  # the air is meshed as finely as the silicone
        assert values["h_air"] == values["h"]
    rungs = run_ladder(scene, {**spec.base, "model": "fem"}, spec.rungs[:2])
    a = analyse(rungs, spec.quantities)
    assert all(r.status == "succeeded" for r in rungs)
    assert rungs[1].ndof > rungs[0].ndof
    assert a.against == f"finest rung ({rungs[1].label})"
    assert rungs[0].quantities["tip_dy"] > 0 and math.isfinite(rungs[0].errors["tip_dy"])


def test_pneunet_cases_cover_fast_ramps_and_twice_the_peak_against_a_baseline():
    cases = {c.name: c for c in pneunet_cases()}
    scene = SCENES["pneunet"]
    for variant in ("chamber2d", "section3"):
        for load in ("baseline", "ramp0.01", "peak2x"):
            name = f"pneunet_{variant}_{load}"
            fsi, fem = cases[f"{name}_fsi"], cases[f"{name}_fem"]
            assert fsi.compare_with == fem.name
            assert scene.make_config(fsi.params).model == "fsi"
            assert scene.make_config(fem.params).model == "fem"
        assert scene.make_config(cases[f"pneunet_{variant}_ramp0.01_fsi"].params).ramp_time == 0.01
        assert (scene.make_config(cases[f"pneunet_{variant}_peak2x_fsi"].params).peak_pressure
                == 2 * scene.make_config(cases[f"pneunet_{variant}_baseline_fsi"].params)
                .peak_pressure)


def test_pneunet_pressure_step_is_rejected_before_any_solve(tmp_path):
    case = next(c for c in pneunet_cases() if c.name == "pneunet_rejected_pressure_step")
    row = run_case(case, tmp_path)
    assert row["outcome"] == "rejected" and "'ramp_time'" in row["detail"]
    assert not (tmp_path / case.name).exists()
