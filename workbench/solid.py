"""Hyperelastic solid in the reference configuration (total Lagrangian).

Momentum: rho_s dv/dt . w + P(F) : grad w = rho_s g . w, kinematics
dd/dt = v.  ``P`` is the first Piola-Kirchhoff stress of the region's
material (:mod:`workbench.materials`), evaluated at the elastic strain when
an active strain is given.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from ngsolve import CoefficientFunction, Grad, InnerProduct

from .kinematics import deformation_gradient
from .materials import first_piola

#: An active strain as a function of a time CoefficientFunction (an NGSolve Parameter).
ActiveStrain = Callable[[object], CoefficientFunction]


@dataclass(frozen=True)
class SolidModel:
    """A solid made of one or more regions, each with its own material.

    Attributes
    ----------
    materials:
        Region (material name of the mesh) to material; each material has a
        density ``rho`` and an ``energy``.
    body_force:
        Body force per unit mass (m/s^2): a constant vector such as gravity
        ``(0, -9.81)``, or a function of the time Parameter returning a
        vector CoefficientFunction; ``None`` for none.
    active_strain:
        Region to a function of time returning the active Green-Lagrange
        strain (a dim x dim CoefficientFunction); regions not listed are passive.
    """

    materials: Mapping[str, object]
    body_force: tuple[float, ...] | Callable | None = None
    active_strain: Mapping[str, ActiveStrain] = field(default_factory=dict)

    @property
    def region(self) -> str:
        """Regex of all solid regions."""
        return "|".join(self.materials)


def stress_power(material, d, w, E_active=None):
    """P(F(d)) : grad w."""
    return InnerProduct(first_piola(material, deformation_gradient(d), E_active), Grad(w))


def body_force(material, accel, w):
    """rho_s g . w per reference volume (``accel`` a vector CoefficientFunction)."""
    return material.rho * InnerProduct(accel, w)


def time_function(f) -> Callable | None:
    """A load given as None, a constant vector, a CoefficientFunction or a function of time,
    as a function of the time Parameter (or None)."""
    if f is None or callable(f) and not isinstance(f, CoefficientFunction):
        return f
    cf = f if isinstance(f, CoefficientFunction) else CoefficientFunction(tuple(f))
    return lambda t: cf
