"""Newton: the round-off floor of the residual is not mistaken for divergence."""

import numpy as np
import pytest
from netgen.geom2d import unit_square
from ngsolve import H1, BilinearForm, GridFunction, LinearForm, Mesh, Parameter, dx, grad

from workbench.errors import InputError, NewtonDivergence
from workbench.newton import Newton, NewtonSettings


def _stiff_problem(floor_rtol: float):
    """A stiff nonlinear diffusion (coefficient 1e10, like a GPa laminate), solved once."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.05))
    V = H1(mesh, order=3, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += 1e10 * (grad(u) * grad(v) + u**3 * v) * dx
    f = LinearForm(V)
    f += -1e10 * v * dx
    f.Assemble()
    gf = GridFunction(V)
    # utol = 0: only the residual decides, as when the iterate's norm hides the noise
    newton = Newton(a, f, gf, V.FreeDofs(), "umfpack",
                    NewtonSettings(floor_rtol=floor_rtol, utol=0.0))
    newton.solve()
    free = np.array(list(V.FreeDofs()), dtype=float)
    # a second solve from a start that is already exact to 1e-12: its start residual,
    # 1e-9 of the first one's, times rtol = 1e-8 lies below the residual's round-off
    gf.vec.FV().NumPy()[:] += 1e-12 * np.random.default_rng(0).standard_normal(V.ndof) * free
    return newton


def test_a_nearly_exact_start_converges_at_the_floor():
    newton = _stiff_problem(floor_rtol=1e-10)
    stats = newton.solve()
    assert stats.residuals[-1] <= 1e-10 * newton.residual_scale


def test_without_the_floor_the_same_solve_stalls_in_round_off():
    newton = _stiff_problem(floor_rtol=0.0)
    with pytest.raises(NewtonDivergence):
        newton.solve()


@pytest.mark.parametrize("solver", ["umfpack", "pardiso"])
def test_a_refresh_refactorises_the_kept_pattern_exactly(solver):
    """A refresh of the same sparsity reuses the solver's analysis (numeric refactorisation
    only) and solves the new Jacobian, not the old one, to round-off."""
    from workbench.linalg import solver_available

    if not solver_available(solver):
        pytest.skip(f"{solver} is not available here")
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + 50 * u**3 * v + 5 * grad(u)[0] * u * v) * dx  # nonsymmetric
    f = LinearForm(V)
    f += -v * dx
    f.Assemble()
    gf = GridFunction(V)
    newton = Newton(a, f, gf, V.FreeDofs(), solver)
    newton.factorize()
    first = newton.inv
    free = np.array(list(V.FreeDofs()), dtype=bool)
    gf.vec.FV().NumPy()[free] = 0.5 + 0.1 * np.random.default_rng(1).standard_normal(free.sum())
    newton.factorize()
    assert newton.inv is first  # refactorised in place
    newton.residual_norm()
    du = gf.vec.CreateVector()
    newton.apply_inverse(newton._r, du)
    a.AssembleLinearization(gf.vec)  # the Jacobian itself (the factorised one is row-scaled)
    check = gf.vec.CreateVector()
    check.data = a.mat * du - newton._r
    rel = np.linalg.norm(check.FV().NumPy()[free]) / np.linalg.norm(newton._r.FV().NumPy()[free])
    assert rel < 1e-10
    newton.invalidate(pattern=True)  # e.g. new contact pairs: a new factorisation
    newton.factorize()
    assert newton.inv is not first
    stats = newton.solve()
    assert stats.residuals[-1] <= 1e-8 * stats.residuals[0]


def test_a_3d_jacobian_is_ordered_by_nested_dissection_and_solved_to_round_off():
    """In 3D PARDISO factorises with METIS's ordering (linalg.ORDERINGS), in 2D with its
    own; either way the correction solves the Jacobian to round-off."""
    from netgen.csg import unit_cube

    from workbench.linalg import solver_available

    if not solver_available("pardiso"):
        pytest.skip("pardiso is not available here")
    for mesh, ordering in ((Mesh(unit_cube.GenerateMesh(maxh=0.25)), "metis"),
                           (Mesh(unit_square.GenerateMesh(maxh=0.1)), None)):
        V = H1(mesh, order=2, dirichlet=".*")
        u, v = V.TnT()
        a = BilinearForm(V)
        a += (grad(u) * grad(v) + 50 * u**3 * v + 5 * grad(u)[0] * u * v) * dx
        f = LinearForm(V)
        f += -v * dx
        f.Assemble()
        gf = GridFunction(V)
        newton = Newton(a, f, gf, V.FreeDofs(), "pardiso")
        newton.factorize()
        assert a.mat.inverse_flags.ToDict().get("ordering") == ordering
        stats = newton.solve()
        assert stats.residuals[-1] <= 1e-8 * stats.residuals[0]


def test_the_ordering_variable_chooses_pardisos_ordering_and_rejects_others(monkeypatch):
    from workbench import linalg

    if not linalg.solver_available("pardiso"):
        pytest.skip("pardiso is not available here")
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.2))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(grad(u) * grad(v) * dx).Assemble()
    monkeypatch.setenv(linalg.ORDERING_VARIABLE, "metis")
    linalg.factorize(a.mat, V.FreeDofs(), "pardiso", dim=2)
    assert a.mat.inverse_flags.ToDict()["ordering"] == "metis"
    monkeypatch.setenv(linalg.ORDERING_VARIABLE, "amd")
    with pytest.raises(InputError,
                       match="'amd' for parameter 'FSI_WORKBENCH_ORDERING'.*minimum_degree"):
        linalg.factorize(a.mat, V.FreeDofs(), "pardiso", dim=2)


@pytest.mark.parametrize("solver", ["umfpack", "pardiso"])
def test_the_mesh_extension_part_of_a_coupled_correction_is_solved(monkeypatch, solver):
    """The fish's first Newton correction, coupled, coarse mesh: the extension rows
    (weighted by 1e-12) must be solved too. Unequilibrated, UMFPACK's pivoting left
    them unsolved: the mesh in the tank moved by 0.14 m where the answer is 1.4e-8 m."""
    from models import robotic_fish as rf
    from workbench.linalg import solver_available
    from workbench.params import make_config
    from workbench.timestepping import theta_for

    if not solver_available(solver):
        pytest.skip(f"{solver} is not available here")
    monkeypatch.setenv("FSI_WORKBENCH_SOLVER", solver)
    monkeypatch.setenv("FSI_WORKBENCH_COMPILE", "off")  # one correction: not worth compiling
    cfg = make_config(rf.Config, {"dim": 2, "frequency": 3.0, "cycles": 2.0,
                                  "body_h": 0.004, "far_h": 0.08})
    _, problem = rf.build(cfg)
    dt = cfg.time_step
    problem.begin_step(dt, dt, theta_for(cfg.time_scheme, dt, cfg.theta_shift))
    newton = problem.newton
    assert newton.solver == solver
    newton.residual_norm()
    newton.factorize()
    du = problem.gfu.vec.CreateVector()
    newton.apply_inverse(newton._r, du)
    d_range = problem.X.Range(problem.fields.index("d"))  # displacement / mesh extension
    d_part = du.FV().NumPy()[d_range.start:d_range.stop]
    assert 0.0 < np.abs(d_part).max() < 1e-6


def test_an_inaccurate_first_solve_switches_on_iterative_refinement():
    """The factorisation of a nearby matrix (the equilibrated Jacobian changed by 0.2 % after it
    was factorised) solves the first system to about 1e-3 only; that solve is refined to
    LINEAR_RTOL, and so is every later one with the same factorisation.  An exact
    factorisation is not refined at all."""
    from workbench.newton import LINEAR_RTOL

    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + 5 * grad(u)[0] * u * v) * dx
    gf = GridFunction(V)
    gf.Set(0.1)
    newton = Newton(a, None, gf, V.FreeDofs(), "umfpack")
    free = np.array(list(V.FreeDofs()), dtype=bool)
    rng = np.random.default_rng(3)

    def relative_residual(r, du):
        b = r.CreateVector()
        b.FV().NumPy()[:] = newton._row_scale * r.FV().NumPy()
        res = r.CreateVector()
        res.data = newton.a.mat * du - b
        return (np.linalg.norm(res.FV().NumPy()[free])
                / np.linalg.norm(b.FV().NumPy()[free]))

    r, du = gf.vec.CreateVector(), gf.vec.CreateVector()
    newton.factorize()
    r.FV().NumPy()[:] = rng.standard_normal(V.ndof) * free
    newton.apply_inverse(r, du)
    assert newton.refinement_steps == 0 and relative_residual(r, du) < LINEAR_RTOL

    newton.factorize()
    values = np.asarray(newton.a.mat.CSR()[0])
    values *= 1 + 0.002 * rng.standard_normal(len(values))  # the matrix moves on
    for _ in range(2):
        r.FV().NumPy()[:] = rng.standard_normal(V.ndof) * free
        steps = newton.refinement_steps
        newton.apply_inverse(r, du)
        assert newton.refinement_steps > steps
        assert relative_residual(r, du) < LINEAR_RTOL


@pytest.mark.parametrize("stall_rtol", [1e-7, 0.0])
def test_a_solve_that_stalls_far_below_its_start_stops_there(stall_rtol):
    """Asked for 1e-18 (below the residual's round-off), Newton stalls after a reduction
    of about 1e-15: accepted at the last iterate with ``stall_rtol``, a divergence without."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + u**3 * v) * dx
    f = LinearForm(V)
    f += -10 * v * dx
    f.Assemble()
    gf = GridFunction(V)
    settings = NewtonSettings(rtol=1e-18, atol=0.0, floor_rtol=0.0, utol=0.0,
                              stall_rtol=stall_rtol)
    newton = Newton(a, f, gf, V.FreeDofs(), "umfpack", settings)
    if stall_rtol == 0.0:
        with pytest.raises(NewtonDivergence):
            newton.solve()
        return
    stats = newton.solve()
    assert stats.residuals[-1] <= 1e-7 * stats.residuals[0]
    assert newton.residual_norm() == pytest.approx(stats.residuals[-1], rel=1e-6)


def _cubic_diffusion(maxh: float, settings: NewtonSettings):
    """The Newton solver of -lap u + 200 u^3 = load on the unit square, and its load."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=maxh))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    load = Parameter(0.0)
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + 200 * u**3 * v - load * v) * dx
    gf = GridFunction(V)
    return Newton(a, None, gf, V.FreeDofs(), "umfpack", settings), load, gf


def _load_path(refresh_cost, clock=None, monkeypatch=None):
    """Iterations, refreshes and residuals of a sequence of solves that keep the Jacobian."""
    import workbench.newton as nw

    if clock is not None:
        monkeypatch.setattr(nw, "perf_counter", clock)
    newton, load, _ = _cubic_diffusion(0.1, NewtonSettings(refresh_cost=refresh_cost))
    path = []
    for k in range(1, 9):
        load.Set(10.0 * k)
        stats = newton.solve()
        path.append((stats.iterations, stats.factorizations, tuple(stats.residuals)))
    return path


class _LoadedClock:
    """A clock whose intervals are random over six decades: a machine under any load."""

    def __init__(self, seed: int):
        self.t, self.rng = 0.0, np.random.default_rng(seed)

    def __call__(self) -> float:
        self.t += 10.0 ** self.rng.uniform(-3, 3)
        return self.t


def test_the_refresh_rule_does_not_depend_on_the_clock(monkeypatch):
    """With a fixed refresh cost the iteration path (residuals, refreshes) is the same
    whatever the timings; with the measured one (refresh_cost=None) it is not."""
    real = _load_path(20.0)
    assert sum(n for _, n, _ in real) >= 2  # the path refreshes: the rule is exercised
    assert _load_path(20.0, _LoadedClock(1), monkeypatch) == real
    assert _load_path(20.0, _LoadedClock(2), monkeypatch) == real
    measured = [_load_path(None, _LoadedClock(seed), monkeypatch) for seed in (1, 2, 3)]
    assert any(path != measured[0] for path in measured[1:])


def test_a_solve_that_fails_on_kept_jacobians_restarts_with_fresh_ones(monkeypatch):
    """The kept-Jacobian attempt is made to fail after a wandering step; the solve
    restarts from its start with a fresh Jacobian each iteration and converges."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + 200 * u**3 * v - 40 * v) * dx
    gf = GridFunction(V)
    newton = Newton(a, None, gf, V.FreeDofs(), "umfpack", NewtonSettings())
    original = Newton._iterate
    calls = []

    def wander_then_fail(self, stats, res, target, reuse, time, step, state_test=None):
        calls.append(reuse)
        if reuse:  # a kept-Jacobian path that ends far from the start, then fails
            self._kept_used = True
            self.x.vec.FV().NumPy()[:] += 1e3 * np.array(list(self.freedofs), dtype=float)
            stats.residuals.append(self.residual_norm())
            raise NewtonDivergence("damping exhausted", time=time, step=step,
                                   residuals=stats.residuals)
        return original(self, stats, res, target, reuse, time, step, state_test)

    monkeypatch.setattr(Newton, "_iterate", wander_then_fail)
    stats = newton.solve(step=3)
    assert calls == [True, False] and stats.restarts == 1
    assert stats.residuals[-1] <= 1e-8 * stats.residuals[0]
    # the restart began at the solve's start, not at the wandered iterate
    assert stats.residuals[2] == stats.residuals[0]


def test_a_restart_that_fails_too_reports_both_histories(monkeypatch):
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.2))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    a = BilinearForm(V)
    a += (grad(u) * grad(v) - 1 * v) * dx
    gf = GridFunction(V)
    newton = Newton(a, None, gf, V.FreeDofs(), "umfpack", NewtonSettings())

    def fail(self, stats, res, target, reuse, time, step, state_test=None):
        self._kept_used = reuse
        stats.residuals.append(2.0 * res if reuse else 3.0 * res)
        raise NewtonDivergence("damping exhausted", time=time, step=step,
                               residuals=stats.residuals)

    monkeypatch.setattr(Newton, "_iterate", fail)
    with pytest.raises(NewtonDivergence) as info:
        newton.solve(time=0.5, step=7)
    err = info.value
    r0 = err.residuals[0]
    assert err.residuals == [r0, 3.0 * r0]
    assert err.details["residuals_with_kept_jacobians"] == [r0, 2.0 * r0]
    assert "fresh Jacobian at every iteration" in str(err) and err.step == 7


