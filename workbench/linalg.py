"""Sparse direct solver selection."""

from __future__ import annotations

import functools
import os

#: Solvers in order of preference; the first that works here is the default.  MKL
#: PARDISO (the ``mkl`` package) refactorises numerically, reusing its analysis:
#: on the fish's Jacobian (2D, 20 894 unknowns) 0.87 s new and 0.2 s refactorised
#: against UMFPACK's 7.3 s either way, on the Turek-Hron FSI3 one (k = 3, 54k
#: unknowns) 0.2 s against 1.0-1.5 s.  Its static pivoting needs the
#: row-equilibrated Jacobian (:class:`workbench.newton.Newton`): on the raw one,
#: with the mesh extension's rows weighted by 1e-12, an FSI2 Newton correction
#: came out 500 times too large at t = 1.8 s.  UMFPACK is always built into NGSolve.
PREFERENCE = ("pardiso", "umfpack")

#: Options handed to a solver with each factorisation.  PARDISO: no iterative
#: refinement of the solves (NGSolve asks for up to 16 steps).  On the
#: row-equilibrated FSI3 Jacobian (k = 3, 54k unknowns, no perturbed pivots) one solve
#: takes 0.022 s without refinement against 0.123 s with it, with relative linear
#: residuals of 7e-11 and 1e-11 -- far below what a Newton correction needs.  Where a
#: Jacobian needs refinement (the fish's at some states), Newton refines its solves
#: itself, and only there (:meth:`workbench.newton.Newton.apply_inverse`).
SOLVER_FLAGS = {"pardiso": {"refinement": 0}}

#: Fill-reducing ordering by mesh dimension, where it differs from the solver's own.
#: PARDISO's (as NGSolve sets it) is minimum degree; METIS's nested dissection fills
#: less in 3D: the 3D fish's numeric refactorisation (55 265 unknowns, 17.8 million
#: entries) takes about 14 s against 29 s, its solves the same.  In 2D neither wins on
#: every scene.  Measured by ``python -m studies.orderings``: docs/performance.md.
ORDERINGS = {"pardiso": {3: "metis"}}
#: The environment variable choosing PARDISO's ordering for every dimension instead.
ORDERING_VARIABLE = "FSI_WORKBENCH_ORDERING"
#: The orderings it may name.
PARDISO_ORDERINGS = ("minimum_degree", "metis", "parallel_metis")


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


def factorize(mat, freedofs, name: str, dim: int = 2):
    """The factorisation of ``mat`` on ``freedofs`` by solver ``name``, with its
    :data:`SOLVER_FLAGS` and the ordering :data:`ORDERINGS` gives a mesh of dimension
    ``dim`` (PARDISO: or the one :data:`ORDERING_VARIABLE` names; another value raises
    :class:`~workbench.errors.InputError`)."""
    flags = dict(SOLVER_FLAGS.get(name, {}))
    ordering = ORDERINGS.get(name, {}).get(dim)
    chosen = os.environ.get(ORDERING_VARIABLE)
    if chosen and name == "pardiso":
        if chosen not in PARDISO_ORDERINGS:
            from .errors import InputError

            raise InputError(ORDERING_VARIABLE, chosen, "one of " + ", ".join(PARDISO_ORDERINGS))
        ordering = chosen
    if ordering:
        flags["ordering"] = ordering
    if flags:
        from pyngcore import Flags

        mat.inverse_flags = Flags(flags)
    return mat.Inverse(freedofs, inverse=name)


def default_solver() -> str:
    """The first solver of :data:`PREFERENCE` that works here (detected, not assumed)."""
    return next((n for n in PREFERENCE if solver_available(n)), PREFERENCE[-1])


def direct_solver() -> str:
    """The solver to use: ``FSI_WORKBENCH_SOLVER`` if set and usable, else the default."""
    name = os.environ.get("FSI_WORKBENCH_SOLVER")
    return name if name and solver_available(name) else default_solver()
