"""TimeLoop's step halving: a step whose Newton solve diverges is retried in halves."""

from __future__ import annotations

import math

import pytest
from netgen.occ import OCCGeometry, Rectangle, X
from ngsolve import Mesh

from workbench.errors import InputError, NewtonDivergence
from workbench.materials import NeoHooke
from workbench.newton import NewtonSettings
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import SolidModel
from workbench.timestepping import TimeLoop


def _beam(max_iterations: int, **newton):
    r = Rectangle(1.0, 0.1).Face()
    r.edges.Min(X).name = "clamp"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=0.05))
    mesh.Curve(2)

    def gravity(t):  # switched on over the first 0.05 s
        from ngsolve import CF, IfPos

        return CF((0.0, -40.0 * IfPos(t - 0.05, 1.0, t / 0.05)))

    solid = SolidModel({"default": NeoHooke.from_young(1e4, 0.3, rho=1.0)},
                       body_force=gravity)
    bcs = BoundaryConditions(displacement_dirichlet="clamp", velocity_dirichlet="clamp")
    return MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs,
                             newton=NewtonSettings(max_iterations=max_iterations, **newton))


def test_a_diverging_step_is_retried_in_halves():
    # six Newton iterations do not carry the beam through a step of 0.05 s; 0.025 s do
    with pytest.raises(NewtonDivergence):
        TimeLoop(dt=0.05, t_end=0.05, scheme="implicit_euler").run(_beam(6), lambda s, t: None)
    problem = _beam(6)
    rows = []
    loop = TimeLoop(dt=0.05, t_end=0.05, scheme="implicit_euler", max_halvings=1)
    loop.run(problem, lambda s, t: rows.append(t))
    assert rows == pytest.approx([0.05])  # recorded at the full steps only
    assert loop.log.substeps == 2
    assert loop.log.failed_steps == 1
    assert loop.log.failed_iterations == 6  # the failed attempt's work is counted too
    assert problem.time.Get() == pytest.approx(0.05)
    # the same state as two steps of 0.025 s: the failed attempt left nothing behind
    fine = _beam(6)
    TimeLoop(dt=0.025, t_end=0.05, scheme="implicit_euler").run(fine, lambda s, t: None)
    tip = problem.mesh(1.0, 0.05)
    uy, uy_fine = problem.component("d")(tip)[1], fine.component("d")(tip)[1]
    assert uy < -0.01
    assert uy == pytest.approx(uy_fine, rel=1e-6)


def test_the_shorter_sub_step_is_kept_and_grows_back():
    # seven iterations fail a 0.1 s step while the gravity ramps in (the first two
    # steps) and carry it later: the halved sub-step is kept into the next step instead
    # of paying a failed full step first, and full steps return once halves converge
    problem = _beam(7)
    rows = []
    loop = TimeLoop(dt=0.1, t_end=0.4, scheme="implicit_euler", max_halvings=3)
    loop.run(problem, lambda s, t: rows.append((t, loop.log.substeps, loop.log.failed_steps)))
    times, substeps, failed = zip(*rows, strict=True)
    assert times == pytest.approx([0.1, 0.2, 0.3, 0.4])  # every full step met exactly
    assert substeps == (2, 4, 6, 6)  # halves for three steps, then the full step again
    assert failed == (1, 2, 2, 2)  # the grown step failed once; its retry waited longer
    assert problem.time.Get() == pytest.approx(0.4)


def test_a_monitor_sees_the_states_inside_a_halved_step():
    seen = []
    loop = TimeLoop(dt=0.1, t_end=0.2, scheme="implicit_euler", max_halvings=3)
    loop.run(_beam(7), lambda s, t: None, check=lambda step, t: seen.append((step, t)))
    steps, times = zip(*seen, strict=True)
    assert steps == (1, 2) and times == pytest.approx([0.05, 0.15])  # the halves' midpoints


