"""Contact in the core: the gap monitor and penalty contact, on two fingers pressed together.

Two fingers stand on a clamped base with a unit gap between them; a follower
pressure on their outer faces bends them towards each other far enough to
cross (about 0.7 each in linear theory).  Without contact the gap monitor
sees them interpenetrate and :class:`ContactRequired` names the pair; with
penalty contact they touch and stop, the residual penetration being the
contact pressure over the penalty.
"""

from __future__ import annotations

import pytest
from netgen.occ import Glue, MoveTo, OCCGeometry, Y
from ngsolve import CF, Mesh

from workbench.contact import GapMonitor
from workbench.errors import ContactRequired
from workbench.materials import NeoHooke
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import PenaltyContact, SolidModel
from workbench.timestepping import SolveLog, solve_steady

P = 0.03
E = 1.0


def _fingers():
    base = MoveTo(0, 0).Rectangle(3, 1).Face()
    left = MoveTo(0, 1).Rectangle(1, 2).Face()
    right = MoveTo(2, 1).Rectangle(1, 2).Face()
    shape = Glue([base, left, right])
    shape.faces.name = "solid"
    for e in shape.edges:
        (x0, y0, _), (x1, y1, _) = e.bounding_box
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        if abs(x1 - x0) < 1e-6 and cy > 1:
            e.name = {0: "push_left", 1: "gap_a", 2: "gap_b", 3: "push_right"}.get(
                round(cx), "other")
        elif abs(y1 - y0) < 1e-6 and abs(cy) < 1e-6:
            e.name = "clamp"
    mesh = Mesh(OCCGeometry(shape, dim=2).GenerateMesh(maxh=0.35))
    mesh.Curve(2)
    return mesh


def _solve(contact: bool):
    mesh = _fingers()
    pairs = (PenaltyContact("gap_a", "gap_b", stiffness=20 * E / 0.35,
                            search_distance=1.5),) if contact else ()
    solid = SolidModel({"solid": NeoHooke.from_young(E, 0.3)},
                       pressure={"push_left|push_right": lambda t: CF(P)}, contact=pairs)
    bcs = BoundaryConditions(displacement_dirichlet="clamp")
    problem = MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, steady=True)
    solve_steady(problem, SolveLog(), max_splits=6)
    return mesh, problem, GapMonitor(mesh, {"fingers": ("gap_a", "gap_b")}, "solid")


def test_gap_monitor_reports_interpenetration_without_contact():
    mesh, problem, gaps = _solve(contact=False)
    assert gaps.smallest(None).gap == pytest.approx(1.0, abs=1e-6)
    d = problem.component("d")
    assert gaps.smallest(d).gap < -0.1  # the fingers passed through each other
    with pytest.raises(ContactRequired) as info:
        gaps.check(d, time=0.5, step=3)
    err = info.value
    assert err.details["pair"] == "fingers" and err.details["gap"] < -0.1
    assert err.time == 0.5 and err.step == 3


def test_penalty_contact_stops_the_fingers_at_touching():
    mesh, problem, gaps = _solve(contact=True)
    g = gaps.smallest(problem.component("d")).gap
    # touching: penetration of the order contact pressure / penalty, far less than the
    # element size, and certainly no crossing
    assert -0.05 < g < 0.02
    print(f"penalty contact: smallest gap {g:.3e} (penalty {20 * E / 0.35:.3g})")


def _strips(contact=(), ties=(), clamped=False):
    """Two strips, 0.1 apart: the lower one's top ``floor`` faces the upper one's ``roof``;
    ``clamped``: the lower one's bottom and the upper one's top held (a Jacobian without
    rigid motions)."""
    lower = MoveTo(0, 0).Rectangle(1, 0.2).Face()
    lower.edges.Max(Y).name = "floor"
    upper = MoveTo(0, 0.3).Rectangle(1, 0.2).Face()
    upper.edges.Min(Y).name = "roof"
    if clamped:
        lower.edges.Min(Y).name = upper.edges.Max(Y).name = "held"
    shape = Glue([lower, upper])
    shape.faces.name = "solid"
    mesh = Mesh(OCCGeometry(shape, dim=2).GenerateMesh(maxh=0.1))
    mesh.Curve(2)
    solid = SolidModel({"solid": NeoHooke.from_young(E, 0.3)}, contact=contact, ties=ties)
    bcs = BoundaryConditions(displacement_dirichlet="held") if clamped else None
    return MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, steady=True)


