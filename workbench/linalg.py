"""Sparse direct solver selection."""

from __future__ import annotations

import functools
import os

#: Solver used when none is asked for: UMFPACK (always built into NGSolve).
#: MKL PARDISO (the ``mkl`` extra, ``FSI_WORKBENCH_SOLVER=pardiso``) refactorises
#: the FSI3 Jacobian (k = 3, 54k unknowns) numerically in 0.2 s against UMFPACK's
#: 1.0-1.5 s, but its static pivoting perturbs the tiny pivots of the mesh
#: extension's rows (weighted by 1e-12, :data:`workbench.extension.SCALE`): on
#: FSI2 a refreshed Jacobian then gave a Newton correction 500 times too large
#: (|du| 117 against 0.22) although the linear residual was 1e-12, and the run
#: stopped at t = 1.8 s, where UMFPACK's partial pivoting carries on.
DEFAULT_SOLVER = "umfpack"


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
    """The solver to use: ``FSI_WORKBENCH_SOLVER`` if set and usable (detected, not
    assumed), else the default."""
    name = os.environ.get("FSI_WORKBENCH_SOLVER", DEFAULT_SOLVER)
    return name if solver_available(name) else DEFAULT_SOLVER
