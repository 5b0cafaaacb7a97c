"""The soft eel: activation, bending, the modal decomposition, the shallow-channel drag."""

import math

import numpy as np
import pytest

from models import soft_eel as se
from workbench.errors import InputError
from workbench.modes import decompose, parse_modes, travelling_wavelength
from workbench.params import make_config


# ------------------------------------------------------------------ activation
def test_activation_travels_head_to_tail_with_sides_in_antiphase():
    f = 0.9
    T = 1 / f
    t = np.linspace(0, 2 * T, 2401)[:-1]
    onsets = []
    for i in range(1, se.SEGMENTS + 1):
        left, right = se.activation(i, "L", t, f), se.activation(i, "R", t, f)
        assert set(np.unique(left)) == {0.0, 1.0}
        assert np.all(left * right == 0.0)  # never both on
        assert abs(left.mean() - 0.5) < 0.01 and abs(right.mean() - 0.5) < 0.01
        rise = np.flatnonzero(np.diff(left) > 0.5)  # the left muscle's switch-on times
        onsets.append(t[rise[0] + 1] % T)
    steps = np.diff(np.unwrap(np.array(onsets) * 2 * np.pi / T)) * T / (2 * np.pi)
    assert np.allclose(steps, T / 6, atol=2 * T / 2400)  # segment i follows i-1 by T/6


def test_a_body_bending_as_driven_swings_at_the_drive_wave_when_free_and_stands_clamped():
    c = make_config(se.Config, {})
    free = se.kinematic_wavelength(c, "free")
    assert free == pytest.approx(se.drive_wavelength(c), rel=0.02)
    assert se.kinematic_wavelength(c, "clamped") > 5 * c.body_length  # rotation about A1
    c = make_config(se.Config, {"segment_lag": 0.0})  # every segment in phase: no wave
    assert abs(se.kinematic_wavelength(c, "clamped")) > 100 * c.body_length
    with pytest.raises(InputError, match="hold"):
        se.kinematic_wavelength(c, "pinned")


def test_the_drive_wavelength_is_the_body_at_the_default_lag_and_half_of_it_at_t_over_3():
    c = make_config(se.Config, {})
    assert se.drive_wavelength(c) == pytest.approx(c.body_length, rel=1e-9)  # A1-A7 once
    c = make_config(se.Config, {"segment_lag": 1 / 3, "rise_fraction": 0.0})
    assert se.drive_wavelength(c) == pytest.approx(c.body_length / 2, rel=1e-9)
    t = np.linspace(0, 1 / 0.9, 1201)[:-1]
    on = [t[np.argmax(np.diff(se.activation(i, "L", t, 0.9, 0.0, 1 / 3)) > 0.5) + 1]
          for i in (1, 2)]
    assert (on[1] - on[0]) % (1 / 0.9) == pytest.approx(1 / 0.9 / 3, abs=2e-3)


def test_smoothed_activation_matches_its_coefficient_function():
    from netgen.geom2d import unit_square
    from ngsolve import Mesh, Parameter

    mesh = Mesh(unit_square.GenerateMesh(maxh=0.5))
    tp = Parameter(0.0)
    for i, side in ((1, "L"), (4, "R")):
        cf = se._activation_cf(i, side, 0.9, 0.05)(tp)
        for t in np.linspace(0, 1.2, 37):
            tp.Set(t)
            assert cf(mesh(0.5, 0.5)) == pytest.approx(float(se.activation(i, side, t, 0.9,
                                                                               0.05)), abs=1e-12)


def test_the_time_events_are_where_a_muscle_switches_or_ends_its_rise():
    c = make_config(se.Config, {"cycles": 1.0, "rise_fraction": 0.05, "ramp_cycles": 0.5})
    events = np.array(c.time_events)
    t = np.linspace(0.0, c.t_end, 24001)
    for i in range(1, se.SEGMENTS + 1):
        for side in ("L", "R"):
            a = se.activation(i, side, t, c.frequency, c.rise_fraction)
            # where the muscle leaves 0 or reaches 1: an event within the grid's spacing
            flat = (a <= 1e-12) | (a >= 1 - 1e-12)
            for k in np.flatnonzero(flat[1:] != flat[:-1]):
                if 2 * (t[1] - t[0]) < t[k] < c.t_end - 2 * (t[1] - t[0]):  # inside the run
                    assert np.min(np.abs(events - t[k])) < 2 * (t[1] - t[0]), (i, side, t[k])
    assert 0.5 * c.period in c.time_events