def _tied_strips(stiffness: float):
    from workbench.solid import Tie

    return _strips(ties=(Tie("roof", "floor", stiffness, search_distance=0.15),))


def _force_on_upper_strip(problem, direction):
    """The residual's work on a unit translation of the upper strip (its net force)."""
    from ngsolve import GridFunction, IfPos, InnerProduct, y

    d = problem.component("d")
    up = IfPos(y - 0.25, 1.0, 0.0)
    probe = GridFunction(d.space)
    probe.Set(CF((up * direction[0], up * direction[1])))
    problem.newton.residual_norm()
    return InnerProduct(problem.newton._r, probe.vec)


def test_penalty_contact_pushes_along_the_current_normal_of_turned_walls():
    """Both strips turned by 60 degrees, the upper one pushed into the lower by delta
    across them: the contact force is k delta per length along the turned normal."""
    import math

    from ngsolve import IfPos, cos, sin, x, y

    k, delta, th = 40.0, 0.01, math.radians(60.0)
    problem = _strips(contact=(PenaltyContact("roof", "floor", stiffness=k,
                                              search_distance=0.15),))
    n = (-math.sin(th), math.cos(th))  # the turned normal of the floor, towards the roof
    push = -(0.1 + delta) * IfPos(y - 0.25, 1.0, 0.0)
    problem.component("d").Set(CF((cos(th) * x - sin(th) * y - x + push * n[0],
                                   sin(th) * x + cos(th) * y - y + push * n[1])))
    problem.update_state_loads()  # pair the walls in the deformed configuration
    along = _force_on_upper_strip(problem, n)
    across = _force_on_upper_strip(problem, (n[1], -n[0]))
    assert abs(along) == pytest.approx(k * delta * 1.0, rel=2e-2)  # over the unit length
    assert abs(across) < 1e-6 * abs(along)  # frictionless: nothing along the walls


def test_a_tie_resists_opening_and_sliding_its_gap_and_not_a_rigid_rotation_of_any_angle():
    import math

    from ngsolve import IfPos, cos, sin, x, y

    k, delta = 50.0, 1e-4
    problem = _tied_strips(k)
    d = problem.component("d")
    up = IfPos(y - 0.25, 1.0, 0.0)
    r = problem.newton

    def force(direction):
        return _force_on_upper_strip(problem, direction)

    d.Set(CF((0.0, delta * up)))  # the upper strip lifted: the gap opens by delta
    lift = force((0, 1))
    assert lift == pytest.approx(k * delta * 1.0, rel=1e-3)  # k delta over the unit length
    d.Set(CF((delta * up, 0.0)))  # slid: the block's shear modulus, a quarter
    assert force((1, 0)) == pytest.approx(0.25 * k * delta, rel=1e-3)

    for degrees in (5.0, 84.0, 180.0):
        th = math.radians(degrees)
        d.Set(CF((cos(th) * x - sin(th) * y - x, sin(th) * x + cos(th) * y - y)))
        assert r.residual_norm() < 1e-9 * abs(lift)


def test_new_contact_pairs_keep_the_factorisation_and_refactorise_an_unchanged_pattern():
    """Finding the pairs anew gives the form a new matrix even where the pairs are the
    same; the kept factorisation stays the iteration's Jacobian, and the next refresh
    refactorises it numerically, with corrections equal to a new factorisation's."""
    from ngsolve import IfPos, Norm, y

    problem = _strips(contact=(PenaltyContact("roof", "floor", stiffness=40.0,
                                              search_distance=0.15),), clamped=True)
    # the upper strip pushed 0.01 into the lower one: the pairs carry a force
    problem.component("d").Set(CF((0.0, -0.11 * IfPos(y - 0.25, 1.0, 0.0))))
    problem.update_state_loads()
    nw = problem.newton
    nw.factorize()
    kept, matrix = nw._factorization, nw.a.mat
    problem.update_state_loads()  # the same configuration: the same pairs
    assert nw.inv is kept
    nw.factorize()
    assert nw.a.mat is not matrix  # NGSolve reallocated it ...
    assert nw._factorization is kept  # ... and the kept analysis was refactorised
    nw.residual_norm()
    du = nw._r.CreateVector()
    nw.apply_inverse(nw._r, du)
    assert Norm(du) > 0
    nw.invalidate(pattern=True)
    nw.factorize()
    assert nw._factorization is not kept
    fresh = du.CreateVector()
    nw.apply_inverse(nw._r, fresh)
    fresh.data -= du
    assert Norm(fresh) <= 1e-10 * Norm(du)
