"""Scene robotic_fish on coarse meshes: FSI response, laminate statics, 3D build."""

import math

import numpy as np
import pytest

from models import robotic_fish as rf
from workbench.errors import InputError
from workbench.params import make_config

#: a coarse 2D FSI run: coarse body and tank mesh, 8 steps per cycle
COARSE_FSI = {"dim": 2, "order": 2, "frequency": 5.0, "cycles": 2.0, "ramp_cycles": 0.5,
              "average_cycles": 1}


@pytest.fixture(scope="module")
def coarse_fsi():
    config = make_config(rf.Config, COARSE_FSI)
    return config, rf.run(config)


@pytest.mark.slow
def test_tail_beats_at_the_drive_frequency_and_thrust_points_forward(coarse_fsi):
    config, res = coarse_fsi
    q = res.quantities
    assert res.status == "succeeded"
    assert q["tail_amplitude"] > 1e-3  # millimetres of lateral motion
    assert q["tail_frequency"] == pytest.approx(config.frequency, rel=0.15)
    # the lateral motion is about the body axis, the thrust forward (tail to head)
    assert abs(q["tail_mean"]) < 0.2 * q["tail_amplitude"]
    assert q["thrust_mean"] > 0
    assert abs(q["lateral_force_mean"]) < q["thrust_amplitude"] + abs(q["thrust_mean"])
    assert q["depth_2d"] == pytest.approx(rf.planform_area(config) / config.length)
    assert q["thrust_mean_per_depth"] * q["depth_2d"] == pytest.approx(q["thrust_mean"])
    s = res.series
    assert set(s) >= {"time", "tail_z", "thrust", "voltage_a", "voltage_b", "kinetic_energy"}
    assert np.all(s["kinetic_energy"] >= 0) and s["kinetic_energy"].max() > 0
    assert np.all(s["voltage_a"] <= config.voltage_max + 1e-9)
    assert np.all(s["voltage_b"] >= config.voltage_min - 1e-9)


def _static_tail(config, t):
    """Tail-tip lateral displacement of the laminate in vacuum, statically loaded at time t."""
    from workbench.newton import NewtonSettings
    from workbench.problem import BoundaryConditions, MonolithicProblem
    from workbench.solid import SolidModel
    from workbench.timestepping import SolveLog, solve_steady

    mesh = rf.make_mesh(config)
    solid = SolidModel(rf.materials(config.dim), active_strain=rf.active_strains(config))
    problem = MonolithicProblem(mesh, order=config.order, solid=solid, steady=True,
                                bcs=BoundaryConditions(displacement_dirichlet="clamp"),
                                newton=NewtonSettings(reuse=False))
    problem.time.Set(t)
    solve_steady(problem, SolveLog())
    return float(problem.component("d")(mesh(*rf.tail_point(config)))[1])


def _laminate_tail(config, dv):
    """Classical laminate theory: tip deflection of the antiphase-driven cantilever.

    Curvature kappa = M_active / D over the MFC length beyond the (rigid) steel
    weight, the body behind it straight.  Plate moduli: no strain along the height.
    """
    tc, tm = config.t_cfrp, config.t_mfc
    q_mfc = rf.MFC_EX / (1 - rf.MFC_NU_XY * rf.mfc_nu_yx())
    e_cfrp = rf.E_CFRP / (1 - rf.NU_CFRP**2)
    ex, ey = rf.free_strain_per_volt(config)
    eps = (ex + rf.mfc_nu_yx() * ey) * dv  # eps_a - eps_b
    a, b = tc / 2, tc / 2 + tm
    moment = q_mfc * eps * (b**2 - a**2) / 2
    stiffness = 2 * q_mfc * (b**3 - a**3) / 3 + e_cfrp * tc**3 / 12
    kappa = moment / stiffness
    lb = config.mfc_length - config.weight_length
    return -kappa * (lb**2 / 2 + lb * (config.length - config.mfc_length))


