"""Sparse direct solver selection."""

from __future__ import annotations

import functools


@functools.lru_cache(maxsize=1)
def direct_solver() -> str:
    """The fastest sparse direct solver NGSolve can use here.

    MKL PARDISO when it actually factors a matrix (the ``mkl`` package is
    installed and NGSolve finds it), UMFPACK otherwise.  Detected by trying,
    not assumed.
    """
    from netgen.geom2d import unit_square
    from ngsolve import H1, BilinearForm, Mesh, dx, grad

    mesh = Mesh(unit_square.GenerateMesh(maxh=0.5))
    fes = H1(mesh, order=1, dirichlet=".*")
    u, v = fes.TnT()
    a = BilinearForm(grad(u) * grad(v) * dx).Assemble()
    try:
        a.mat.Inverse(fes.FreeDofs(), inverse="pardiso")
        return "pardiso"
    except Exception:  # noqa: BLE001 - any failure means PARDISO is not usable here
        return "umfpack"