def test_a_static_equilibrium_is_an_equilibrium_of_the_time_step():
    # the static solve (stress and load only) and the time step (stress beside mass and
    # kinematic terms) integrate the stress with one quadrature order, so a run that
    # starts from its static state starts at rest
    from ngsolve import CF

    from workbench.timestepping import SolveLog, solve_steady

    r = Rectangle(1.0, 0.1).Face()
    r.edges.Min(X).name = "clamp"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=0.05))
    mesh.Curve(2)
    solid = SolidModel({"default": NeoHooke.from_young(1e4, 0.3, rho=1.0)},
                       body_force=lambda t: CF((0.0, -40.0)))
    bcs = BoundaryConditions(displacement_dirichlet="clamp", velocity_dirichlet="clamp")
    tight = NewtonSettings(rtol=1e-12, atol=0.0)
    static = MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, steady=True,
                               newton=tight)
    solve_steady(static, SolveLog())
    assert static.component("d")(mesh(1.0, 0.05))[1] < -0.05  # a large deflection

    step = MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, newton=tight)
    step.begin_step(1e-3, 1e-3, 1.0)
    load = step.newton.residual_norm()  # at rest, undeformed: the weight alone
    step.component("d").vec.data = static.component("d").vec
    step.component("d", old=True).vec.data = static.component("d").vec
    step.b.Assemble()
    assert step.newton.residual_norm() < 1e-9 * load


def test_load_continuation_predictor_saves_newton_iterations_not_accuracy():
    """CSM1 nearly incompressible (nu = 0.4999): the load is halved four times; the secant
    predictor reaches the same equilibrium in fewer iterations."""
    import numpy as np

    from models import turek_hron as th
    from workbench.params import make_config
    from workbench.timestepping import SolveLog, solve_steady

    config = make_config(th.Config, {"case": "CSM1", "order": 2, "nu_s": 0.4999})
    runs = {}
    for predict in (False, True):
        _, problem = th.build(config)
        log = SolveLog()
        solve_steady(problem, log, predict=predict)
        runs[predict] = (log, np.array(problem.gfu.vec))
    (plain, x_plain), (predicted, x_predicted) = runs[False], runs[True]
    assert plain.load_splits > 0 and predicted.load_splits > 0  # a continuation did happen
    assert predicted.newton_iterations < plain.newton_iterations
    # the same equilibrium to the nearly incompressible solve's round-off (1.6e-8 measured)
    assert np.max(np.abs(x_predicted - x_plain)) < 1e-6 * np.max(np.abs(x_plain))


def test_load_continuation_from_a_first_increment_reaches_the_same_equilibrium():
    """CSM1 nearly incompressible: starting at a sixteenth of the load and doubling after
    easy increments needs no failed solve and ends where the halving continuation does."""
    import numpy as np

    from models import turek_hron as th
    from workbench.params import make_config
    from workbench.timestepping import SolveLog, solve_steady

    config = make_config(th.Config, {"case": "CSM1", "order": 2, "nu_s": 0.4999})
    runs = {}
    for first in (1.0, 1.0 / 16):
        _, problem = th.build(config)
        log = SolveLog()
        solve_steady(problem, log, grow=True, first_increment=first)
        runs[first] = (log, np.array(problem.gfu.vec))
    (halved, x_halved), (started, x_started) = runs[1.0], runs[1.0 / 16]
    assert halved.load_splits > 0 and started.load_splits == 0
    assert halved.failed_iterations > 0 and started.failed_iterations == 0
    assert np.max(np.abs(x_started - x_halved)) < 1e-6 * np.max(np.abs(x_halved))


def _logging(solve, residuals: list):
    """``solve`` that appends each solve's residual history to ``residuals``."""
    def logged(**kw):
        stats = solve(**kw)
        residuals.append(stats.residuals)
        return stats
    return logged