def test_bad_input_is_rejected():
    with pytest.raises(InputError):
        make_config(se.Config, {"mode": "towed"})
    with pytest.raises(InputError):
        make_config(se.Config, {"frequency": 0.0})
    with pytest.raises(InputError):
        make_config(se.Config, {"mode": "self_propelled", "fluid": False})
    with pytest.raises(InputError):
        make_config(se.Config, {"tank_width": 0.04})


# --------------------------------------------------------------- calibration
def test_calibrated_modulus_scales_with_the_muscle_force():
    base = {"order": 2, "body_h": 0.005}
    E1 = se.calibrate_modulus(make_config(se.Config, base))
    E2 = se.calibrate_modulus(make_config(se.Config, {**base, "muscle_force": 80.0}))
    # linear elasticity: exact but for the direct solve's round-off on a difference of
    # centroids, which moves by a few 1e-9 with the factorisation's threads and order
    assert E1 > 0 and E2 == pytest.approx(2 * E1, rel=1e-7)


def test_the_two_calibrations_ask_the_same_robot_for_their_shortenings():
    # one static solve: the moduli stand in the inverse ratio of the shortenings asked
    base = {"order": 2, "body_h": 0.005}
    c = make_config(se.Config, base)
    stroke = make_config(se.Config, {**base, "calibration": "stroke"})
    nominal = 1.1 * c.segment_length  # (1 + lambda_n / 2) |AiAi+1|
    assert se.target_shortening(c, c.segment_length) == pytest.approx(
        c.segment_length - 0.9 * nominal, rel=1e-12)  # the muscle stops at 0.9 L_n
    assert se.target_shortening(stroke, c.segment_length) == pytest.approx(0.1 * nominal)
    ratio = se.calibrate_modulus(c) / se.calibrate_modulus(stroke)
    # the attachment regions' centroids lie within a micrometre of |AiAi+1| apart
    assert ratio == pytest.approx(0.1 * nominal / (c.segment_length - 0.9 * nominal), rel=1e-3)


def test_a_contraction_the_muscle_has_at_rest_is_rejected():
    # at rest the muscle spans |AiAi+1| = L_n / 1.1: it is contracted by 1/11 already
    with pytest.raises(InputError, match="contraction"):
        make_config(se.Config, {"contraction": 0.09})
    make_config(se.Config, {"contraction": 0.09, "calibration": "stroke"})
    make_config(se.Config, {"contraction": 0.09, "youngs_modulus": 1e6})


@pytest.mark.slow
def test_robot_bends_both_ways_in_vacuum():
    # 160 steps per cycle: in vacuum nothing damps the tail, which whips at metres per
    # second; at 40 steps per cycle Newton fails at T/4 (docs/scenes/soft_eel.md)
    cfg = make_config(se.Config, {"fluid": False, "cycles": 1.0, "steps_per_cycle": 160,
                                  "body_h": 0.005, "ramp_cycles": 1.0, "rise_fraction": 0.25})
    res = se.run(cfg)
    for marker in ("y_A4", "y_tail"):
        y = res.series[marker]
        assert np.all(np.isfinite(y))
        assert y.max() > 1e-3 and y.min() < -1e-3, marker


# ------------------------------------------------------- modal decomposition
def test_decomposition_reconstructs_its_input_with_all_modes():
    rng = np.random.default_rng(1)
    D = rng.standard_normal((9, 40))
    dec = decompose(D)
    assert np.allclose(dec.reconstruct(), D, atol=1e-12)
    assert np.allclose(dec.reconstruct_markers(D), D, atol=1e-12)
    phi = dec.project(D)
    assert np.allclose(phi @ dec.temporal, D, atol=1e-12)


