"""Hyperelastic solids, each defined by its strain-energy density.

A material is a small frozen dataclass with a density ``rho`` (kg/m^3) and an
``energy(F, E_active=None)`` method returning the strain energy per unit
reference volume as an NGSolve CoefficientFunction of the deformation gradient
``F``.  The first Piola-Kirchhoff stress follows by symbolic differentiation,
:func:`first_piola`, so a new material is one energy function.

``E_active`` is an active (eigen)strain: the energy is evaluated at the
elastic part ``E - E_active`` of the Green-Lagrange strain, so the stress is
``S = dW/dE (E - E_active)`` -- the hook actuators use (piezo fibres,
muscles).  Materials that depend on invariants (Neo-Hooke, Yeoh) take the
active part as a multiplicative stretch instead; see their docstrings.

Two-dimensional meshes are plane strain (the out-of-plane stretch is 1)
unless a material says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ngsolve import CoefficientFunction, Det, Id, InnerProduct, Inv, OuterProduct, Trace, log, sqrt

from .kinematics import green_lagrange


def lame(E: float, nu: float) -> tuple[float, float]:
    """Lame constants (mu, lambda) from Young's modulus and Poisson's ratio."""
    return E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))


def first_piola(material, F, E_active=None):
    """First Piola-Kirchhoff stress P = dW/dF, by symbolic differentiation."""
    Fv = F.MakeVariable()
    return material.energy(Fv, E_active).Diff(Fv)


def strain_energy(material, E, E_active=None):
    """W as a function of the Green-Lagrange strain ``E`` (a dim x dim CoefficientFunction).

    The same energy as ``material.energy(F)`` at any F with F^T F = I + 2E
    (every material here is frame-indifferent), for the Hu-Washizu solid form
    (:mod:`workbench.problem`), where the strain is a field of its own.
    """
    dim = E.dims[0]
    return material.energy_C(Id(dim) + 2 * E, E_active)


def _active(F, E_active):
    E = green_lagrange(F)
    return E if E_active is None else E - E_active


@dataclass(frozen=True)
class _Isotropic:
    """An isotropic material given by its Lame constants ``mu``, ``lam`` (Pa) and ``rho``."""

    mu: float
    lam: float
    rho: float = 0.0

    @classmethod
    def from_young(cls, E: float, nu: float, rho: float = 0.0):
        """From Young's modulus (Pa) and Poisson's ratio."""
        mu, lam = lame(E, nu)
        return cls(mu, lam, rho)

    @classmethod
    def from_shear(cls, mu: float, nu: float, rho: float = 0.0):
        """From the shear modulus (Pa) and Poisson's ratio (the Turek-Hron data)."""
        return cls(mu, 2 * mu * nu / (1 - 2 * nu), rho)


@dataclass(frozen=True)
class StVenantKirchhoff(_Isotropic):
    """St. Venant-Kirchhoff: W = mu E:E + lambda/2 tr(E)^2."""

    def energy(self, F, E_active=None):
        return self._of_strain(_active(F, E_active))

    def energy_C(self, C, E_active=None):
        return self._of_strain(_active_C(C, E_active))

    def _of_strain(self, E):
        return self.mu * InnerProduct(E, E) + 0.5 * self.lam * Trace(E) ** 2


def _active_C(C, E_active):
    E = 0.5 * (C - Id(C.dims[0]))
    return E if E_active is None else E - E_active


def _invariants(F, E_active):
    """(I1 of C, J) including the plane-strain out-of-plane stretch.

    An active strain enters multiplicatively, F_e = F F_a^{-1} with
    F_a = sqrt(I + 2 E_active) approximated by I + E_active (small active strains).
    """
    dim = F.dims[0]
    Fe = F if E_active is None else F * Inv(Id(dim) + E_active)
    C = Fe.trans * Fe
    return Trace(C) + (3 - dim), Det(Fe)


def _invariants_C(C, E_active):
    """(I1, J) as :func:`_invariants`, from the right Cauchy-Green tensor C (J = sqrt det C)."""
    dim = C.dims[0]
    if E_active is not None:
        Fa_inv = Inv(Id(dim) + E_active)
        C = Fa_inv.trans * C * Fa_inv
    return Trace(C) + (3 - dim), sqrt(Det(C))