def test_looser_intermediate_increments_reach_the_same_equilibrium():
    """A continuation whose increments short of the load are solved to 1e-6 (the last to
    rtol) takes fewer Newton iterations to the same equilibrium (the pneunet gravity step's
    GRAVITY_INCREMENT_RTOL)."""
    import numpy as np

    from models import turek_hron as th
    from workbench.params import make_config
    from workbench.timestepping import SolveLog, solve_steady

    config = make_config(th.Config, {"case": "CSM1", "order": 2})
    runs = {}
    for increment_rtol in (None, 1e-6):
        _, problem = th.build(config)
        log = SolveLog()
        residuals = []
        problem.newton.solve = _logging(problem.newton.solve, residuals)
        solve_steady(problem, log, grow=True, first_increment=1.0 / 8,
                     increment_rtol=increment_rtol)
        runs[increment_rtol] = (log, np.array(problem.gfu.vec), residuals)
    (tight, x_tight, _), (loose, x_loose, histories) = runs[None], runs[1e-6]
    assert len(histories) > 2  # several increments
    for history in histories[:-1]:
        assert history[-1] <= 1e-6 * history[0] < history[-2]
    assert histories[-1][-1] <= 1e-8 * histories[-1][0]
    assert loose.newton_iterations < tight.newton_iterations
    assert np.max(np.abs(x_loose - x_tight)) < 1e-6 * np.max(np.abs(x_tight))


def test_steady_solid_residual_and_jacobian_from_the_energy_match_the_stress_power():
    """A steady solid-only problem assembles its elastic terms as the energy's variation;
    they are the stress power P(F) : grad z and its linearisation, to round-off."""
    import numpy as np
    from ngsolve import CF, BilinearForm, dx, x, y

    from workbench.materials import Yeoh
    from workbench.problem import integration_rules
    from workbench.solid import stress_power

    r = Rectangle(1.0, 0.1).Face()
    r.edges.Min(X).name = "clamp"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=0.05))
    mat = Yeoh(1e4, 2e3, 100.0, kappa=1e6, rho=1.0)
    problem = MonolithicProblem(mesh, order=2, solid=SolidModel({"default": mat}),
                                bcs=BoundaryConditions(displacement_dirichlet="clamp"),
                                steady=True)
    d = problem.component("d")
    d.Set(CF((0.05 * x * y, 0.1 * x * x)))
    u, z = problem.X.TrialFunction()[0], problem.X.TestFunction()[0]
    direct = BilinearForm(problem.X)
    direct += stress_power(mat, u, z) * dx(intrules=integration_rules(2, problem.intorder))
    vec = problem.gfu.vec
    r_energy, r_direct = vec.CreateVector(), vec.CreateVector()
    problem.a.Apply(vec, r_energy)
    direct.Apply(vec, r_direct)
    r_energy, r_direct = np.array(r_energy), np.array(r_direct)
    assert np.linalg.norm(r_energy - r_direct) < 1e-12 * np.linalg.norm(r_direct)
    problem.a.AssembleLinearization(vec)
    direct.AssembleLinearization(vec)
    a, b = (np.array(m.mat.AsVector()) for m in (problem.a, direct))
    assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))


def test_swapped_solid_rows_give_the_same_motion():
    """A solid-only run tests its momentum with d's test function (the elastic term then
    assembles from the energy): the same trajectory as the momentum tested with v's."""
    import numpy as np

    class Unswapped(MonolithicProblem):
        def _solid_rows_swapped(self) -> bool:
            return False

    runs = []
    for cls in (MonolithicProblem, Unswapped):
        problem = _beam(25)
        if cls is Unswapped:
            problem = Unswapped(problem.mesh, order=2, solid=problem.solid, bcs=problem.bcs)
        assert problem.solid_rows_swapped == (cls is MonolithicProblem)
        tips = []

        def record(step, t, p=problem, tips=tips):
            tips.append(p.component("d")(p.mesh(1.0, 0.05))[1])

        TimeLoop(dt=0.01, t_end=0.1, scheme="crank_nicolson").run(problem, record)
        runs.append((np.array(tips), np.array(problem.gfu.vec)))
    (tips, x), (tips_ref, x_ref) = runs
    assert tips_ref[-1] < -1e-3  # the beam has moved
    assert np.max(np.abs(tips - tips_ref)) < 1e-9 * np.max(np.abs(tips_ref))
    assert np.max(np.abs(x - x_ref)) < 1e-8 * np.max(np.abs(x_ref))