def test_two_modes_carry_a_synthetic_travelling_wave():
    lam, f = 0.25, 1.3
    s = np.linspace(0, 0.46, 47)
    t = np.arange(0, 4 / f, 1 / 200)
    wave = 0.02 * np.sin(2 * np.pi * (f * t[None, :] - s[:, None] / lam))
    rng = np.random.default_rng(2)
    noise = 1e-4 * rng.standard_normal(wave.shape)
    speed = 0.02 * 2 * np.pi * f * np.cos(2 * np.pi * (f * t[None, :] - s[:, None] / lam))
    dec = decompose(speed + 1e-3 * rng.standard_normal(wave.shape))  # velocity snapshots
    assert dec.energy_fraction()[:2].sum() > 0.99
    markers = wave[::6] + noise[::6]
    rec = dec.reconstruct_markers(markers, (1, 2))
    assert np.abs(rec - wave[::6]).max() < 0.02 * 0.02
    assert travelling_wavelength(s[::6], rec, t, f) == pytest.approx(lam, rel=1e-3)
    assert parse_modes("2-3") == (2, 3) and parse_modes("4-7,9") == (4, 5, 6, 7, 9)


def test_a_wave_travelling_backwards_has_a_negative_wavelength():
    s = np.linspace(0, 1, 8)
    t = np.arange(0, 3, 0.01)
    y = np.sin(2 * np.pi * (t[None, :] + s[:, None] / 0.5))
    assert travelling_wavelength(s, y, t, 1.0) == pytest.approx(-0.5, rel=1e-6)


def test_spatial_points_find_the_material_point_now_at_a_place():
    from netgen.occ import Glue, OCCGeometry, Rectangle
    from ngsolve import CF, H1, GridFunction, Mesh, VectorH1, x, y

    from workbench.quantities import SpatialPoints

    inner = Rectangle(0.2, 0.2).Face().Move((0.4, 0.4, 0.0))
    inner.faces.name = "body"
    outer = Rectangle(1.0, 1.0).Face() - inner
    outer.faces.name = "fluid"
    mesh = Mesh(OCCGeometry(Glue([outer, inner]), dim=2).GenerateMesh(maxh=0.1))
    assert set(mesh.GetMaterials()) == {"fluid", "body"}
    d = GridFunction(VectorH1(mesh, order=2))
    d.Set(CF((0.1 * x * y, 0.05 * x * (1 - x))))
    X = GridFunction(H1(mesh, order=2))
    X.Set(x)  # the reference coordinate, carried by the material
    pts = [(0.3, 0.2), (0.9, 0.7), (0.52, 0.52)]
    vals = SpatialPoints(mesh, pts).values(d, X)[:, 0]
    for (px, py), xr in zip(pts[:2], vals[:2], strict=True):  # X + d(X) is the spatial point
        yr = py - 0.05 * xr * (1 - xr)
        assert xr + 0.1 * xr * yr == pytest.approx(px, abs=1e-7)
    assert math.isnan(vals[2])  # the body's material point is no fluid value


def test_the_fluid_field_snapshots_give_the_markers_wavelength():
    c = make_config(se.Config, {"cycles": 3, "discard_cycles": 1, "tank_length": 0.8,
                                "head_distance": 0.1, "field_spacing": 0.05})
    lam, f = 0.3, c.frequency
    t = np.arange(0, c.cycles / f, 1 / 100)
    series = {"time": t}
    for m, (xm, _) in se.marker_points(c).items():
        series[f"y_{m}"] = 0.02 * np.sin(2 * np.pi * (f * t - (xm - 0.1) / lam))
    pts = se.field_points(c)
    assert len(pts) == 16 * 4 and (np.abs(pts[:, 1]) < c.tank_width / 2).all()
    for j, (px, py) in enumerate(pts):  # the flow's lateral velocity travels with the body
        g = np.exp(-abs(py) / 0.05)  # over a larger standing motion at twice the frequency
        v = g * (np.cos(2 * np.pi * (f * t - (px - 0.1) / lam)) + 3 * np.cos(4 * np.pi * f * t))
        if j in (20, 40):
            v[(t * f) % 1 < 0.3] = np.nan  # the robot passes through these points
        series[f"vfld_{j:04d}"] = v
    q = se.wave_quantities(series, c)
    assert q["wavelength_ratio_fluid"] == pytest.approx(lam / c.body_length, rel=0.03)
    assert q["wavelength_ratio"] is None  # no midline snapshots in this series
    filled = se.fill_solid(np.array([[1.0, np.nan], [-2.0, 0.5]]))
    assert filled[0, 1] < -2.0  # below the smallest fluid value, as the paper fills it