def _load_sequence(secant_pairs: int, maxh: float = 0.05):
    """A nonlinear diffusion under a rising load, solved step by step on kept Jacobians."""
    newton, load, gf = _cubic_diffusion(maxh, NewtonSettings(secant_pairs=secant_pairs))
    iterations = factorizations = 0
    for k in range(1, 31):
        load.Set(2.0 * k)
        stats = newton.solve(rtol=1e-6)
        iterations += stats.iterations
        factorizations += stats.factorizations
    return gf.vec.FV().NumPy().copy(), iterations, factorizations, newton


def test_secant_pairs_accelerate_the_kept_jacobian_to_the_same_solution():
    """Anderson acceleration of the chord iteration: the same converged states with far
    fewer iterations and no more refreshes."""
    plain, it_plain, fact_plain, _ = _load_sequence(0)
    fast, it_fast, fact_fast, newton = _load_sequence(5)
    assert it_fast < 0.7 * it_plain, (it_fast, it_plain)
    assert fact_fast <= fact_plain
    assert len(newton.secant) > 0  # the pairs outlive the solves of the sequence
    assert np.linalg.norm(fast - plain) <= 1e-5 * np.linalg.norm(plain)


def test_secant_step_recovers_a_linear_residual_exactly():
    """With pairs of a linear residual R(x) = A x - b spanning the space, the secant step
    on a wrong factorisation (of 2 A) is the exact solution: one step from anywhere."""
    from workbench.newton import SecantHistory

    mesh = Mesh(unit_square.GenerateMesh(maxh=0.4))
    V = H1(mesh, order=1, dirichlet=".*")
    free = V.FreeDofs()
    n = sum(free)
    rng = np.random.default_rng(3)
    idx = np.flatnonzero(np.array(list(free)))
    A = rng.standard_normal((n, n)) + 4 * n * np.eye(n)
    b = rng.standard_normal(n)
    J0_inv = np.linalg.inv(2 * A)
    history = SecantHistory(n, free)

    def vec(values):
        g = GridFunction(V).vec
        g.FV().NumPy()[:] = 0.0
        g.FV().NumPy()[idx] = values
        return g

    x0 = rng.standard_normal(n)
    for _ in range(n):
        x1 = rng.standard_normal(n)
        history.add(vec(x1), vec(x0), vec(J0_inv @ (A @ x1 - b)), vec(J0_inv @ (A @ x0 - b)))
        x0 = x1
    out = GridFunction(V).vec
    assert history.apply(vec(J0_inv @ (A @ x0 - b)), out)
    x_new = x0 - out.FV().NumPy()[idx]
    assert np.linalg.norm(A @ x_new - b) <= 1e-8 * np.linalg.norm(b)