def _stop_inside_step_2(loop, problem) -> dict:
    """Run ``loop`` on ``problem`` and stop it after its first converged sub-step inside
    step 2: the problem's state, the controller's and the time there."""
    from workbench.checkpoint import problem_state

    saved = {}

    def stop(step, t):
        if step == 2:
            saved.update(problem=problem_state(problem), loop=loop.controller_state(), t=t)
            raise KeyboardInterrupt

    loop.on_substep = stop
    with pytest.raises(KeyboardInterrupt):
        loop.run(problem, lambda s, t: None)
    return saved


def test_a_run_resumed_inside_a_halved_step_ends_where_the_whole_run_ends():
    # the beam of the test above halves its first steps; stop it after the first
    # converged half of step 2, load that state into a fresh problem and go on
    from workbench.checkpoint import restore_problem_state

    whole = _beam(7)
    TimeLoop(dt=0.1, t_end=0.4, scheme="implicit_euler", max_halvings=3).run(
        whole, lambda s, t: None)
    first = _beam(7)
    loop = TimeLoop(dt=0.1, t_end=0.4, scheme="implicit_euler", max_halvings=3)
    saved = _stop_inside_step_2(loop, first)
    assert 0.1 < saved["t"] < 0.2 and saved["loop"]["done"] > 0
    resumed = _beam(7)
    restore_problem_state(resumed, saved["problem"])
    again = TimeLoop(dt=0.1, t_end=0.4, scheme="implicit_euler", max_halvings=3)
    again.set_controller_state(saved["loop"])
    rows = []
    again.run(resumed, lambda s, t: rows.append((s, t)), first_step=2)
    assert [s for s, _ in rows] == [2, 3, 4]
    assert [t for _, t in rows] == pytest.approx([0.2, 0.3, 0.4])
    tip = whole.mesh(1.0, 0.05)
    uy, uy_resumed = whole.component("d")(tip)[1], resumed.component("d")(tip)[1]
    assert uy < -0.01
    assert abs(uy_resumed - uy) < 1e-9 * abs(uy)


def test_a_start_without_a_finite_residual_falls_back_to_the_last_level():
    # an extrapolated start that folds the mesh has no residual: the step is solved
    # from the last level instead, and ends where a step from there ends
    import math

    problem = _beam(20)
    loop = TimeLoop(dt=0.02, t_end=0.04, scheme="implicit_euler")
    loop.run(problem, lambda s, t: None)
    reference = problem.save_state()
    problem.begin_step(0.06, 0.02, 1.0)
    assert problem._extrapolating
    problem.gfu.vec.FV().NumPy()[:] = math.nan
    stats = problem.solve_current(step=3)
    assert stats.iterations > 0
    tip = problem.mesh(1.0, 0.05)
    uy = problem.component("d")(tip)[1]
    problem.restore_state(reference)
    problem.begin_step(0.06, 0.02, 1.0, extrapolate=False)
    problem.solve_current(step=3)
    assert uy == pytest.approx(problem.component("d")(tip)[1], rel=1e-6)
    assert uy < -1e-3


@pytest.mark.parametrize("reference", ["start", "last_level"])
def test_the_step_tolerance_refers_to_the_start_or_to_the_last_level(reference):
    # the swinging beam's extrapolated start has far more residual than its last level
    # at the new time; step_rtol relative to the last level ends the step that much lower
    problem = _beam(25, step_reference=reference)
    TimeLoop(dt=0.02, t_end=0.04, scheme="implicit_euler").run(problem, lambda s, t: None)
    keep = problem.save_state()
    problem.begin_step(0.06, 0.02, 1.0, extrapolate=False)
    last_level = problem.newton.residual_norm()
    problem.restore_state(keep)
    problem.begin_step(0.06, 0.02, 1.0)
    stats = problem.solve_current(step=3)
    start = stats.residuals[0]
    assert start > 5 * last_level  # the extrapolation is the poorer start here
    rtol = problem.newton.settings.step_rtol
    if reference == "last_level":
        assert problem.step_reference == pytest.approx(last_level, rel=1e-12)
        assert stats.residuals[-1] <= rtol * last_level
    else:
        assert stats.residuals[-2] > rtol * start >= stats.residuals[-1]
        assert problem.step_reference is None


