"""Manufactured-solution convergence tests of the FE core.

Each test picks a smooth exact solution, computes the body force that makes
it solve the continuous equations (symbolically, with ``CoefficientFunction.Diff``
on the reference coordinates), solves on a coarse unstructured mesh and two
uniform refinements (h, h/2, h/4) and checks the observed rates of the
errors against the a-priori rates of order-k Taylor-Hood / order-k Lagrange
elements: k+1 for L2 of velocity and displacement, k for their H1 seminorms
and for L2 of the pressure.  ``pytest -s`` prints the tables; the finer
variants (one more refinement) run with ``--runslow``.

The fluid solution (fixed and moving mesh) is a Taylor-Green-like vortex
``v = U curl psi``, ``psi = cos(pi x) cos(pi y) + beta cos(2 pi x) cos(2 pi y)``,
with a do-nothing outlet at x = 1 where its traction vanishes exactly
(``psi_xy = 0``, ``psi_xx = psi_yy`` there and ``p = 0`` at x = 1), so the
pressure is determined without a mean-value constraint.

The moving-mesh test uses the mesh displacement ``d(X, t) = t c grad psi``:
it is tangential on the boundary (the domain stays the unit square) and, in
2D, ``J div_x v = Div v + t tr(grad v cof(grad grad psi)^T) = 0`` for the
*reference-frame* velocity ``v(X) = U curl psi(X)``, which therefore is a
divergence-free physical flow ``u(x, t) = v(X(x, t))`` for every t.  As ``v``
does not depend on t in the reference frame and ``d`` is linear in t, the
implicit Euler difference quotients are exact: the measured error is purely
spatial, while the mesh-velocity convection ``grad_x u . w`` is O(1) (up to
1.5 against |v| <= 1).  At t = 0.2 the mesh has moved by up to 0.12 and
min det F = 0.17.
"""

from __future__ import annotations

import math

import pytest
from netgen.occ import OCCGeometry, Rectangle, X, Y
from ngsolve import (
    CF,
    Det,
    Grad,
    Id,
    InnerProduct,
    Integrate,
    Inv,
    Mesh,
    cos,
    log,
    pi,
    sin,
    sqrt,
    x,
    y,
)

from workbench.fluid import FluidModel
from workbench.materials import NeoHooke, StVenantKirchhoff
from workbench.newton import NewtonSettings
from workbench.problem import BoundaryConditions, MonolithicProblem
from workbench.solid import SolidModel
from workbench.timestepping import SolveLog, TimeLoop, solve_steady

#: Base mesh size; the levels are H, H/2, H/4 (uniform refinement).
H = 0.25
#: Allowed shortfall of an observed rate below the a-priori rate.
RATE_TOL = 0.3
#: Number of mesh levels: three by default, four with --runslow.
LEVELS = [3, pytest.param(4, marks=pytest.mark.slow, id="fine")]


# ----------------------------------------------------------------- helpers
def unit_square(level: int, region: str):
    """Unit square (edges left/right/bottom/top), maxh H refined ``level`` times."""
    face = Rectangle(1, 1).Face()
    face.name = region
    face.edges.Min(X).name = "left"
    face.edges.Max(X).name = "right"
    face.edges.Min(Y).name = "bottom"
    face.edges.Max(Y).name = "top"
    ngmesh = OCCGeometry(face, dim=2).GenerateMesh(maxh=H)
    for _ in range(level):
        ngmesh.Refine()
    return Mesh(ngmesh)


def grad(u):
    """Gradient (row i = grad u_i) of a vector CF of the reference coordinates."""
    return CF(tuple(u[i].Diff(c) for i in range(2) for c in (x, y)), dims=(2, 2))


def div_rows(M):
    """Row-wise divergence of a 2x2 matrix CF of the reference coordinates."""
    return CF(tuple(M[i, 0].Diff(x) + M[i, 1].Diff(y) for i in range(2)))