def test_a_failing_secant_step_falls_back_to_the_chord_step(monkeypatch):
    """A secant step that the monotonicity test rejects is retried as the plain step;
    the solves converge as without acceleration."""
    from workbench.newton import SecantHistory

    def wrong_way(self, g, out):  # a step away from the solution
        if not self._dx:
            return False
        out.data = -3.0 * g
        return True

    monkeypatch.setattr(SecantHistory, "apply", wrong_way)
    plain, *_ = _load_sequence(0, maxh=0.1)
    spoiled, *_ = _load_sequence(5, maxh=0.1)
    assert np.linalg.norm(spoiled - plain) <= 1e-5 * np.linalg.norm(plain)


def test_settings_from_a_scene_config():
    # every newton_<field> parameter of a scene sets that field; the others keep defaults
    from types import SimpleNamespace

    config = SimpleNamespace(newton_rtol=1e-6, newton_reuse=False, newton_secant_pairs=3,
                             steps=10)
    settings = NewtonSettings.from_config(config)
    assert (settings.rtol, settings.reuse, settings.secant_pairs) == (1e-6, False, 3)
    assert settings.max_iterations == NewtonSettings().max_iterations


@pytest.mark.parametrize("name,value", [("refresh", "sometimes"), ("step_reference", "end")])
def test_an_unknown_rule_is_rejected_by_name(name, value):
    with pytest.raises(InputError, match=name):
        NewtonSettings(**{name: value})


