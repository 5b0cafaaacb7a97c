"""Kinematics of the reference (ALE) configuration.

All fields live on the undeformed mesh.  ``d`` is the displacement (of the
solid, and of the mesh in the fluid); ``F = I + grad d`` maps reference to
current configuration.
"""

from __future__ import annotations

from ngsolve import Det, Grad, Id, Inv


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
        from ngsolve import CoefficientFunction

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
    Fs = surface_deformation_gradient(d)
    return Det(Fs) * Inv(Fs).trans * N


def outward_normal(mesh, boundaries: str, materials: str):
    """The unit normal on ``boundaries`` pointing out of the regions ``materials``.

    The mesh's boundary normal points out of the domain on outer boundaries
    but has the orientation of the boundary's edge or face elsewhere (holes,
    interfaces).  Per boundary name, a few points are pushed a small
    distance along the mesh normal and tested for lying in ``materials``;
    the sign found is applied to the whole boundary name.  Raises
    ValueError when a name has both orientations or touches no such region.
    """
    import numpy as np
    from ngsolve import BND, ET, CoefficientFunction, Integrate, IntegrationRule, specialcf, x, y, z

    dim = mesh.dim
    et = ET.SEGM if dim == 2 else ET.TRIG
    pts = mesh.MapToAllElements({et: IntegrationRule(et, 1)}, BND)
    X = np.asarray(CoefficientFunction((x, y, z)[:dim])(pts)).reshape(-1, dim)
    n = np.asarray(specialcf.normal(dim)(pts)).reshape(-1, dim)
    inside = mesh.MaterialCF({materials: 1.0}, default=0.0)
    size = Integrate(CoefficientFunction(1.0), mesh) ** (1.0 / dim)
    eps = 1e-5 * size
    signs = {}
    for name in sorted(set(mesh.GetBoundaries())):
        if not _matches(boundaries, name):
            continue
        mask = np.asarray(mesh.BoundaryCF({name: 1.0}, default=0.0)(pts)).ravel() > 0.5
        found = set()
        for Xi, ni in list(zip(X[mask], n[mask], strict=True))[:: max(1, mask.sum() // 8)]:
            for sign in (1.0, -1.0):
                mp = mesh(*(Xi - sign * eps * ni))
                if mp.nr >= 0 and inside(mp) > 0.5:  # the material is behind: sign n is out
                    found.add(sign)
        if len(found) != 1:
            raise ValueError(f"boundary {name!r}: cannot orient its normal out of "
                             f"{materials!r} (found {sorted(found)})")
        signs[name] = found.pop()
    if not signs:
        raise ValueError(f"no boundary matches {boundaries!r}")
    return mesh.BoundaryCF(signs, default=0.0) * specialcf.normal(dim)


def _matches(regex: str, name: str) -> bool:
    import re

    return re.fullmatch(regex, name) is not None