def norm(cf, mesh, k, weight=1.0):
    """sqrt(int weight |cf|^2) with a quadrature well above the FE order."""
    return sqrt(Integrate(weight * InnerProduct(cf, cf), mesh, order=2 * k + 4))


def convergence(title, names, solve, levels):
    """Run ``solve(level) -> (ndof, errors)`` on each level; print the table; return rates.

    Returns one list of observed rates per error (log2 of consecutive error
    ratios, the mesh size halving per level).
    """
    rows = [(H / 2**lev, *solve(lev)) for lev in range(levels)]
    print(f"\n{title}")
    print(f"{'h':>9} {'ndof':>7} " + " ".join(f"{n:>10} {'rate':>5}" for n in names))
    rates = [[] for _ in names]
    for i, (h, ndof, errs) in enumerate(rows):
        cells = []
        for j, e in enumerate(errs):
            if i:
                rates[j].append(math.log2(rows[i - 1][2][j] / e))
            cells.append(f"{e:10.3e} " + (f"{rates[j][-1]:5.2f}" if i else f"{'':5}"))
        print(f"{h:9.5f} {ndof:7d} " + " ".join(cells))
    return rates


def assert_rates(rates, names, expected):
    """The finest observed rate of each error is at least its expected rate minus RATE_TOL."""
    for name, r, want in zip(names, rates, expected, strict=True):
        assert r[-1] >= want - RATE_TOL, f"{name}: observed rate {r[-1]:.2f}, expected {want}"


# ------------------------------------------------------- exact fluid solution
RHO, NU = 1.0, 0.05
MU = RHO * NU
U, BETA = 0.25, 0.25
PSI = cos(pi * x) * cos(pi * y) + BETA * cos(2 * pi * x) * cos(2 * pi * y)
V_EX = U * CF((PSI.Diff(y), -PSI.Diff(x)))
P_EX = 0.5 * cos(0.5 * pi * x) * (1 + 0.5 * y * y)
GRAD_V = grad(V_EX)
#: Dirichlet boundaries of the fluid; "right" is the do-nothing outlet.
WALLS = "left|top|bottom"
#: Mesh displacement per unit time of the moving-mesh test: d(X, t) = t D(X).
D_RATE = 0.15 * CF((PSI.Diff(x), PSI.Diff(y)))


def mesh_map(t=None):
    """F = I + t grad D_RATE of the moving-mesh test; the identity for ``t=None``."""
    return Id(2) if t is None else Id(2) + t * grad(D_RATE)


def fluid_forcing(t=None, mesh_velocity=True):
    """Body force per unit mass making (V_EX, P_EX) an exact ALE solution.

    With the mesh map F = I + t grad D_RATE (identity for ``t=None``) and
    the mesh velocity w = D_RATE, the physical residual at x(X, t) is
    ``f = dv/dt|_X + grad_x v (v - w) - div_x sigma / rho`` with
    ``grad_x v = grad v F^{-1}`` and the Piola identity
    ``div_x sigma = Div(J sigma F^{-T}) / J``; ``dv/dt|_X = 0`` here.
    ``mesh_velocity=False`` leaves the ``-grad_x v . w`` part out (the force a
    formulation without ALE convection would need).
    """
    F = mesh_map(t)
    Finv, J = Inv(F), Det(F)
    gx = GRAD_V * Finv
    sigma = -P_EX * Id(2) + MU * (gx + gx.trans)
    rel = V_EX - D_RATE if t is not None and mesh_velocity else V_EX
    return (gx * rel - div_rows(J * sigma * Finv.trans) / (RHO * J)).Compile()


def fluid_bcs():
    return BoundaryConditions(velocity_dirichlet=WALLS, velocity={WALLS: lambda t: V_EX})


def fluid_errors(problem, k, t=None):
    """L2 velocity, H1 velocity seminorm and L2 pressure errors in the physical domain."""
    F = mesh_map(t)
    J = Det(F)
    v, p = problem.component("v"), problem.component("p")
    mesh = problem.mesh
    return (norm(v - V_EX, mesh, k, J), norm((Grad(v) - GRAD_V) * Inv(F), mesh, k, J),
            norm(p - P_EX, mesh, k, J))


