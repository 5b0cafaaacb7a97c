"""The ``pneunet`` scene on coarse meshes: real NGSolve solves, seconds each.

Coarse: order 2, 1 mm elements in the silicone and 2 mm in the air; the
coarse section has three chambers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from models import get_scene
from workbench.errors import ContactRequired, InputError

COARSE = {"order": 2, "h": 0.001, "h_air": 0.002}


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


def test_gravity_alone_bends_the_free_actuator_down():
    res = _run(variant="section2d", model="fem", chambers=3, peak_pressure=0.0,
               ramp_time=0.1, steps=1)
    q = res.quantities
    assert q["tip_dy_gravity"] < -1e-4
    assert q["tip_dy"] == pytest.approx(q["tip_dy_gravity"], rel=1e-2)  # at rest after it
    assert q["gap_min"] > 0  # gravity alone closes no gap
    # the free end turns clockwise: its bottom corner moves back, its top corner less back
    # (or forward) and sinks more
    assert q["tip_dx_gravity"] < 0
    assert q["tip_dx"] == pytest.approx(q["tip_dx_gravity"], rel=1e-2)
    assert q["tip_dx_gravity"] < q["tip_top_dx_gravity"]
    assert q["tip_top_dy_gravity"] < q["tip_dy_gravity"]


@pytest.mark.parametrize("variant", ["section2d", "full3d"])
def test_clamp_readings_fix_the_faces_they_name(variant):
    """Each reading of the clamp fixes the faces it says (measured by their size: the
    left face 19 mm high over the base and 15 mm above it, the top face 8 mm less the
    2 mm inlet, the first chamber's right wall 12 mm above the channel's roof in 2D)."""
    from ngsolve import Integrate

    from models import pneunet as pn

    scene = get_scene("pneunet")
    base = {"variant": variant, "model": "fem", "chambers": 2}
    if variant == "full3d":
        base.update(h=0.003)
    mm = 1e-3
    if variant == "section2d":
        left, left_chamber, top, right = 19 * mm, 15 * mm, 6 * mm, 12 * mm
    else:  # the half model: 7.5 mm deep, the inlet a half disk
        d = 7.5 * mm
        left, left_chamber = 19 * mm * d, 15 * mm * d
        top = 8 * mm * d - 0.5 * math.pi * mm**2
        right = 15 * mm * d - 3 * mm * 2 * mm  # less the channel's walls
    expected = {"left_top": left + top, "chamber_left_top": left_chamber + top,
                "left": left, "chamber_left": left_chamber,
                "chamber_sides_top": left_chamber + top + right}
    assert set(expected) == set(pn.CLAMPS)
    if variant == "full3d":  # the two that split the left face (3D meshes take seconds)
        expected = {k: expected[k] for k in ("chamber_left_top", "chamber_sides_top")}
    for clamp, size in expected.items():
        cfg = scene.make_config({**base, "clamp": clamp})
        mesh = pn.make_mesh(cfg)
        fixed = mesh.Boundaries(cfg.clamp_boundaries)
        assert Integrate(1.0, mesh, definedon=fixed) == pytest.approx(size, rel=1e-3), clamp


def test_touching_walls_stop_a_run_without_contact_with_a_typed_error():
    # without the bridges across the channel the chamber layer, held at its two ends only,
    # folds under 5 kPa until a chamber's corner meets its neighbour's wall
    with pytest.raises(ContactRequired) as info:
        _run(variant="section2d", model="fem", chambers=3, contact="monitor", gravity=False,
             channel_bridges=False, ramp_time=1.0, steps=40)
    err = info.value
    assert err.details["pair"] in ("gap1", "gap2")
    assert err.details["gap"] <= 0.0
    assert 0 < err.time < 1.0 and err.step >= 1
    part = err.result
    assert part is not None and part.status == "failed"
    assert min(part.series["gap"]) > 0  # what was recorded never interpenetrates
    assert part.series["inlet_pressure"][-1] < 20e3


def test_the_section_bends_down_to_the_peak_pressure_with_its_walls_apart():
    # the bridged section bends as a whole: its chambers turn apart, the gaps open
    res = _run(variant="section2d", model="fem", chambers=3, ramp_time=1.0, steps=20)
    q = res.quantities
    assert q["peak_pressure"] == pytest.approx(50e3)
    assert q["gap_min"] > 1e-3  # of the 2 mm between the chambers
    assert q["tip_dy"] < q["tip_dy_gravity"] - 5e-3  # it bends down, towards the paper
    # every chamber inflates, from about the 6 x 13 mm of its cavity at rest (less the
    # flux through the channel's openings in its side walls, 2 x 3 mm^2)
    s = res.series
    volume = np.array([s[f"volume_{i:02d}"] for i in (1, 2, 3)])
    assert volume[:, 0] == pytest.approx(6e-3 * 13e-3 - 6e-6, rel=0.05)  # the gravity state
    assert (volume[:, -1] > 1.2 * volume[:, 0]).all()


def test_full3d_mesh_names_every_wall():
    from models import pneunet as pn

    scene = get_scene("pneunet")
    cfg = scene.make_config({"variant": "full3d", "chambers": 2, "h": 0.003, "h_air": 0.003})
    mesh = pn.make_mesh(cfg)
    names = set(mesh.GetBoundaries())
    assert {"chamber1", "chamber2", "channel", "inlet", "inlet_wall", "clamp", "paper",
            "gap1a", "gap1b", "symmetry"} <= names
    assert set(mesh.GetMaterials()) == {"silicone", "air"}


def _cells_across(mesh, boxes, width):
    """``width`` over the median size (mean edge length) of the air tets whose centres lie
    in ``boxes`` ((x0, x1, y0, y1, z0, z1) each)."""
    V = np.array([v.point for v in mesh.vertices])
    sizes = []
    for el in mesh.Elements():
        P = V[[v.nr for v in el.vertices]]
        c = P.mean(axis=0)
        if el.mat == "air" and any(all(b[2 * k] <= c[k] <= b[2 * k + 1] for k in range(3))
                                   for b in boxes):
            sizes.append(np.mean([np.linalg.norm(P[i] - P[j])
                                  for i in range(4) for j in range(i + 1, 4)]))
    assert sizes
    return width / np.median(sizes)


def test_full3d_h_channel_puts_three_cells_across_the_channel_and_the_tube():
    """h_channel sets the element size in the air of the channels and the inlet tube; at
    H_CHANNEL_3_CELLS both have at least three cells across their 2 mm (width over the
    median element's mean edge length), where the default (h_air) has fewer than two
    across the channel."""
    from models import pneunet as pn

    scene = get_scene("pneunet")
    base = {"variant": "full3d", "chambers": 3, "h": 0.003}
    cfg = scene.make_config(base)
    g, zc, r = pn.layout(cfg), 0.5 * cfg.depth, 0.5 * pn.INLET_D
    channels = [(a0, a1, b0, b1, zc - r, zc) for a0, a1, b0, b1 in
                (g.channel(i) for i in range(g.n - 1))]
    tube = [(g.inlet_x - r, g.inlet_x + r, g.cavity(0)[3], g.y_top, zc - r, zc)]
    assert cfg.h_channel_air == cfg.h_fluid
    coarse = pn.make_mesh(cfg)
    fine = pn.make_mesh(scene.make_config({**base, "h_channel": pn.H_CHANNEL_3_CELLS}))
    assert _cells_across(coarse, channels, pn.CHANNEL) < 2
    assert _cells_across(fine, channels, pn.CHANNEL) >= 3
    assert _cells_across(fine, tube, pn.INLET_D) >= 3


def test_full3d_symmetry_plane_halves_the_actuator():
    """The default 3D mesh is the half z <= depth/2: every volume and wall area is half
    the whole actuator's, and on the mid-plane the displacement's z-component is fixed
    while its in-plane components are free."""
    import numpy as np
    from ngsolve import CoefficientFunction, GridFunction, Integrate

    from models import pneunet as pn

    scene = get_scene("pneunet")
    base = {"variant": "full3d", "chambers": 2, "h": 0.003, "h_air": 0.003}
    half = pn.make_mesh(scene.make_config(base))
    whole = pn.make_mesh(scene.make_config({**base, "symmetry": False}))
    assert "symmetry" not in set(whole.GetBoundaries())
    for name in ("air", "silicone"):
        a, b = (Integrate(1.0, m, definedon=m.Materials(name)) for m in (half, whole))
        assert a == pytest.approx(0.5 * b, rel=1e-6), name
    for name in ("chamber1", "chamber2", "inlet", "clamp"):  # the inlet disk: curved cells
        a, b = (Integrate(1.0, m, definedon=m.Boundaries(name)) for m in (half, whole))
        assert a == pytest.approx(0.5 * b, rel=1e-4), name
    # one step: too short a run for compiling its integrands to pay (test_compiling's job)
    problem = pn.build_problem(scene.make_config({**base, "steps": 1}), half)
    assert not problem.realcompile
    D = problem.X.components[problem.fields.index("d")]
    d = GridFunction(D)
    d.Set(CoefficientFunction((1.0, 1.0, 1.0)))
    d.vec.FV().NumPy()[:] *= np.array(list(D.FreeDofs()), dtype=float)  # the free part
    plane = half.Boundaries("symmetry")
    assert Integrate(d[2] ** 2, half, definedon=plane) == pytest.approx(0.0, abs=1e-20)
    area = Integrate(1.0, half, definedon=plane)
    assert Integrate(d[0] ** 2, half, definedon=plane) > 0.5 * area
    assert Integrate(d[1] ** 2, half, definedon=plane) > 0.5 * area


def test_full3d_link_and_end_wall_readings_add_the_silicone_they_name():
    """channel_link=full fills the gap between two chambers over the depth from the base to
    the channel roof; end_wall thickens the chambers' front and back walls."""
    from ngsolve import Integrate

    from models import pneunet as pn

    scene = get_scene("pneunet")
    base = {"variant": "full3d", "model": "fem", "chambers": 2, "h": 0.003}

    def volume(**values):
        m = pn.make_mesh(scene.make_config({**base, **values}))
        assert {"gap1a", "gap1b", "paper", "clamp"} <= set(m.GetBoundaries())
        return Integrate(1.0, m, definedon=m.Materials("silicone"))

    tube = volume()
    # the half depth beside the tube (7.5 - 2 mm) over the gap (2 mm) and the link's height
    # (channel 2 mm + roof 1 mm)
    assert volume(channel_link="full") - tube == pytest.approx(5.5e-3 * 2e-3 * 3e-3, rel=1e-6)
    # per chamber: the cavity 1 mm shorter in the half depth, its length 6 mm, height 13 mm
    assert volume(end_wall=0.002) - tube == pytest.approx(2 * 1e-3 * 6e-3 * 13e-3, rel=1e-6)


@pytest.mark.slow
def test_full3d_inflates_and_bends_down():
    res = _run(variant="full3d", model="fem", chambers=2, h=0.003, ramp_time=1.0, steps=10,
               peak_pressure=20e3)
    q = res.quantities
    assert q["tip_dy"] < q["tip_dy_gravity"]
    assert q["wall_outward"] > 0


@pytest.mark.parametrize("name, value", [("variant", "chamber3d"), ("model", "cfd"),
                                         ("ramp_time", 0.0), ("peak_pressure", -1.0),
                                         ("order", 1), ("chambers", 1), ("steps", 0),
                                         ("clamp", "bottom")])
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
