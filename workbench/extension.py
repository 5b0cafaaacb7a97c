"""Mesh extension: how the fluid mesh follows the solid.

In the fluid the displacement unknown carries no physics; it extends the
solid's interface displacement into the fluid so that the ALE map stays
regular.  An extension is a function ``(d, z, mesh) -> integrand`` over the
fluid region, registered by name in :data:`EXTENSIONS`.

The integrand is scaled by a tiny factor :data:`SCALE`: the interface rows
of the displacement are shared with the solid's kinematic equation, and the
extension must not perturb it.  The scaling leaves the extension itself
unchanged (its rows are homogeneous).

NGSolve is imported inside the operators, so that scene configurations can
list :data:`EXTENSIONS` as their choices without loading it.
"""

from __future__ import annotations

from collections.abc import Callable

#: Weight of the extension rows relative to the physical equations.
SCALE = 1e-12

Extension = Callable[..., object]
EXTENSIONS: dict[str, Extension] = {}


def register(name: str, linear: bool = False):
    """Decorator adding an extension operator to :data:`EXTENSIONS`; ``linear``: its
    integrand is linear in ``d`` (the problem then assembles its matrix once)."""

    def deco(fn: Extension) -> Extension:
        fn.linear = linear
        EXTENSIONS[name] = fn
        return fn

    return deco


@register("harmonic", linear=True)
def harmonic(d, z, mesh):
    """Plain harmonic extension: (grad d, grad z)."""
    from ngsolve import Grad, InnerProduct

    return SCALE * InnerProduct(Grad(d), Grad(z))


@register("harmonic_meshdep", linear=True)
def harmonic_meshdep(d, z, mesh):
    """Harmonic extension with stiffness 1/h: small elements (near the solid) move stiffly.

    The larger elements away from the interface absorb the deformation, which
    keeps the finely resolved boundary layer next to the solid intact.
    """
    from ngsolve import Grad, InnerProduct, specialcf

    h = specialcf.mesh_size
    return SCALE * (1.0 / h) * InnerProduct(Grad(d), Grad(z))


@register("harmonic_meshdep2", linear=True)
def harmonic_meshdep2(d, z, mesh):
    """Harmonic extension with stiffness h_min / h^2: stiffening grows with the square.

    The smallest elements (h = h_min, e.g. at the corners of a solid) are as
    stiff as with :func:`harmonic_meshdep`, larger ones much softer, so that a
    large motion of a refined corner is carried by the coarse far field.
    """
    from ngsolve import Grad, InnerProduct, specialcf

    h = specialcf.mesh_size
    return SCALE * (smallest_element_size(mesh) / h**2) * InnerProduct(Grad(d), Grad(z))


@register("harmonic_jacobian")
def harmonic_jacobian(d, z, mesh):
    """Harmonic extension with stiffness 1/(h J^2), J = det(I + grad d): nonlinear.

    As :func:`harmonic_meshdep`, and cells that the motion compresses stiffen
    as their area (volume) shrinks, so a thin edge sweeping through the fluid
    (the tail tip of a plate) pushes its neighbours along instead of
    crushing them.  The stiffness depends on the displacement, so Newton
    linearises it with the rest of the system.
    """
    from ngsolve import Det, Grad, Id, InnerProduct, specialcf

    h = specialcf.mesh_size
    J = Det(Id(mesh.dim) + Grad(d))
    return SCALE * (1.0 / (h * J * J)) * InnerProduct(Grad(d), Grad(z))


@register("pseudo_solid")
def pseudo_solid(d, z, mesh):
    """Neo-Hookean pseudo-solid with stiffness 1/h: P(F) : grad z, F = I + grad d.

    W = (tr C - dim - 2 ln J) / 2 + (ln J)^2 / 2 (shear modulus and Lame
    constant 1, scaled by 1/h as :func:`harmonic_meshdep`).  Unlike the
    harmonic extensions it is frame-indifferent: a finite rotation of the
    cells next to the solid costs no energy, so the fluid at the tip of a
    thin plate that rotates as it sweeps turns with it instead of being
    sheared, and the log J terms resist compression without bound.  For
    small motions it is linear elasticity with Poisson ratio 1/4 (2D).
    """
    from ngsolve import Det, Grad, Id, InnerProduct, Inv, log, specialcf

    h = specialcf.mesh_size
    F = Id(mesh.dim) + Grad(d)
    J = Det(F)
    Finv_T = Inv(F).trans
    P = F - Finv_T + log(J) * Finv_T
    return SCALE * (1.0 / h) * InnerProduct(P, Grad(z))


def smallest_element_size(mesh) -> float:
    """The smallest ``specialcf.mesh_size`` over the mesh's elements."""
    import numpy as np
    from ngsolve import ET, VOL, IntegrationRule, specialcf

    et = ET.TRIG if mesh.dim == 2 else ET.TET
    pts = mesh.MapToAllElements({et: IntegrationRule(et, 0)}, VOL)
    return float(np.min(np.asarray(specialcf.mesh_size(pts))))


def get_extension(name: str) -> Extension:
    """The extension operator registered as ``name``."""
    try:
        return EXTENSIONS[name]
    except KeyError:
        raise KeyError(f"unknown mesh extension {name!r}; known: {sorted(EXTENSIONS)}") from None