FLUID_ERRORS = ("L2(v)", "H1(v)", "L2(p)")


# ------------------------------------------------ 1. steady Navier-Stokes
@pytest.mark.parametrize("levels", LEVELS)
@pytest.mark.parametrize("k", [2, 3])
def test_steady_navier_stokes_fixed_mesh(k, levels):
    def solve(level):
        mesh = unit_square(level, "fluid")
        force = fluid_forcing()
        problem = MonolithicProblem(mesh, order=k, steady=True, bcs=fluid_bcs(),
                                    fluid=FluidModel(RHO, NU, body_force=lambda t: force))
        solve_steady(problem, SolveLog())
        return problem.ndof, fluid_errors(problem, k)

    rates = convergence(f"steady Navier-Stokes, fixed mesh, k={k}", FLUID_ERRORS, solve, levels)
    assert_rates(rates, FLUID_ERRORS, (k + 1, k, k))


# --------------------------------------- 2. Navier-Stokes on a moving mesh
def moving_mesh_run(k, level, *, dt=0.1, t_end=0.2, t0=0.0, scheme="implicit_euler",
                    mesh_velocity=True, smagorinsky=0.0, eddy_viscosity="explicit",
                    convection_velocity="implicit", from_rest=False, log=None, newton=None):
    """ALE run from the exact state at t0 (``from_rest``: from v = 0) on the mesh moving
    with d = t D_RATE.

    Returns (problem, errors at the final time).
    """
    mesh = unit_square(level, "fluid")
    fluid = FluidModel(RHO, NU, body_force=lambda t: fluid_forcing(t, mesh_velocity),
                       smagorinsky=smagorinsky, eddy_viscosity=eddy_viscosity,
                       convection_velocity=convection_velocity)
    problem = MonolithicProblem(mesh, order=k, fluid=fluid, bcs=fluid_bcs(),
                                mesh_motion=lambda t: t * D_RATE, newton=newton)
    problem.time.Set(t0)
    if not from_rest:
        problem.component("v").Set(V_EX)
    TimeLoop(dt=dt, t_end=t_end, scheme=scheme, log=log or SolveLog()).run(
        problem, after_step=lambda step, t: None)
    return problem, fluid_errors(problem, k, problem.time.Get())


@pytest.mark.parametrize("levels", LEVELS)
@pytest.mark.parametrize("k", [2, 3])
def test_navier_stokes_prescribed_moving_mesh(k, levels):
    finest = {}

    def solve(level):
        problem, errors = moving_mesh_run(k, level)
        finest["errors"] = errors
        return problem.ndof, errors

    rates = convergence(f"ALE Navier-Stokes, moving mesh d = t c grad psi, implicit Euler, "
                        f"t = 0.2, k={k}", FLUID_ERRORS, solve, levels)
    assert_rates(rates, FLUID_ERRORS, (k + 1, k, k))
    # implicit Euler is exact in time for this solution: halving dt changes nothing
    _, halved = moving_mesh_run(k, levels - 1, dt=0.05)
    print(f"finest mesh, dt = 0.05: L2(v) {halved[0]:.3e} (dt = 0.1: {finest['errors'][0]:.3e})")
    assert halved[0] == pytest.approx(finest["errors"][0], rel=0.05)


def test_moving_mesh_forcing_without_mesh_velocity_does_not_converge():
    """The test above is sensitive to the ALE convection: dropping the mesh velocity
    from the forcing leaves an O(1) error that does not decrease under refinement."""
    good = moving_mesh_run(2, 2)[1][0]
    bad = [moving_mesh_run(2, level, mesh_velocity=False)[1][0] for level in (1, 2)]
    print(f"\nforcing without mesh velocity, k=2: L2(v) {bad[0]:.3e}, {bad[1]:.3e} "
          f"(consistent forcing on the finer mesh: {good:.3e})")
    assert bad[1] > 0.5 * bad[0]
    assert bad[1] > 20 * good


