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