def test_static_bending_matches_laminate_theory_and_is_antisymmetric():
    # small voltages (linear regime), peak of plate a at t = (ramp + 1/4) / f
    config = make_config(rf.Config, {"fluid": False, "voltage_min": -1.0, "voltage_max": 3.0,
                                     "order": 2})
    t_a = (config.ramp_cycles + 0.25) / config.frequency
    w_a = _static_tail(config, t_a)
    w_b = _static_tail(config, t_a + 0.5 / config.frequency)
    w_ref = _laminate_tail(config, 2 * 2.0)
    assert w_a == pytest.approx(w_ref, rel=0.05)
    assert w_b == pytest.approx(-w_a, rel=1e-3)


def test_3d_scene_in_vacuum_builds_and_takes_a_step():
    # two cycles of 40 steps: too short a run for compiling its integrands to pay
    # (test_compiling's job)
    config = make_config(rf.Config, {"dim": 3, "fluid": False, "order": 2,
                                     "frequency": 10.0, "cycles": 2.0, "steps_per_cycle": 40})
    mesh, problem = rf.build(config)
    assert not problem.realcompile
    # no fluid: no pressure; the solid's strain and stress fields of the default form
    assert problem.fields == ["v", "d", "E", "S"]
    dt = config.time_step
    problem.begin_step(dt, dt, 0.5 + dt)
    problem.solve_current(1)
    d = problem.component("d")(mesh(*rf.tail_point(config)))
    assert all(math.isfinite(c) for c in d)


def test_3d_tank_mesh_is_extruded_prisms_with_the_laminate_volumes():
    from ngsolve import BND, CoefficientFunction, Integrate, specialcf

    config = make_config(rf.Config, {"dim": 3, "order": 2, "body_h": 0.03, "far_h": 0.2})
    mesh = rf.make_mesh(config)
    assert {el.type.name for el in mesh.Elements()} == {"PRISM"}
    one = CoefficientFunction(1.0)

    def volume(region):
        return Integrate(one, mesh, definedon=mesh.Materials(region))

    area = rf.planform_area(config)
    assert volume("cfrp") == pytest.approx(area * config.t_cfrp, rel=1e-12)
    assert volume("mfc_a") == pytest.approx(volume("mfc_b"), rel=1e-12)
    tank = float(np.prod(rf.TANK))
    total = sum(volume(r) for r in ("fluid", "cfrp", "mfc_a", "mfc_b", "steel"))
    assert total == pytest.approx(tank, rel=1e-12)
    # the fish's surface (interface and clamp) is closed and its normals point outward
    n = specialcf.normal(3)
    fish = mesh.Boundaries("interface|clamp")
    assert max(abs(Integrate(n[i], mesh, BND, definedon=fish)) for i in range(3)) < 1e-12
    xn = Integrate(n[0], mesh, BND, definedon=mesh.Boundaries("clamp"))
    clamp = Integrate(one, mesh, BND, definedon=mesh.Boundaries("clamp"))
    assert clamp > 0 and xn == pytest.approx(-clamp)  # the head's front face, facing -x
    top = Integrate(one, mesh, BND, definedon=mesh.Boundaries("opening"))
    assert top == pytest.approx(rf.TANK[0] * rf.TANK[2], rel=1e-12)
    # the opening's quadrilateral faces get their normal out of the water (the backflow term)
    from workbench.kinematics import outward_normal

    N = outward_normal(mesh, "opening", "fluid")
    assert Integrate(N[1], mesh, BND, definedon=mesh.Boundaries("opening")) == \
        pytest.approx(top, rel=1e-12)


def test_the_opening_carries_the_backflow_term(monkeypatch):
    """The directional do-nothing term sits on the tank's whole opening (2D: the side
    behind the tail): a regex that missed it would leave the inflow's energy unbounded."""
    from ngsolve import BND, CoefficientFunction, Integrate

    monkeypatch.setenv("FSI_WORKBENCH_COMPILE", "off")  # built, never solved
    config = make_config(rf.Config, {"dim": 2, "order": 2, "body_h": 0.02, "far_h": 0.2})
    mesh, problem = rf.build(config)
    assert problem.bcs.backflow == "opening"
    side = Integrate(CoefficientFunction(1.0), mesh, BND,
                     definedon=mesh.Boundaries(problem.bcs.backflow))
    assert side == pytest.approx(rf.TANK[2], rel=1e-9)