@dataclass(frozen=True)
class NeoHooke(_Isotropic):
    """Compressible Neo-Hooke: W = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2."""

    def energy(self, F, E_active=None):
        return self._of_invariants(*_invariants(F, E_active))

    def energy_C(self, C, E_active=None):
        return self._of_invariants(*_invariants_C(C, E_active))

    def _of_invariants(self, I1, J):
        return 0.5 * self.mu * (I1 - 3) - self.mu * log(J) + 0.5 * self.lam * log(J) ** 2


@dataclass(frozen=True)
class Yeoh:
    """Yeoh: W = sum_i C_i (I1bar - 3)^i + kappa/2 (J - 1)^2, I1bar = J^(-2/3) I1.

    ``c1, c2, c3`` (Pa) are the deviatoric coefficients, ``kappa`` (Pa) the
    bulk modulus of the volumetric penalty (choose kappa >> c1 for a nearly
    incompressible silicone).
    """

    c1: float
    c2: float = 0.0
    c3: float = 0.0
    kappa: float = 0.0
    rho: float = 0.0

    def energy(self, F, E_active=None):
        return self._of_invariants(*_invariants(F, E_active))

    def energy_C(self, C, E_active=None):
        return self._of_invariants(*_invariants_C(C, E_active))

    def _of_invariants(self, I1, J):
        x = J ** (-2.0 / 3.0) * I1 - 3
        return self.c1 * x + self.c2 * x**2 + self.c3 * x**3 + 0.5 * self.kappa * (J - 1) ** 2


@dataclass(frozen=True)
class OrthotropicSVK:
    """Orthotropic St. Venant-Kirchhoff: W = 1/2 E : C : E, axes aligned with x, y (, z).

    ``stiffness`` is the Voigt stiffness matrix (Pa) with engineering shear
    strains: 3x3 (xx, yy, xy) in 2D, 6x6 (xx, yy, zz, yz, xz, xy) in 3D.  Use
    :meth:`plane_stress` for a laminate ply in 2D and :meth:`from_engineering`
    in 3D.
    """

    stiffness: tuple
    rho: float = 0.0

    @classmethod
    def plane_stress(cls, Ex: float, Ey: float, nu_xy: float, G: float,
                     rho: float = 0.0) -> OrthotropicSVK:
        """Plane-stress reduced stiffness of an orthotropic ply (nu_yx = nu_xy Ey / Ex)."""
        nu_yx = nu_xy * Ey / Ex
        den = 1 - nu_xy * nu_yx
        Q = ((Ex / den, nu_yx * Ex / den, 0.0), (nu_yx * Ex / den, Ey / den, 0.0),
             (0.0, 0.0, G))
        return cls(Q, rho)

    @classmethod
    def from_engineering(cls, Ex, Ey, Ez, nu_xy, nu_xz, nu_yz, Gxy, Gxz, Gyz,
                         rho: float = 0.0) -> OrthotropicSVK:
        """3D stiffness from the engineering constants (compliance inverted)."""
        S = np.zeros((6, 6))
        S[0, 0], S[1, 1], S[2, 2] = 1 / Ex, 1 / Ey, 1 / Ez
        S[0, 1] = S[1, 0] = -nu_xy / Ex
        S[0, 2] = S[2, 0] = -nu_xz / Ex
        S[1, 2] = S[2, 1] = -nu_yz / Ey
        S[3, 3], S[4, 4], S[5, 5] = 1 / Gyz, 1 / Gxz, 1 / Gxy
        C = np.linalg.inv(S)
        return cls(tuple(tuple(float(c) for c in row) for row in C), rho)

    def energy(self, F, E_active=None):
        return self._of_strain(_active(F, E_active))

    def energy_C(self, C, E_active=None):
        return self._of_strain(_active_C(C, E_active))

    def _of_strain(self, E):
        dim = E.dims[0]
        if dim == 2:
            e = [E[0, 0], E[1, 1], 2 * E[0, 1]]
        else:
            e = [E[0, 0], E[1, 1], E[2, 2], 2 * E[1, 2], 2 * E[0, 2], 2 * E[0, 1]]
        C = self.stiffness
        n = len(e)
        if len(C) != n:
            raise ValueError(f"stiffness is {len(C)}x{len(C)}, a {dim}D mesh needs {n}x{n}")
        W = CoefficientFunction(0.0)
        for i in range(n):
            for j in range(n):
                if C[i][j] != 0.0:
                    W = W + 0.5 * C[i][j] * e[i] * e[j]
        return W



