"""Sparse direct solver selection."""

from __future__ import annotations

import functools
import os

#: Solvers in order of preference.  MKL PARDISO (the ``mkl`` extra) first: a new
#: factorisation of the FSI3 Jacobian (k = 3, 54k unknowns, two threads) takes it
#: 1.6 s against UMFPACK's 1.2 s, but a numeric refactorisation of the same
#: pattern, which is what Newton's refreshes are, 0.2 s against 1.0-1.5 s, and a
#: solve 0.13-0.17 s against 0.15-0.21 s.  UMFPACK (always built into NGSolve)
#: otherwise.
PREFERRED_SOLVERS = ("pardiso", "umfpack")


@functools.cache
def solver_available(name: str) -> bool:
    """Whether NGSolve can factorise with ``name`` here (tried on a small Laplacian)."""
    from netgen.geom2d import unit_square
    from ngsolve import H1, BilinearForm, Mesh, dx, grad

    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    fes = H1(mesh, order=2, dirichlet=".*")
    u, v = fes.TnT()
    a = BilinearForm(grad(u) * grad(v) * dx).Assemble()
    try:
        a.mat.Inverse(fes.FreeDofs(), inverse=name)
        return True
    except Exception:  # noqa: BLE001 - any failure means the solver is not usable here
        return False


def direct_solver() -> str:
    """The solver to use: ``FSI_WORKBENCH_SOLVER`` if set and usable, else the first
    usable one of :data:`PREFERRED_SOLVERS` (detected, not assumed)."""
    asked = os.environ.get("FSI_WORKBENCH_SOLVER")
    if asked and solver_available(asked):
        return asked
    return next((name for name in PREFERRED_SOLVERS if solver_available(name)), "umfpack")
