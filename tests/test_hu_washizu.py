"""The Hu-Washizu solid form: strain and stress as condensed element fields.

It converges to the same solution as the displacement form as the mesh is
refined, takes far fewer Newton iterations where a slender body rotates, and its
two assembly paths (energy variation, explicit rows) are the same equations.
A membrane layer carries its stress as a field of its own in this form: the
same solution as the layer's displacement form, in a few Newton iterations
where the stiff layer rotates.
"""

import pytest
from netgen.occ import OCCGeometry, Rectangle, X, Y
from ngsolve import Mesh

from workbench.materials import Membrane, Yeoh
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import SolidModel
from workbench.timestepping import SolveLog, TimeLoop, solve_steady

SILICONE_LIKE = Yeoh(3e3, 5e2, kappa=3e5, rho=1.0)


def _mesh(h):
    r = Rectangle(1.0, 0.1).Face()
    r.edges.Min(X).name = "clamp"
    r.edges.Min(Y).name = "bottom"
    mesh = Mesh(OCCGeometry(r, dim=2).GenerateMesh(maxh=h))
    mesh.Curve(2)
    return mesh


#: A layer along the beam's lower edge, about 180 times as stiff in stretching as the beam.
STIFF_LAYER = Membrane(E=3e6, nu=0.3, thickness=0.1, rho=0.0)


def _hanging_beam(mesh, form, steady, velocity_dirichlet="clamp", layer=False):
    """A soft clamped beam sagging under its weight: tip rotation about 30 degrees (with
    ``layer``, a stiff membrane along its lower edge)."""
    solid = SolidModel({"default": SILICONE_LIKE}, body_force=(0.0, -40.0),
                       membranes={"bottom": STIFF_LAYER} if layer else {})
    bcs = BoundaryConditions(displacement_dirichlet="clamp",
                             velocity_dirichlet=velocity_dirichlet)
    return MonolithicProblem(mesh, order=2, solid=solid, bcs=bcs, steady=steady,
                             solid_form=form)


def _tip(problem):
    return problem.component("d")(problem.mesh(1.0, 0.05))


def test_hu_washizu_and_displacement_forms_converge_together():
    gaps = []
    for h in (0.05, 0.025):
        mesh = _mesh(h)
        tips = []
        for form in ("displacement", "hu_washizu"):
            problem = _hanging_beam(mesh, form, steady=True)
            solve_steady(problem, SolveLog(), grow=True)
            tips.append(_tip(problem)[1])
        gaps.append(abs(tips[0] - tips[1]) / abs(tips[0]))
    assert gaps[1] < 0.5 * gaps[0] and gaps[1] < 1e-3, gaps  # measured 1.0e-3, 2.7e-4


def test_hu_washizu_needs_fewer_newton_iterations_and_factorisations():
    mesh = _mesh(0.05)
    logs = {}
    for form in ("displacement", "hu_washizu"):
        logs[form] = log = SolveLog()
        solve_steady(_hanging_beam(mesh, form, steady=True), log, grow=True)
    disp, hw = logs["displacement"], logs["hu_washizu"]
    # measured: 25 iterations and 22 factorisations against 11 and 2
    assert hw.newton_iterations < 0.6 * disp.newton_iterations
    assert hw.factorizations < 0.5 * disp.factorizations


def test_a_membrane_stress_field_converges_with_the_displacement_form_in_few_iterations():
    gaps, logs = [], {}
    for h in (0.05, 0.025):
        mesh = _mesh(h)
        tips = []
        for form in ("displacement", "hu_washizu"):
            problem = _hanging_beam(mesh, form, steady=True, layer=True)
            assert ("Sm" in problem.fields) == (form == "hu_washizu")
            logs[form, h] = log = SolveLog()
            solve_steady(problem, log, grow=True, max_splits=8)
            tips.append(_tip(problem)[1])
        gaps.append(abs(tips[0] - tips[1]) / abs(tips[0]))
    assert gaps[1] < 0.6 * gaps[0] and gaps[1] < 2e-3, gaps  # measured 1.2e-4, 5.3e-5
    for h in (0.05, 0.025):  # measured 15 iterations and 10 factorisations against 6 and 2
        disp, hw = logs["displacement", h], logs["hu_washizu", h]
        assert hw.newton_iterations < 0.5 * disp.newton_iterations, (h, disp, hw)
        assert hw.factorizations < 0.5 * disp.factorizations, (h, disp, hw)


