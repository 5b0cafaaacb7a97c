"""TimeLoop's step halving: a step whose Newton solve diverges is retried in halves."""

from __future__ import annotations

import pytest
from netgen.occ import OCCGeometry, Rectangle, X
from ngsolve import Mesh

from workbench.errors import NewtonDivergence
from workbench.materials import NeoHooke
from workbench.newton import NewtonSettings
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import SolidModel
from workbench.timestepping import TimeLoop


def _beam(max_iterations: int):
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
                             newton=NewtonSettings(max_iterations=max_iterations))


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
    assert problem.time.Get() == pytest.approx(0.05)
    # the same state as two steps of 0.025 s: the failed attempt left nothing behind
    fine = _beam(6)
    TimeLoop(dt=0.025, t_end=0.05, scheme="implicit_euler").run(fine, lambda s, t: None)
    tip = problem.mesh(1.0, 0.05)
    uy, uy_fine = problem.component("d")(tip)[1], fine.component("d")(tip)[1]
    assert uy < -0.01
    assert uy == pytest.approx(uy_fine, rel=1e-6)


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
