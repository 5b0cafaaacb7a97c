"""The Taylor-Hood pair without spurious pressure modes: corner cells get a velocity bubble."""

import numpy as np
import scipy.linalg as sl
import scipy.sparse as sp
from ngsolve import BilinearForm, Grad, InnerProduct, Mesh, div, dx

from workbench.fluid import FluidModel
from workbench.problem import BoundaryConditions, MonolithicProblem, corner_cells


def _cube_mesh():
    """A cube of fluid, coarse enough that its corners are single cells; open at x = 1."""
    from netgen.occ import Box, OCCGeometry, X

    shape = Box((0, 0, 0), (1, 1, 1))
    shape.faces.Max(X).name = "open"
    shape.mat("fluid")
    return Mesh(OCCGeometry(shape, dim=3).GenerateMesh(maxh=0.5))


def _inf_sup_eigenvalues(V, Q) -> np.ndarray:
    """Eigenvalues of B A^-1 B^T against the pressure mass matrix (rigid walls, one open
    side): their smallest is the squared discrete inf-sup constant."""
    from scipy.sparse.linalg import splu

    u, w = V.TnT()
    p, q = Q.TnT()
    a = BilinearForm(InnerProduct(Grad(u), Grad(w)) * dx).Assemble()
    b = BilinearForm(trialspace=V, testspace=Q)
    b += div(u) * q * dx
    b.Assemble()
    m = BilinearForm(p * q * dx).Assemble()

    def csr(M):
        r, c, v = M.COO()
        return sp.csr_matrix((np.asarray(v), (np.asarray(r), np.asarray(c))),
                             shape=(M.height, M.width))

    free = np.array(list(V.FreeDofs()), dtype=bool)
    A, B = csr(a.mat)[free][:, free], csr(b.mat)[:, free]
    X = splu(A.tocsc()).solve(B.T.toarray())
    return sl.eigh(B @ X, csr(m.mat).toarray(), eigvals_only=True)


def test_corner_cells_get_a_bubble_and_the_pressure_modes_vanish():
    from ngsolve import H1, VectorH1

    mesh = _cube_mesh()
    walls = "|".join(b for b in set(mesh.GetBoundaries()) if b != "open")
    corners = corner_cells(mesh, "fluid")
    assert corners  # the coarse cube has cells with every vertex on its boundary
    problem = MonolithicProblem(mesh, order=2, fluid=FluidModel(rho=1.0, nu=1.0),
                                bcs=BoundaryConditions(velocity_dirichlet=walls), steady=True)
    assert problem.bubble_cells == corners
    V = problem.X.components[problem.fields.index("v")]
    Q = problem.X.components[problem.fields.index("p")]
    plain = VectorH1(mesh, order=2, dirichlet=walls)
    assert V.ndof == plain.ndof + 3 * len(corners)  # one vector bubble per corner cell
    lam_plain = _inf_sup_eigenvalues(plain, H1(mesh, order=1))
    lam = _inf_sup_eigenvalues(V, Q)
    assert lam_plain[0] < 1e-12  # plain P2-P1: a pressure mode no velocity sees
    assert lam[0] > 1e-3  # with the bubbles: none


def test_corner_triangles_leave_the_2d_pair_stable():
    """Why 2D spaces get no bubbles: a square whose two corners are single triangles."""
    from ngsolve import H1, VectorH1
    from ngsolve.meshes import MakeStructured2DMesh

    mesh = MakeStructured2DMesh(quads=False, nx=3, ny=3)
    assert len(corner_cells(mesh, "dom")) == 2
    lam = _inf_sup_eigenvalues(VectorH1(mesh, order=2, dirichlet="bottom|top|left"),
                               H1(mesh, order=1))
    assert lam[0] > 0.1