def test_membrane_compliance_inverts_its_stress():
    from ngsolve import CF, OuterProduct

    mem = Membrane(E=6.5e9, nu=0.2, thickness=1e-4)
    mu, lam_s = mem._lame_s()
    for N, Es in ((CF((0.0, 0.0, 1.0)), CF((1e-3, 2e-4, 0, 2e-4, -5e-4, 0, 0, 0, 0), dims=(3, 3))),
                  (CF((0.0, 1.0)), CF((1e-3, 0, 0, 0), dims=(2, 2)))):
        dim = N.dim
        P = CF(tuple(float(i == j) for i in range(dim) for j in range(dim)),
               dims=(dim, dim)) - OuterProduct(N, N)
        S = 2 * mu * Es + lam_s * (Es[0, 0] + Es[1, 1]) * P
        back = mem.compliance(S, N) - Es
        mesh = _mesh(0.5)
        worst = max(abs(back[i, j](mesh(0.5, 0.05))) for i in range(dim) for j in range(dim))
        assert worst < 1e-15


def test_hu_washizu_energy_and_explicit_rows_give_the_same_trajectory(monkeypatch):
    """Unsteady: the swapped rows assemble the energy's variation; with the swap turned
    off the same problem assembles the explicit momentum, strain and stress rows."""
    mesh = _mesh(0.05)
    tips = {}
    for swapped in (True, False):
        if not swapped:
            monkeypatch.setattr(MonolithicProblem, "_solid_rows_swapped", lambda self: False)
        problem = _hanging_beam(mesh, "hu_washizu", steady=False)
        assert problem.solid_rows_swapped == swapped
        TimeLoop(dt=0.02, t_end=0.1, scheme="implicit_euler").run(problem, lambda s, t: None)
        tips[swapped] = _tip(problem)
    assert tips[True][0] == pytest.approx(tips[False][0], rel=1e-7)
    assert tips[True][1] == pytest.approx(tips[False][1], rel=1e-7)


def test_hu_washizu_in_a_coupled_run_agrees_with_its_fem_baseline():
    """The PneuNets chamber with the air (its solid momentum shares the velocity's test
    function with the air; the static step's ersatz air carries the fields too) and the
    uniform-pressure baseline, both in the mixed form, at a slow ramp."""
    from models import get_scene

    scene = get_scene("pneunet")
    runs = {}
    for model in ("fsi", "fem"):
        config = scene.make_config({"variant": "chamber2d", "model": model, "ramp_time": 1.0,
                                    "steps": 4, "solid_form": "hu_washizu", "order": 2,
                                    "h": 0.001, "h_air": 0.002})
        runs[model] = scene.run(config).quantities
    for key in ("tip_dx", "tip_dy", "wall_outward"):
        assert runs["fsi"][key] == pytest.approx(runs["fem"][key], rel=2e-3), key
    assert runs["fsi"]["tip_dy"] > 1e-4  # the chamber's top corner rises


def test_hu_washizu_needs_a_solid_and_a_known_name():
    from workbench.fluid import FluidModel

    with pytest.raises(ValueError, match="needs a solid"):
        MonolithicProblem(_mesh(0.1), order=2, fluid=FluidModel(rho=1.0, nu=1.0),
                          solid_form="hu_washizu")
    with pytest.raises(ValueError, match="solid_form"):
        MonolithicProblem(_mesh(0.1), order=2, solid=SolidModel({"default": SILICONE_LIKE}),
                          solid_form="mixed")