@pytest.mark.slow
def test_3d_fsi_scene_builds_and_takes_a_step():
    config = make_config(rf.Config, {"dim": 3, "order": 2, "frequency": 10.0,
                                     "body_h": 0.03, "far_h": 0.2})
    mesh, problem = rf.build(config)
    assert problem.fields == ["v", "p", "d", "E", "S"]  # the Hu-Washizu solid (the default)
    dt = config.time_step
    problem.begin_step(dt, dt, 0.5 + dt)
    problem.solve_current(1)
    assert all(math.isfinite(f) for f in problem.forces()["fish"])


@pytest.mark.parametrize("values", [{"voltage_min": 100.0, "voltage_max": 50.0},
                                    {"voltage_max": 2000.0}, {"dim": 4},
                                    {"cycles": 1.0, "average_cycles": 1},
                                    {"weight_length": 0.09}])
def test_bad_input_is_an_input_error(values):
    with pytest.raises(InputError):
        make_config(rf.Config, values)


def test_square_wave_and_field_regimes():
    c = make_config(rf.Config, {"waveform": "square", "field_regime": "low"})
    assert c.coefficients == (400e-12, -170e-12)
    t = (c.ramp_cycles + 0.1) / c.frequency
    assert rf.voltages(c, t) == pytest.approx((1500.0, -500.0))
    assert make_config(rf.Config, {"d33": 5e-10}).coefficients[0] == 5e-10


def test_a_square_wave_with_a_switch_time_swings_over_it_smoothly():
    from netgen.geom2d import unit_square
    from ngsolve import Mesh, Parameter

    c = make_config(rf.Config, {"waveform": "square", "switch_time": 0.01, "frequency": 1.0,
                                "ramp_cycles": 0})
    assert rf.voltages(c, 0.5) == pytest.approx((500.0, 500.0))  # mid-swing at the zero
    assert rf.voltages(c, 0.505) == pytest.approx((-500.0, 1500.0))  # done after t_s
    assert rf.voltages(c, 0.496)[0] > rf.voltages(c, 0.498)[0] > rf.voltages(c, 0.5)[0]
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.5))
    for t in (0.2, 0.4975, 0.5012, 0.8):  # the coefficient function says the same
        time = Parameter(t)
        va, vb = rf.voltages(c, time)
        assert (va(mesh(0.5, 0.5)), vb(mesh(0.5, 0.5))) == pytest.approx(rf.voltages(c, t))


def test_the_time_events_are_where_the_square_wave_swings():
    c = make_config(rf.Config, {"waveform": "square", "switch_time": 0.01, "frequency": 1.0,
                                "ramp_cycles": 1.0, "cycles": 2.0})
    assert c.time_events == pytest.approx([0.495, 0.5, 0.505, 0.995, 1.0, 1.005, 1.495,
                                           1.5, 1.505, 1.995])
    # constant between the swings, changing inside them
    assert rf.voltages(c, 1.006) == pytest.approx(rf.voltages(c, 1.494))
    assert rf.voltages(c, 1.4951) != pytest.approx(rf.voltages(c, 1.4949))
    assert make_config(rf.Config, {"ramp_cycles": 1.0}).time_events == pytest.approx(
        [1.0 / 3.0])  # a sine: the ramp's end


def test_newton_step_reference_reaches_the_newton_settings():
    from workbench.newton import NewtonSettings

    assert NewtonSettings.from_config(make_config(rf.Config, {})).step_reference == "start"
    c = make_config(rf.Config, {"newton_step_reference": "last_level",
                                "newton_step_rtol": 1e-4})
    settings = NewtonSettings.from_config(c)
    assert (settings.step_reference, settings.step_rtol) == ("last_level", 1e-4)
    with pytest.raises(InputError):
        make_config(rf.Config, {"newton_step_reference": "end"})


def test_the_step_tolerance_follows_the_solid_form_unless_set():
    from workbench.newton import NewtonSettings

    def step_rtol(values):
        return NewtonSettings.from_config(make_config(rf.Config, values)).step_rtol

    assert step_rtol({}) == 1e-4  # the Hu-Washizu form, the default
    assert step_rtol({"solid_form": "displacement"}) == 1e-8
    assert step_rtol({"solid_form": "displacement", "newton_step_rtol": 1e-5}) == 1e-5
    with pytest.raises(InputError, match="newton_step_rtol"):
        make_config(rf.Config, {"newton_step_rtol": 0.5})
