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
        Acceleration of the body force (m/s^2), e.g. gravity ``(0, -9.81)``;
        ``None`` for none.
    active_strain:
        Region to a function of time returning the active Green-Lagrange
        strain (a dim x dim CoefficientFunction); regions not listed are passive.
    """

    materials: Mapping[str, object]
    body_force: tuple[float, ...] | None = None
    active_strain: Mapping[str, ActiveStrain] = field(default_factory=dict)

    @property
    def region(self) -> str:
        """Regex of all solid regions."""
        return "|".join(self.materials)


def stress_power(material, d, w, E_active=None):
    """P(F(d)) : grad w."""
    return InnerProduct(first_piola(material, deformation_gradient(d), E_active), Grad(w))


def body_force(material, accel, w):
    """rho_s g . w per reference volume."""
    return material.rho * InnerProduct(CoefficientFunction(tuple(accel)), w)
