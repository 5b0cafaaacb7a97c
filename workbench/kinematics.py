"""Kinematics of the reference (ALE) configuration.

All fields live on the undeformed mesh.  ``d`` is the displacement (of the
solid, and of the mesh in the fluid); ``F = I + grad d`` maps reference to
current configuration.
"""

from __future__ import annotations

from ngsolve import CoefficientFunction, Det, Grad, Id, Inv


def deformation_gradient(d):
    """F = I + grad d."""
    return Id(d.dim) + Grad(d)


def green_lagrange(F):
    """E = (F^T F - I) / 2."""
    return 0.5 * (F.trans * F - Id(F.dims[0]))


class MeshMap:
    """F, J and F^{-1} of a displacement field; the identity map when ``d`` is None.

    Fluid-only runs have no displacement: their forms use the identity map,
    so one set of ALE forms serves fixed and moving meshes.
    """

    def __init__(self, d, dim: int):
        if d is None:
            self.F = Id(dim)
            self.J = CoefficientFunction(1.0)
            self.Finv = Id(dim)
        else:
            self.F = deformation_gradient(d)
            self.J = Det(self.F)
            self.Finv = Inv(self.F)


def surface_deformation_gradient(d):
    """F_s = I + grad_s d on a boundary: F applied to the tangent plane only.

    ``grad_s d = grad d (I - N N^T)`` is the surface gradient of the trace of
    ``d``; boundary integrands can evaluate it although the full gradient is
    not available there.  ``F_s t = F t`` for every tangent ``t`` and
    ``F_s N = N``.
    """
    return Id(d.dim) + Grad(d).Trace()


def area_vector(d, dim: int, N=None):
    """cof(F) N = J F^{-T} N on a boundary (Nanson: n da = J F^{-T} N dA).

    The current normal times the ratio of current to reference area element.
    Depends only on the tangential derivatives of ``d``, so it is computed
    from :func:`surface_deformation_gradient`; the identity map gives N.
    ``N`` is the reference unit normal (default: the mesh's boundary normal,
    whose orientation is the mesh's; see :func:`outward_normal`).
    """
    from ngsolve import specialcf

    if N is None:
        N = specialcf.normal(dim)
    if d is None:
        return N
    return cofactor(surface_deformation_gradient(d), dim) * N


def cofactor(F, dim: int):
    """cof(F) = det(F) F^{-T}, from the entries of F (no inverse).

    The surface deformation gradient of a boundary turned by 90 degrees is
    singular (its tangent is mapped onto the reference normal); there
    ``Det(F) * Inv(F).trans`` is 0 * inf, NaN, and near it large round-off,
    while the cofactor, a polynomial in the entries, stays exact.
    """
    if dim == 2:
        return CoefficientFunction((F[1, 1], -F[1, 0], -F[0, 1], F[0, 0]), dims=(2, 2))

    def col(j):
        return [F[i, j] for i in range(3)]

    def cross(a, b):
        return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

    cols = [cross(col(1), col(2)), cross(col(2), col(0)), cross(col(0), col(1))]
    return CoefficientFunction(tuple(cols[j][i] for i in range(3) for j in range(3)),
                               dims=(3, 3))


def outward_normal(mesh, boundaries: str, materials: str):
    """The unit normal on ``boundaries`` pointing out of the regions ``materials``.

    The mesh's boundary normal points out of the domain on outer boundaries
    but has the orientation of the boundary's surface elsewhere (holes,
    interfaces), which may differ from face to face.  For every boundary
    element the centroid is pushed a small distance along the mesh normal
    and tested for lying in ``materials``; the sign found is kept per element
    (a piecewise-constant surface field).  Raises ValueError when an element
    has ``materials`` on both sides or on neither.
    """
    import numpy as np
    from ngsolve import (
        BND,
        ET,
        CoefficientFunction,
        ElementId,
        GridFunction,
        IntegrationRule,
        SurfaceL2,
        specialcf,
        x,
        y,
        z,
    )

    dim = mesh.dim
    kinds = (ET.SEGM,) if dim == 2 else (ET.TRIG, ET.QUAD)  # 3D: faces of tets and prisms
    # one point per boundary element, in element order
    pts = mesh.MapToAllElements({et: IntegrationRule(et, 1) for et in kinds}, BND)
    X = np.asarray(CoefficientFunction((x, y, z)[:dim])(pts)).reshape(-1, dim)
    n = np.asarray(specialcf.normal(dim)(pts)).reshape(-1, dim)
    mask = np.asarray(mesh.BoundaryCF({boundaries: 1.0}, default=0.0)(pts)).ravel() > 0.5
    if not mask.any():
        raise ValueError(f"no boundary matches {boundaries!r}")
    inside = mesh.MaterialCF({materials: 1.0}, default=0.0)
    # a fifth of the element: past the chord of a coarse curved boundary, inside thin walls
    eps = 0.2 * np.asarray(specialcf.mesh_size(pts)).ravel()
    space = SurfaceL2(mesh, order=0, definedon=mesh.Boundaries(boundaries))
    sign = GridFunction(space)
    for i in np.flatnonzero(mask):
        found = []
        for s in (1.0, -1.0):
            mp = mesh(*(X[i] - s * eps[i] * n[i]))
            if mp.nr >= 0 and inside(mp) > 0.5:  # the material is behind: s n points out
                found.append(s)
        if len(found) != 1:
            name = mesh.GetBoundaries()[mesh[ElementId(BND, int(i))].index]
            raise ValueError(f"boundary {name!r} at {tuple(np.round(X[i], 6))}: cannot orient "
                             f"its normal out of {materials!r} (found {found})")
        sign.vec[space.GetDofNrs(ElementId(BND, int(i)))[0]] = found[0]
    return sign * specialcf.normal(dim)
