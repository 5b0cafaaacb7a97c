"""Newton: the round-off floor of the residual is not mistaken for divergence."""

import numpy as np
import pytest
from netgen.geom2d import unit_square
from ngsolve import H1, BilinearForm, GridFunction, LinearForm, Mesh, dx, grad

from workbench.errors import NewtonDivergence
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