# ------------------------------------------------------------ shallow channel
def _decay(scheme: str, dt: float, t_end: float, depth: float, nu: float = 1e-6):
    from netgen.geom2d import unit_square
    from ngsolve import CoefficientFunction, Mesh

    from workbench.fluid import FluidModel, shallow_channel_friction
    from workbench.problem import MonolithicProblem
    from workbench.timestepping import TimeLoop

    rho = 1000.0
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.5))
    fluid = FluidModel(rho=rho, nu=nu, friction=shallow_channel_friction(rho * nu, depth),
                       region="default", convection=False)
    problem = MonolithicProblem(mesh, order=2, fluid=fluid)  # do-nothing on every side
    problem.component("v").Set(CoefficientFunction((1.0, 0.5)))
    speeds = []
    loop = TimeLoop(dt=dt, t_end=t_end, scheme=scheme)
    loop.run(problem, lambda step, t: speeds.append((t, problem.component("v")(mesh(0.3, 0.6)))))
    return speeds


def test_shallow_channel_term_slows_a_free_flow_at_the_analytical_rate():
    depth, nu = 0.01, 1e-6
    rate = 12 * nu / depth**2  # 0.12 1/s
    for scheme, dt, tol in (("crank_nicolson", 0.5, 1e-3), ("implicit_euler", 0.05, 5e-3)):
        for t, v in _decay(scheme, dt, 10.0, depth, nu):
            expect = math.exp(-rate * t)
            assert v[0] == pytest.approx(expect, rel=tol)
            assert v[1] == pytest.approx(0.5 * expect, rel=tol)


def test_shallow_channel_term_is_not_assembled_by_default():
    from workbench.fluid import FluidModel

    assert FluidModel(rho=1.0, nu=1.0).friction == 0.0
    cfg = make_config(se.Config, {"shallow_channel": False})
    assert not cfg.shallow_channel


def test_build_without_a_speed_parameter_imposes_the_swim_speed():
    """``build(c)`` alone gives a runnable problem: the inflow at the constant swim speed."""
    from ngsolve import Integrate

    c = make_config(se.Config, {"order": 2, "body_h": 0.01, "far_h": 0.05,
                                "tank_length": 0.7, "head_distance": 0.1})
    mesh, problem, _ = se.build(c, iterations=0)  # not compiled: a few seconds
    problem.begin_step(0.01, 0.01, 1.0)
    v = problem.component("v")
    inlet = mesh.Boundaries("inlet")
    mean = Integrate(v[0], mesh, definedon=inlet) / Integrate(1.0, mesh, definedon=inlet)
    assert 0.5 * c.swim_speed < mean < c.swim_speed


def test_a_remeshed_run_follows_the_run_on_one_mesh():
    """Remeshing after every step (workbench.remesh) carries the body's motion, the flow
    and the force on the robot on as the run on the first mesh has them."""
    # 6 steps, the muscles ramping in; the softer stroke calibration moves the body more
    base = {**se.SCENE.coarse, "cycles": 0.125, "calibration": "stroke"}
    one = se.run(make_config(se.Config, {**base, "remesh_below": 0.0}))
    every = se.run(make_config(se.Config, {**base, "remesh_below": 1.0}))
    assert one.metadata["remeshes"] == 0 and every.metadata["remeshes"] == 5
    scale = np.abs(one.series["y_tail"]).max()
    assert scale > 1e-4  # the body moves
    # measured: markers within 1.2e-3 of the tail's excursion, the force within 1.7 %
    for key in ("y_A4", "y_tail", "x_tail"):
        a, b = one.series[key], every.series[key]
        assert np.abs(a - b).max() < 5e-3 * scale, key
    fa, fb = one.series["axial_force"], every.series["axial_force"]
    assert np.abs(fa - fb)[1:].max() < 0.04 * np.abs(fa).max()


# ------------------------------------------------------------- swimming speed
def _speeds(forces, **values):
    ctl = se.SpeedControl(make_config(se.Config, {"mode": "self_propelled", **values}))
    T = ctl.c.period
    for k, force in enumerate(forces, start=1):
        ctl.end_cycle(k * T, force(ctl.target))
    return [U for U, _ in ctl.history] + [ctl.target]