@pytest.mark.parametrize("scheme", ["crank_nicolson", "shifted_crank_nicolson"])
def test_crank_nicolson_consistent_on_moving_mesh(scheme):
    """The exact velocity is steady in the reference frame and every term of the residual
    is weighted consistently over the two levels, so the theta schemes add no time error
    to the spatial one (implicit Euler's).  Evaluating the mesh-velocity convection or the
    pressure geometry at the new level only gives a first-order error ~40x larger here."""
    errs = [moving_mesh_run(3, 1, dt=0.2 / n, scheme=scheme)[1][0] for n in (2, 4)]
    spatial = moving_mesh_run(3, 1)[1][0]
    print(f"\n{scheme}, moving mesh, k=3: L2(v) {errs[0]:.3e} (dt=0.1), "
          f"{errs[1]:.3e} (dt=0.05); implicit Euler {spatial:.3e}")
    for e in errs:
        assert e < 1.2 * spatial


@pytest.mark.parametrize("eddy_viscosity", ["explicit", "implicit"])
def test_smagorinsky_eddy_viscosity_vanishes_under_refinement(eddy_viscosity):
    """The eddy viscosity (C_s h)^2 |S| perturbs the solution by O(h^2): the distance of
    the run with C_s = 0.2 to the run without falls at an observed order approaching 2
    (explicit: measured 1.60, 1.89, 1.97 over levels 0-3), so the model is consistent and
    only acts where the mesh is coarse; taken from the new level (implicit) as well."""
    gaps = []
    for level in (0, 1, 2):
        plain, _ = moving_mesh_run(2, level, dt=0.05, scheme="crank_nicolson")
        eddy, _ = moving_mesh_run(2, level, dt=0.05, scheme="crank_nicolson", smagorinsky=0.2,
                                  eddy_viscosity=eddy_viscosity)
        assert (eddy.gfu_star is not None) == (eddy_viscosity == "explicit")
        assert plain.gfu_star is None
        diff = plain.component("v") - eddy.component("v")
        gaps.append(math.sqrt(Integrate(InnerProduct(diff, diff), plain.mesh, order=4)))
    rates = [math.log2(gaps[i] / gaps[i + 1]) for i in range(2)]
    print(f"\nSmagorinsky C_s = 0.2 ({eddy_viscosity}), k=2: |v_eddy - v| {gaps[0]:.3e} "
          f"{gaps[1]:.3e} "
          f"{gaps[2]:.3e}, orders {rates[0]:.2f} {rates[1]:.2f}")
    assert gaps[0] > 1e-3
    assert rates[1] > 1.7


def test_extrapolated_convection_is_linear_and_exact_for_a_steady_flow():
    """Convected by the velocity extrapolated from the last two levels, a time step's
    flow on a given mesh is an Oseen problem, linear in (v, p): each step converges in
    one Newton iteration on a fresh Jacobian.  The manufactured velocity is steady in the
    reference frame, so the extrapolation is exact but for the discrete solution's change
    with the moving mesh, and the error is the implicit convection's (the spatial one) to
    within a per cent (measured: 0.26 % in L2(v))."""
    log = SolveLog()
    oseen = moving_mesh_run(2, 1, dt=0.05, convection_velocity="extrapolated", log=log,
                            newton=NewtonSettings(reuse=False))
    implicit = moving_mesh_run(2, 1, dt=0.05)
    print(f"\nL2(v) extrapolated convection {oseen[1][0]:.4e}, implicit {implicit[1][0]:.4e}; "
          f"Newton iterations {log.newton_iterations} in {log.steps} steps")
    assert oseen[0].gfu_star is not None and implicit[0].gfu_star is None
    assert log.newton_iterations == log.steps
    for a, b in zip(oseen[1], implicit[1], strict=True):
        assert a == pytest.approx(b, rel=1e-2)


