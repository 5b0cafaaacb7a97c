"""Remeshing in the current configuration: geometry, point location, transfer, and a
solid that continues from a remeshed state as if it had never been remeshed."""

import numpy as np
import pytest
from netgen.occ import Circle, Glue, MoveTo, OCCGeometry, Rectangle, X
from ngsolve import (
    L2,
    VOL,
    CoefficientFunction,
    Det,
    Grad,
    GridFunction,
    Id,
    Integrate,
    MatrixValued,
    Mesh,
    VectorH1,
    sin,
    x,
    y,
)

from workbench import remesh as rm
from workbench.materials import NeoHooke, Predeformed
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import SolidModel
from workbench.timestepping import SolveLog, solve_steady


def _channel_with_body(h=0.05):
    """A channel with a rounded bar inside: regions fluid, solid; boundaries wall, interface."""
    box = MoveTo(0, 0).Rectangle(1, 0.4).Face()
    box.edges.name = "wall"
    body = MoveTo(0.2, 0.15).Rectangle(0.4, 0.1).Face() + Circle((0.6, 0.2), 0.05).Face()
    body.faces.name = "solid"
    body.edges.name = "interface"
    water = box - body
    water.faces.name = "fluid"
    mesh = Mesh(OCCGeometry(Glue([water, body]), dim=2).GenerateMesh(maxh=h))
    mesh.Curve(2)
    return mesh


def _smooth_displacement(mesh):
    """A smooth displacement that vanishes on the channel walls (up to 35 mm)."""
    d = GridFunction(VectorH1(mesh, order=2))
    bump = 20 * x * (1 - x) * y * (0.4 - y)
    d.Set(CoefficientFunction((0.02 * sin(3 * y) * bump, 0.05 * sin(3 * x) * bump)))
    return d


def test_locate_finds_the_material_points_of_current_positions():
    mesh = _channel_with_body()
    d = _smooth_displacement(mesh)
    rng = np.random.default_rng(1)
    ref = np.column_stack([rng.uniform(0.02, 0.98, 200), rng.uniform(0.02, 0.38, 200)])
    mp = mesh(ref[:, 0], ref[:, 1])
    current = np.asarray(rm.current_position(d)(mp)).reshape(-1, 2)
    found, outside = rm.locate(mesh, d, current)
    back = np.asarray(CoefficientFunction((x, y))(found)).reshape(-1, 2)
    assert outside == 0
    assert np.abs(back - ref).max() < 1e-10


def test_remeshed_geometry_keeps_regions_names_and_areas():
    mesh = _channel_with_body()
    d = _smooth_displacement(mesh)
    new = rm.remesh(mesh, d, 2, {"fluid": 0.05, "solid": 0.02})
    assert set(new.GetMaterials()) == {"fluid", "solid"}
    assert set(new.GetBoundaries()) == {"wall", "interface"}
    J = Det(Id(2) + Grad(d))
    for region in ("fluid", "solid"):
        now = Integrate(J, mesh, definedon=mesh.Materials(region))
        area = Integrate(1.0, new, definedon=new.Materials(region))
        # the curves through each old edge's current ends and midpoint: measured 1e-5
        assert area == pytest.approx(now, rel=5e-5), region


def test_transfer_projects_a_field_of_the_old_mesh_onto_the_new_one():
    mesh = _channel_with_body()
    d = _smooth_displacement(mesh)
    new = rm.remesh(mesh, d, 2, {"fluid": 0.05, "solid": 0.02})
    transfer = rm.StateTransfer(mesh, d, new, order=4)
    f_old = CoefficientFunction((sin(5 * x) * y, x * x))  # in the old mesh's coordinates
    g = GridFunction(VectorH1(new, order=2))
    transfer.project(transfer.values(f_old), g)
    # the same field written in the new coordinates: f(X(Y)), X(Y) from the located points
    at_points = np.asarray(g(new.MapToAllElements(transfer.rules, VOL))).reshape(-1, 2)
    assert np.abs(at_points - transfer.values(f_old)).max() < 5e-4  # projection error


SOFT = NeoHooke.from_young(1e4, 0.3, rho=1.0)


def _beam_mesh():
    r = Rectangle(1.0, 0.1).Face()
    r.faces.name = "beam"
    r.edges.Min(X).name = "clamp"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=0.05))
    mesh.Curve(2)
    return mesh


def _sagging(mesh, g, material):
    solid = SolidModel({"beam": material}, body_force=(0.0, -g))
    bcs = BoundaryConditions(displacement_dirichlet="clamp")
    problem = MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, steady=True)
    solve_steady(problem, SolveLog(), grow=True)
    return problem