def test_the_self_propelled_speed_finds_the_zero_of_a_falling_force():
    # a drag line: forward force 0.3 N - 4 N s/m * U vanishes at 0.075 m/s
    speeds = _speeds([lambda U: 0.3 - 4.0 * U] * 8, swim_speed=0.028, speed_step=0.02)
    assert speeds[1] == pytest.approx(0.048)  # the first step: towards the net thrust
    assert speeds[-1] == pytest.approx(0.075, abs=1e-9)


def test_a_force_rising_with_the_speed_steps_towards_the_net_thrust():
    # a growing gait (the transient) makes the force rise with the speed: no secant step
    # backwards, the limited step in the direction of the net force instead
    rising = [lambda U, k=k: 0.5 + 0.2 * k for k in range(4)]
    speeds = _speeds(rising, swim_speed=0.028, speed_step=0.02)
    assert np.allclose(np.diff(speeds), 0.02)


def test_the_speed_control_replays_the_recorded_cycles_after_a_resume():
    # a run told its cycles one by one and one resumed at step 37 (told all at once)
    # hold the same history and set the same speed
    c = make_config(se.Config, {"mode": "self_propelled", "steps_per_cycle": 8})
    n = c.steps_per_cycle
    times = [k * c.time_step for k in range(6 * n + 1)]
    forces = [-(0.3 - 0.05 * (k // n)) * (1 + np.sin(k)) for k in range(6 * n + 1)]
    run, resumed = se.SpeedControl(c), se.SpeedControl(c)
    for step in range(1, 6 * n + 1):
        run.follow(times, forces, step, n)
        if step == 37:
            resumed.follow(times, forces, step, n)
            assert resumed.history == run.history and len(run.history) == 4
            assert resumed.at(times[step] + c.time_step) == run.at(times[step] + c.time_step)
    assert len(run.history) == 6


def test_an_imposed_speed_records_its_cycles_and_stays_imposed():
    # the imposed mode is told its cycles too (the record), and its speed never moves
    c = make_config(se.Config, {"mode": "imposed", "steps_per_cycle": 8, "swim_speed": 0.03})
    n = c.steps_per_cycle
    times = [k * c.time_step for k in range(3 * n + 1)]
    forces = [0.2 * np.sin(k) for k in range(3 * n + 1)]
    ctl = se.SpeedControl(c)
    for step in range(1, 3 * n + 1):
        ctl.follow(times, forces, step, n)
    assert len(ctl.history) == 3 and all(U == 0.03 for U, _ in ctl.history)
    assert ctl.at(times[-1]) == pytest.approx(0.03) and ctl.last_change == 0.0


@pytest.mark.slow
def test_an_imposed_run_in_water_goes_past_its_first_cycle():
    # the speed control is told every completed cycle in the imposed mode too (90 s)
    cfg = make_config(se.Config, {"cycles": 1.125, "steps_per_cycle": 8, "body_h": 0.005,
                                  "far_h": 0.04, "tank_length": 0.7, "head_distance": 0.1,
                                  "ramp_cycles": 1.0, "rise_fraction": 0.25,
                                  "remesh_below": 0.0})
    res = se.run(cfg)
    assert res.status == "succeeded" and res.series["time"][-1] > cfg.period
    assert np.allclose(res.series["swim_speed"][-2:], cfg.swim_speed)
    assert math.isfinite(res.quantities["mean_axial_force"])


def test_the_speed_spread_is_over_the_cycles_after_the_discarded_ones():
    c = make_config(se.Config, {"mode": "self_propelled", "swim_speed": 0.03})
    ctl = se.SpeedControl(c)
    for k, force in enumerate([0.4, -0.2, 0.3, -0.1, 0.2], start=1):  # a scattering force
        ctl.end_cycle(k * c.period, force)
    speeds = [U for U, _ in ctl.history]
    assert len(set(speeds)) > 2
    assert ctl.spread(2) == pytest.approx(np.std(speeds[2:]))
    assert ctl.spread(4) is None  # one cycle left: no spread
    imposed = se.SpeedControl(make_config(se.Config, {"mode": "imposed"}))
    for k in range(1, 5):
        imposed.end_cycle(k * c.period, 0.1)
    assert imposed.spread(1) is None
