"""Turek-Hron on coarse meshes: every case runs, and the steady ones hit the references."""

import math

import numpy as np
import pytest

from models import turek_hron as th
from workbench.errors import DegenerateMesh, NewtonDivergence
from workbench.params import make_config
from workbench.result import Result


def _run(**values):
    return th.run(make_config(th.Config, values))


def _rel(result, key):
    ref = th.reference_values(result.params["case"])[key]
    return abs(result.quantities[key] - ref) / abs(ref)


@pytest.mark.parametrize("case", th.CASE_NAMES)
def test_every_case_runs_on_the_coarsest_level(case):
    data = th.CASES[case]
    values = {"case": case, "order": 2}
    if not data.steady:
        values["end_time"] = 3 * data.dt  # three steps from rest
    res = _run(**values)
    assert res.status == "succeeded"
    assert tuple(res.quantities) == th.quantity_names(make_config(th.Config, values))
    for key, value in res.quantities.items():
        if not key.endswith("_frequency"):
            assert value is not None and math.isfinite(value), key
    assert res.ndof > 0 and res.wall_time_s > 0
    if not data.steady:
        assert len(res.series["time"]) == 4 and res.metadata["steps"] == 3
        assert res.metadata["krylov_products"] == 0  # Turek-Hron takes no Krylov steps


def test_fields_present_follow_the_physics():
    _, solid = th.build(make_config(th.Config, {"case": "CSM1", "order": 2}))
    _, fluid = th.build(make_config(th.Config, {"case": "CFD1", "order": 2}))
    _, dyn = th.build(make_config(th.Config, {"case": "CSM3", "order": 2}))
    assert solid.fields == ["d"]  # steady solid: no velocity, pressure or extension
    assert fluid.fields == ["v", "p"]  # fluid only: no displacement
    assert dyn.fields == ["v", "d"]


def test_fsi1_coarse_within_two_percent():
    res = _run(case="FSI1", order=2)
    for key in ("ux_A", "uy_A", "drag", "lift"):
        assert _rel(res, key) < 0.02, (key, res.quantities[key])
    assert 0.9 < res.metadata["det_F_min"] <= 1.0


def test_csm1_and_cfd1_coarse_within_one_percent():
    csm = _run(case="CSM1", order=2)
    cfd = _run(case="CFD1", order=2)
    assert _rel(csm, "ux_A") < 0.01 and _rel(csm, "uy_A") < 0.01
    assert _rel(cfd, "drag") < 0.01 and _rel(cfd, "lift") < 0.01


def test_result_round_trips_through_hdf5_and_writes_vtk(tmp_path):
    res = th.run(make_config(th.Config, {"case": "CSM3", "order": 2, "end_time": 0.04,
                                         "vtk": True, "vtk_every": 2}), out_dir=tmp_path)
    back = Result.from_hdf5(tmp_path / "result.h5")
    assert back.params == res.params and back.status == "succeeded"
    assert np.allclose(back.series["uy_A"], res.series["uy_A"])
    assert back.metadata["ndof"] == res.ndof and "ngsolve" in back.metadata["versions"]
    assert (tmp_path / "fields.pvd").exists() and len(list(tmp_path.glob("*.vtu"))) >= 2


def test_gravity_bends_the_dynamic_flag_down_from_rest():
    res = _run(case="CSM3", order=2, end_time=0.1)
    uy = res.series["uy_A"]
    assert uy[0] == 0.0 and uy[-1] < 0.0 and np.all(np.diff(uy) <= 1e-12)


def test_newton_failure_is_typed_and_keeps_the_partial_result(tmp_path):
    cfg = make_config(th.Config, {"case": "CSM1", "order": 2, "newton_max_iterations": 1})
    with pytest.raises(NewtonDivergence) as err:
        th.run(cfg, out_dir=tmp_path)
    e = err.value
    assert e.step == 0 and len(e.residuals) >= 2
    assert e.result is not None and e.result.status == "failed"
    assert e.result.error["reason"] == "newton_divergence"
    assert Result.from_hdf5(tmp_path / "result.h5").status == "failed"


def test_unsteady_failure_names_the_step_and_keeps_earlier_steps():
    cfg = make_config(th.Config, {"case": "CSM3", "order": 2, "dt": 0.05, "end_time": 1.0,
                                  "newton_max_iterations": 2, "newton_rtol": 1e-12})
    with pytest.raises(NewtonDivergence) as err:
        th.run(cfg)
    e = err.value
    assert e.step >= 1 and e.time == pytest.approx(e.step * 0.05)
    assert len(e.result.series["time"]) == e.step  # the initial state and the steps before


def test_a_folded_mesh_map_is_detected_with_time_and_place():
    from ngsolve import CoefficientFunction, exp, x, y

    _, problem = th.build(make_config(th.Config, {"case": "FSI1", "order": 2}))
    # squash a spot of the fluid in front of the cylinder through itself
    bump = -0.2 * exp(-((x - 0.1) ** 2 + (y - 0.2) ** 2) / 0.02**2)
    problem.component("d").Set(CoefficientFunction((bump, 0)),
                               definedon=problem.mesh.Materials("fluid"))
    with pytest.raises(DegenerateMesh) as err:
        problem.check_mesh(time=0.5, step=7)
    e = err.value
    assert e.time == 0.5 and e.step == 7 and e.details["det_F_min"] < 0.05
    wx, wy = e.details["where"]
    assert abs(wx - 0.1) < 0.05 and abs(wy - 0.2) < 0.05


def test_unset_parameters_take_the_case_values_and_nu_s_zero_is_a_ratio():
    from workbench.params import resolved

    unset = make_config(th.Config, {"case": "FSI3"})
    assert resolved(unset) == {"order": 3, "dt": 0.004, "end_time": 6.5, "rho_s": 1e3,
                               "mu_s": 2e6, "nu_s": 0.4, "U": 2.0}
    zeros = make_config(th.Config, {"case": "FSI3", "order": 0, "dt": 0, "end_time": 0,
                                    "rho_s": 0, "mu_s": 0, "U": 0})
    assert resolved(zeros) == resolved(unset)  # 0 still selects the case's value
    assert make_config(th.Config, {"case": "CSM1", "nu_s": 0}).data.nu_s == 0.0
    assert th.run_params(unset)["dt"] == 0.004
    schema = {p["name"]: p for p in th.SCENE.schema()["parameters"]}
    assert schema["order"]["default"] is None and schema["order"]["resolves_to"] == 3