@dataclass(frozen=True, eq=False)
class Predeformed:
    """A material seen from a deformed configuration of it: the mesh of a remeshed solid.

    A solid remeshed in its current configuration (:mod:`workbench.remesh`)
    has a mesh that is no longer its stress-free configuration.  With
    ``F_ref`` the deformation gradient from the stress-free configuration to
    the mesh (a dim x dim CoefficientFunction, e.g. a GridFunction of
    discontinuous matrices) and ``J_ref = det F_ref``, a deformation ``F``
    measured from the mesh is ``F F_ref`` from the stress-free state, and
    per unit volume of the mesh

    * the energy is ``W(F F_ref) / J_ref`` (the stress this gives,
      ``P(F F_ref) F_ref^T / J_ref``, tests ``grad w`` on the mesh),
    * the density is ``rho / J_ref`` (the mass is conserved).

    Everything that integrates ``energy`` and ``rho`` over the mesh is thus
    the same integral over the stress-free configuration.  The active strain
    stays measured from the stress-free state.
    """

    material: object
    F_ref: object

    @property
    def J_ref(self):
        return Det(self.F_ref)

    @property
    def rho(self):
        return self.material.rho / self.J_ref

    def energy(self, F, E_active=None):
        return self.material.energy(F * self.F_ref, E_active) / self.J_ref

    def energy_C(self, C, E_active=None):
        Fr = self.F_ref
        return self.material.energy_C(Fr.trans * C * Fr, E_active) / self.J_ref


@dataclass(frozen=True)
class Membrane:
    """A thin stiff layer carried as a membrane on a (possibly internal) boundary.

    St. Venant-Kirchhoff in plane stress, per unit reference area:
    ``W = t (mu E_s : E_s + lambda_s / 2 tr(E_s)^2)``, ``lambda_s = 2 mu lambda /
    (lambda + 2 mu)``, with the membrane strain ``E_s = (P C_s P - P) / 2`` of
    the surface deformation gradient ``F_s`` (``C_s = F_s^T F_s``,
    ``P = I - N N^T``).  On a 2D mesh the boundary is a line and the layer a
    plate in cylindrical bending: ``W = t E / (2 (1 - nu^2)) E_tt^2``.  The
    layer's own bending stiffness (order t^3) is left out: meant for layers
    far thinner than the solid they sit in.

    Attributes
    ----------
    E, nu:
        Young's modulus (Pa) and Poisson's ratio.
    thickness:
        Layer thickness t (m).
    rho:
        Density (kg/m^3); the layer's mass per area is ``rho t``.
    """

    E: float
    nu: float
    thickness: float
    rho: float = 0.0

    def energy(self, Fs, N):
        """Membrane energy per unit reference area of the surface deformation gradient."""
        Es = self.strain(Fs, N)
        mu, lam_s = self._lame_s()
        return self.thickness * (mu * InnerProduct(Es, Es) + 0.5 * lam_s * Trace(Es) ** 2)

    @staticmethod
    def projector(N):
        """``P = I - N N^T``, the projection onto the layer's tangent plane (normal N)."""
        return Id(N.dim) - OuterProduct(N, N)

    @staticmethod
    def strain(Fs, N):
        """The membrane strain ``E_s = (P C_s P - P) / 2`` of ``F_s`` (reference normal N)."""
        P = Membrane.projector(N)
        return 0.5 * (P * Fs.trans * Fs * P - P)

    def compliance(self, S, N):
        """The strain of the stress ``S`` (per unit thickness): the inverse of
        ``S = 2 mu E_s + lambda_s tr(E_s) P`` on the tangent plane, and ``1 / (2 mu)``
        on S's normal parts (which a mixed form with this compliance drives to zero)."""
        P = self.projector(N)
        mu, lam_s = self._lame_s()
        return (S - lam_s / (2 * mu + (N.dim - 1) * lam_s) * Trace(P * S) * P) / (2 * mu)

    def _lame_s(self) -> tuple[float, float]:
        """mu and the plane-stress lambda_s = 2 mu lambda / (lambda + 2 mu)."""
        mu, lam = lame(self.E, self.nu)
        return mu, 2 * mu * lam / (lam + 2 * mu)

    @property
    def mass_per_area(self) -> float:
        """rho t (kg/m^2)."""
        return self.rho * self.thickness