def test_extrapolated_convection_is_first_order_consistent():
    """From rest the flow changes in time, and the extrapolated convecting velocity
    differs from the new level by O(dt^2) per step: the distance between the two runs
    at t = 0.2 falls at first order (or faster) in dt."""
    def gap(dt):
        runs = [moving_mesh_run(2, 1, dt=dt, from_rest=True, convection_velocity=c)[0]
                for c in ("implicit", "extrapolated")]
        diff = runs[0].component("v") - runs[1].component("v")
        return math.sqrt(Integrate(InnerProduct(diff, diff), runs[0].mesh, order=4))

    gaps = [gap(0.2 / n) for n in (4, 8, 16)]
    orders = [math.log2(gaps[i] / gaps[i + 1]) for i in range(2)]
    print(f"\n|v_implicit - v_extrapolated| at t = 0.2: {gaps[0]:.3e} {gaps[1]:.3e} "
          f"{gaps[2]:.3e}, orders {orders[0]:.2f} {orders[1]:.2f}")
    assert gaps[0] > 1e-6
    assert orders[1] > 0.9


def test_moving_mesh_run_started_at_positive_time():
    """A run started at t0 = 0.1 from the exact state is as accurate as one from t = 0."""
    late = moving_mesh_run(2, 1, dt=0.05, t0=0.1, t_end=0.2)
    early = moving_mesh_run(2, 1, dt=0.05, t_end=0.2)
    assert late[0].time.Get() == pytest.approx(early[0].time.Get())
    print(f"\nL2(v) at t = 0.2: started at 0.1 {late[1][0]:.3e}, started at 0 {early[1][0]:.3e}")
    assert late[1][0] < 2 * early[1][0]


# --------------------------------------------------- 3. hyperelastic solid
#: Manufactured displacement, zero on the boundary, amplitude 0.05 (|grad u| up to ~0.35).
U_EX = 0.05 * CF((sin(pi * x) * sin(pi * y) * (1 + 0.5 * x),
                  sin(2 * pi * x) * sin(pi * y) * (1 + 0.5 * y)))
GRAD_U = grad(U_EX)


def svk_piola(mat, F):
    """P = F (2 mu E + lam tr(E) I), written out (independent of the symbolic stress)."""
    E = 0.5 * (F.trans * F - Id(2))
    return F * (2 * mat.mu * E + mat.lam * (E[0, 0] + E[1, 1]) * Id(2))


def neo_hooke_piola(mat, F):
    """P = mu (F - F^{-T}) + lam ln(J) F^{-T}, written out (plane strain)."""
    FinvT = Inv(F).trans
    return mat.mu * (F - FinvT) + mat.lam * log(Det(F)) * FinvT


MATERIALS = {
    "svk": (StVenantKirchhoff.from_young(10.0, 0.3, rho=2.0), svk_piola),
    "neo_hooke": (NeoHooke.from_young(10.0, 0.3, rho=2.0), neo_hooke_piola),
}
SOLID_ERRORS = ("L2(d)", "H1(d)")


@pytest.mark.parametrize("levels", LEVELS)
@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("material", sorted(MATERIALS))
def test_steady_hyperelastic_solid(material, k, levels):
    mat, piola = MATERIALS[material]
    force = (-div_rows(piola(mat, Id(2) + GRAD_U)) / mat.rho).Compile()

    def solve(level):
        mesh = unit_square(level, "solid")
        problem = MonolithicProblem(mesh, order=k, steady=True,
                                    solid=SolidModel({"solid": mat}, body_force=lambda t: force),
                                    bcs=BoundaryConditions(displacement_dirichlet=".*"))
        solve_steady(problem, SolveLog())
        d = problem.component("d")
        return problem.ndof, (norm(d - U_EX, mesh, k), norm(Grad(d) - GRAD_U, mesh, k))

    rates = convergence(f"steady {material} solid, |u| ~ 0.05, k={k}", SOLID_ERRORS, solve,
                        levels)
    assert_rates(rates, SOLID_ERRORS, (k + 1, k))