def test_a_linear_part_given_as_a_matrix_takes_the_iterations_of_the_whole_form():
    """``R = a(x) + L x + f`` with L assembled once (defined on part of the domain only, so
    its pattern is a strict part of the Jacobian's) iterates exactly as with L in ``a``."""
    from netgen.occ import Glue, OCCGeometry, Rectangle
    from ngsolve import x, y

    left = Rectangle(0.5, 1).Face()
    left.faces.name = "left"
    right = Rectangle(0.5, 1).Face().Move((0.5, 0, 0))
    right.faces.name = "right"
    mesh = Mesh(OCCGeometry(Glue([left, right]), dim=2).GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    nonlinear = (grad(u) * grad(v) + 50 * u**3 * v) * dx
    lin = 30 * (x + y) * grad(u)[0] * v * dx(definedon=mesh.Materials("left"))
    f = LinearForm(V)
    f += -v * dx
    f.Assemble()
    runs = []
    for split in (False, True):
        a = BilinearForm(V)
        a += nonlinear
        L = None
        if split:
            part = BilinearForm(V)
            part += lin
            part.Assemble()
            L = part.mat
        else:
            a += lin
        gf = GridFunction(V)
        stats = Newton(a, f, gf, V.FreeDofs(), "umfpack", linear=L).solve()
        runs.append((stats.residuals, gf.vec.FV().NumPy().copy()))
        if split:
            assert 0 < L.nze < a.mat.nze  # the part's pattern is a strict part
    (res_whole, x_whole), (res_split, x_split) = runs
    assert len(res_split) == len(res_whole) > 2
    assert res_split == pytest.approx(res_whole, rel=1e-8, abs=1e-14)
    assert np.max(np.abs(x_split - x_whole)) < 1e-12 * np.max(np.abs(x_whole))


def test_gmres_solves_a_nonsymmetric_system_to_its_tolerance():
    from workbench.newton import gmres

    rng = np.random.default_rng(3)
    m = np.eye(40) + 0.3 * rng.standard_normal((40, 40)) / np.sqrt(40)
    b = rng.standard_normal(40)
    x, rel, products = gmres(lambda v: m @ v, b, 1e-10, 40)
    assert rel <= 1e-10 and products <= 40
    assert np.linalg.norm(m @ x - b) <= 1e-9 * np.linalg.norm(b)
    _, rel, products = gmres(lambda v: m @ v, b, 1e-10, 3)  # too few products
    assert products == 3 and rel > 1e-10


def _load_step_problem(krylov: int):
    """A nonlinear diffusion solved at load 1, then at load 8 from the first solution
    with the first Jacobian kept: its chord step fails the monotonicity test."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = H1(mesh, order=2, dirichlet=".*")
    u, v = V.TnT()
    load = Parameter(1.0)
    a = BilinearForm(V)
    a += (grad(u) * grad(v) + 200 * u**3 * v + 20 * grad(u)[0] * u * v - load * v) * dx
    gf = GridFunction(V)
    newton = Newton(a, None, gf, V.FreeDofs(), "umfpack", NewtonSettings(krylov=krylov))
    newton.solve()
    load.Set(8.0)
    return newton, gf


def test_krylov_corrections_replace_the_refreshes_of_a_kept_jacobian():
    plain, gf_plain = _load_step_problem(krylov=0)
    stats_plain = plain.solve()
    krylov, gf_krylov = _load_step_problem(krylov=20)
    stats_krylov = krylov.solve()
    assert stats_plain.factorizations >= 1
    assert stats_krylov.factorizations == 0 and krylov.krylov_products > 0
    diff = gf_krylov.vec.FV().NumPy() - gf_plain.vec.FV().NumPy()
    assert np.linalg.norm(diff) <= 1e-7 * np.linalg.norm(gf_plain.vec.FV().NumPy())