def _smooth_beam():
    """The beam under gravity switched on smoothly, (1 - cos) / 2 over 0.2 s."""
    import math

    from ngsolve import CF, IfPos, cos

    r = Rectangle(1.0, 0.1).Face()
    r.edges.Min(X).name = "clamp"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=0.05))
    mesh.Curve(2)

    def gravity(t):
        return CF((0.0, -40.0 * IfPos(t - 0.2, 1.0, 0.5 * (1 - cos(math.pi * t / 0.2)))))

    solid = SolidModel({"default": NeoHooke.from_young(1e4, 0.3, rho=1.0)},
                       body_force=gravity)
    bcs = BoundaryConditions(displacement_dirichlet="clamp", velocity_dirichlet="clamp")
    return MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs,
                             newton=NewtonSettings(max_iterations=25))


def test_extrapolation_weights_reproduce_a_quadratic():
    from workbench.timestepping import extrapolation_weights

    times, t_new = [0.0, 0.1, 0.3], 0.5  # uneven steps, as after a change of sub-step
    w = extrapolation_weights(times, t_new)
    assert sum(w) == pytest.approx(1.0)
    def q(t):
        return 1 + 2 * t - 3 * t**2

    assert sum(wi * q(t) for wi, t in zip(w, times, strict=True)) == pytest.approx(q(t_new))


def test_error_control_converges_with_the_tolerance_and_records_on_the_grid():
    def tip(loop, problem, rows=None):
        loop.run(problem, lambda s, t: rows.append(t) if rows is not None else None)
        return problem.component("d")(problem.mesh(1.0, 0.05))[1]

    ref = tip(TimeLoop(dt=0.000625, t_end=0.4), _smooth_beam())
    errors, work = [], []
    for tol in (1e-2, 1e-3, 1e-4):
        rows = []
        loop = TimeLoop(dt=0.04, t_end=0.4, max_halvings=6, tolerance=tol)
        errors.append(abs(tip(loop, _smooth_beam(), rows) - ref) / abs(ref))
        work.append(loop.log.substeps)
        assert rows == pytest.approx([0.04 * k for k in range(1, 11)])  # the grid of dt
        assert loop.log.error_estimate_max > 0
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 5e-3
    assert work[0] < work[1] < work[2]  # the tighter tolerance takes shorter steps
    # per-step control of a second-order scheme: the global error falls as tol^(2/3)
    # (measured 0.63 over the two decades, 0.47 and 0.78 over each)
    rate = math.log10(errors[0] / errors[2]) / 2
    assert 0.55 < rate < 0.8, rate
    # the same run without the tolerance: 0.04 s steps throughout, ten times the error
    fixed = abs(tip(TimeLoop(dt=0.04, t_end=0.4), _smooth_beam()) - ref) / abs(ref)
    assert fixed > 10 * errors[2]


def test_a_step_started_from_the_last_level_ends_where_the_extrapolated_one_does():
    tips, iterations = [], []
    for start in ("extrapolated", "last_level"):
        problem = _beam(25, start=start, step_rtol=1e-10)
        loop = TimeLoop(dt=0.02, t_end=0.2, scheme="crank_nicolson")
        loop.run(problem, lambda s, t: None)
        tips.append(problem.component("d")(problem.mesh(1.0, 0.05))[1])
        iterations.append(loop.log.newton_iterations)
    assert tips[1] == pytest.approx(tips[0], rel=1e-7)
    assert iterations[1] != iterations[0]  # another start: another iteration path
    with pytest.raises(InputError):
        NewtonSettings(start="midway")