def test_a_remeshed_solid_continues_from_its_deformed_state():
    """Half the weight, remesh the bent beam, the full weight on the new mesh with the
    predeformed material: the same equilibrium as the full weight at once."""
    mesh = _beam_mesh()
    tip = (1.0, 0.05)
    whole = _sagging(mesh, 40.0, SOFT)
    tip_whole = np.array(rm.current_position(whole.component("d"))(mesh(*tip)))

    half = _sagging(mesh, 20.0, SOFT)
    d = half.component("d")
    new = rm.remesh(mesh, d, 2, {"beam": 0.05})
    transfer = rm.StateTransfer(mesh, d, new, order=4)
    F_ref = GridFunction(MatrixValued(L2(new, order=2), dim=2))
    transfer.reference_gradient(F_ref, "beam")
    tip_now = np.array(rm.current_position(d)(mesh(*tip)))  # the tip on the new mesh

    again = _sagging(new, 40.0, Predeformed(SOFT, F_ref))
    tip_again = np.array(rm.current_position(again.component("d"))(new(*tip_now)))
    sag = abs(tip_whole[1] - tip[1])
    assert sag > 0.4  # a large deflection: the tip turns by about 60 degrees
    # measured 6.9e-5 of the sag (5.6e-5 at h = 0.0125); the direct solve's own mesh
    # error at this h is 1.0e-2 of the sag.  The carried-over state is not an exact
    # equilibrium on the new mesh: the stress singularities at the clamp's corners are
    # projected, not reproduced.
    assert np.abs(tip_again - tip_whole).max() < 1e-3 * sag


def _remesh_beam_after(at: int, beam, then):
    """A TimeLoop remesh hook: after step ``at`` the beam is remeshed (h = 0.05), its new
    problem built by ``beam(mesh, material)`` with the stress-free state and the state
    carried over, and ``then(old, new, d)`` called (d the old displacement)."""
    def remesh(problem, step, t):
        if step != at:
            return None
        d = problem.component("d")
        new_mesh = rm.remesh(problem.mesh, d, 2, {"beam": 0.05})
        transfer = rm.StateTransfer(problem.mesh, d, new_mesh, 4)
        new = beam(new_mesh, Predeformed(SOFT, transfer.reference_gradient_field("beam", 2)))
        transfer.carry_over(problem, new)
        then(problem, new, d)
        return new
    return remesh


def test_a_time_loop_goes_on_with_the_remeshed_problem():
    """A swinging beam, remeshed after its second step (TimeLoop's remesh hook): the tip
    follows the run on one mesh, with velocity and stress-free state carried over."""
    from workbench.timestepping import TimeLoop

    def beam(mesh, material):
        solid = SolidModel({"beam": material}, body_force=(0.0, -40.0))
        bcs = BoundaryConditions(displacement_dirichlet="clamp", velocity_dirichlet="clamp")
        return MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs)

    tip = (1.0, 0.05)
    mesh = _beam_mesh()
    one = beam(mesh, SOFT)
    TimeLoop(dt=0.02, t_end=0.2, scheme="implicit_euler").run(one, lambda s, t: None)
    tip_one = np.array(rm.current_position(one.component("d"))(mesh(*tip)))

    followed = rm.MaterialPoints(mesh, [tip])

    remesh = _remesh_beam_after(2, beam, lambda old, new, d: followed.move(d, new.mesh))
    loop = TimeLoop(dt=0.02, t_end=0.2, scheme="implicit_euler")
    last = loop.run(beam(mesh, SOFT), lambda s, t: None, remesh=remesh)
    assert last.mesh is not mesh and loop.log.remeshes == 1
    assert last.time.Get() == pytest.approx(0.2)
    tip_re = followed.X0[0] + followed.displacement(last.component("d"))[0]
    swing = np.abs(tip_one - np.array(tip)).max()
    assert swing > 0.1
    assert np.abs(tip_re - tip_one).max() < 2e-4 * swing  # measured 2.6e-5 of 0.63 m


def test_a_free_bodys_holding_multipliers_are_carried_over():
    """A free beam held by its mean motion under its weight, remeshed after two steps: the
    multipliers (its holding force) carry over, and the steps on the new mesh hold the
    same weight."""
    from ngsolve import CoefficientFunction, Integrate

    from workbench.timestepping import TimeLoop

    def beam(mesh, material):
        solid = SolidModel({"beam": material}, body_force=(0.0, -40.0))
        return MonolithicProblem(mesh, order=2, solid=solid,
                                 bcs=BoundaryConditions(rigid_motion="beam"))

    mesh = _beam_mesh()
    weight = SOFT.rho * 40.0 * Integrate(CoefficientFunction(1.0), mesh)
    carried = []

    remesh = _remesh_beam_after(2, beam, lambda old, new, d: carried.append(
        (old.component("r").vec.FV().NumPy().copy(), new.component("r").vec.FV().NumPy().copy())))
    loop = TimeLoop(dt=0.02, t_end=0.1, scheme="implicit_euler")
    last = loop.run(beam(mesh, SOFT), lambda s, t: None, remesh=remesh)
    assert loop.log.remeshes == 1
    old_r, new_r = carried[0]
    assert old_r[1] == pytest.approx(weight, rel=1e-8)
    assert np.array_equal(new_r, old_r)
    assert last.component("r").vec.FV().NumPy()[1] == pytest.approx(weight, rel=1e-6)


def test_a_non_finite_old_state_is_a_typed_failure():
    from ngsolve import log

    from workbench.errors import RemeshFailed

    mesh = _channel_with_body()
    d = _smooth_displacement(mesh)
    new = rm.remesh(mesh, d, 2, {"fluid": 0.05, "solid": 0.02})
    transfer = rm.StateTransfer(mesh, d, new, order=4)
    with pytest.raises(RemeshFailed, match="non-finite"):
        transfer.values(log(x - 2.0))  # NaN everywhere