def _lengths(loop, problem):
    """Run ``loop``; the (start, length) of every accepted step."""
    ends = [problem.time.Get()]
    loop.run(problem, lambda s, t: ends.append(t), check=lambda s, t: ends.append(t))
    return [(a, b - a) for a, b in zip(ends, ends[1:], strict=False)]


def test_the_controller_meets_the_grid_and_the_events_exactly():
    # an event inside a recording interval, off every power-of-two subdivision of it
    events = (0.0137, 0.05)
    steps = _lengths(TimeLoop(dt=0.02, t_end=0.08, scheme="implicit_euler",
                              tolerance=1e-3, events=events), _beam(25))
    ends = [a + h for a, h in steps]
    for must in events + (0.02, 0.04, 0.06, 0.08):
        assert min(abs(e - must) for e in ends) < 1e-14, must
    assert max(h for _, h in steps) <= 0.02 * (1 + 1e-12)
    assert len({round(h, 12) for _, h in steps}) > 2  # the length varied


def test_the_controller_rejects_and_grows_again():
    # from rest under a rising load the first (unestimated) step, dt / 16, is far too
    # long for the relative tolerance: the next ones are rejected and cut; as the motion
    # grows, the same error is a smaller part of it and the step grows back
    loop = TimeLoop(dt=0.05, t_end=0.3, scheme="implicit_euler", tolerance=3e-3)
    steps = _lengths(loop, _beam(25))
    lengths = [h for _, h in steps]
    assert loop.log.rejected_steps >= 1 and loop.log.tolerance_exceeded == 0
    assert min(lengths) < lengths[0] / 4  # cut
    assert min(lengths[-5:]) > 10 * min(lengths)  # and grown again
    assert loop.log.accepted_steps == len(steps)
    assert steps[-1][0] + steps[-1][1] == pytest.approx(0.3, abs=1e-14)


def test_a_controlled_run_resumed_inside_a_step_goes_on_with_its_controller():
    from workbench.checkpoint import restore_problem_state

    def loop(**kw):
        return TimeLoop(dt=0.1, t_end=0.3, scheme="implicit_euler", tolerance=1e-3, **kw)

    whole = _beam(25)
    loop().run(whole, lambda s, t: None)
    saved = _stop_inside_step_2(loop(), _beam(25))
    assert 0.1 < saved["t"] < 0.2 and saved["loop"]["position"] == saved["t"]
    assert 0 < saved["loop"]["length"] <= 0.1
    resumed = _beam(25)
    restore_problem_state(resumed, saved["problem"])
    again = loop()
    again.set_controller_state(saved["loop"])
    rows = []
    again.run(resumed, lambda s, t: rows.append((s, t)), first_step=2)
    assert [s for s, _ in rows] == [2, 3]
    assert [t for _, t in rows] == pytest.approx([0.2, 0.3], abs=1e-12)
    tip = whole.mesh(1.0, 0.05)
    uy, uy_resumed = whole.component("d")(tip)[1], resumed.component("d")(tip)[1]
    assert uy < -0.01
    assert abs(uy_resumed - uy) < 1e-2 * abs(uy)  # its own steps, within the tolerance's error


def test_the_state_test_ends_later_steps_early_and_within_its_tolerance():
    # a residual tolerance far below need: the state test ends the steps, not it
    tips, iterations = {}, {}
    for state_rtol in (0.0, 1e-3):
        problem = _beam(25, step_rtol=1e-12, state_rtol=state_rtol)
        loop = TimeLoop(dt=0.01, t_end=0.1, scheme="implicit_euler")
        loop.run(problem, lambda s, t: None)
        tips[state_rtol] = problem.component("d")(problem.mesh(1.0, 0.05))[1]
        iterations[state_rtol] = loop.log.newton_iterations
    assert tips[0.0] < -0.01
    assert iterations[1e-3] < iterations[0.0]
    # each step's error is below 1e-3 of its change: the tip to well within 1e-3 of itself
    assert tips[1e-3] == pytest.approx(tips[0.0], rel=1e-3)
    assert tips[1e-3] != tips[0.0]
