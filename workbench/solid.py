"""Hyperelastic solid in the reference configuration (total Lagrangian).

Momentum: rho_s dv/dt . w + P(F) : grad w = rho_s g . w, kinematics
dd/dt = v.  ``P`` is the first Piola-Kirchhoff stress of the region's
material (:mod:`workbench.materials`), evaluated at the elastic strain when
an active strain is given.

Pair forces (:class:`PairForce`) pull two attachment regions of the solid
towards each other -- muscles, tendons, cables that are not meshed.  Their
direction follows the deformation: it is the line between the two regions'
current centroids, taken from the state at the start of each time step
(lagged by one step; steady solves take it from the state they start from).

Surface loads and layers live on boundaries of the solid:

* ``pressure``: a follower pressure ``p(t)`` on boundaries (a gas in a
  cavity, an inflated chamber) acting along the current normal on the
  current area, ``-p cof(F) N`` per reference area; ``N`` is the outward
  normal of the solid.  The load depends on ``d`` and enters the Jacobian.
* ``membranes``: a thin stiff layer (paper, fabric, a foil) on a boundary or
  an internal interface between solid regions, as a
  :class:`~workbench.materials.Membrane` energy on the surface deformation
  gradient, with its mass in the inertia and the body force.
* ``contact``: :class:`PenaltyContact` between two boundaries of the solid
  that may touch (the facing walls of an inflating actuator).
* ``ties``: :class:`Tie` springs bridging a gap between two boundaries
  (material a plane section cuts away, e.g. the walls beside a channel).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from ngsolve import CoefficientFunction, Grad, InnerProduct, Inv

from .kinematics import area_vector, deformation_gradient, surface_deformation_gradient
from .materials import first_piola

#: An active strain as a function of a time CoefficientFunction (an NGSolve Parameter).
ActiveStrain = Callable[[object], CoefficientFunction]

#: A pressure (Pa) as a function of the time Parameter returning a scalar CoefficientFunction.
PressureLoad = Callable[[object], CoefficientFunction]


@dataclass(frozen=True)
class PairForce:
    """Equal and opposite forces pulling two attachment regions of the solid together.

    Each force is spread uniformly over its region's reference area (volume
    in 3D) and points to the other region's current centroid.

    Attributes
    ----------
    first, second:
        Material names of the two attachment regions (both solid regions).
    magnitude:
        Function of the time Parameter returning a scalar CoefficientFunction:
        the pull (N; N per unit depth in 2D), positive towards each other.
    """

    first: str
    second: str
    magnitude: Callable[[object], CoefficientFunction]


@dataclass(frozen=True)
class PenaltyContact:
    """Frictionless penalty contact of boundary ``master`` against boundary ``minion``.

    Every integration point of ``master`` is paired with the closest point
    of ``minion`` in the deformed configuration (NGSolve's
    ``ContactBoundary``); the penetration ``g = (x_master - x_minion) . n``
    along the master's current outward normal ``n`` (``cof(F) N``
    normalised: walls that have turned with the bending actuator are measured
    across, not along the reference normal) is penalised by the pressure
    ``stiffness * max(g, 0)`` per reference area along ``n``, acting on both
    sides.  The pairs are
    searched again at the start of every time step (and load increment)
    and kept during its Newton iterations, so the sliding within one step
    must be small; the contact force is implicit.

    Attributes
    ----------
    master, minion:
        Boundary regexes; their outward normals face each other.
    stiffness:
        Penalty (Pa/m): a contact pressure p penetrates p / stiffness.
    search_distance:
        Largest distance (m) at which pairs are formed (at least the
        distance the walls close within one step).
    """

    master: str
    minion: str
    stiffness: float
    search_distance: float


@dataclass(frozen=True)
class Tie:
    """An elastic bridge across the gap between boundaries ``master`` and ``minion`` (2D).

    Each integration point of ``master`` is tied to the closest point of
    ``minion`` in the reference configuration (the pairs never change): the
    two ends of a short block of material bridging the gap.  Its deformation
    gradient is ``F_b = [t | g] [T | G]^-1`` from the master's tangent ``T``
    and the gap vector ``G`` (minion to master point), turned and stretched
    to ``t`` and ``g``; with ``R_b`` the rotation of its polar decomposition
    the energy per reference length is ``stiffness / 2 |g - R_b G|^2``.  A
    rigid motion of any angle costs nothing.  For small motions across a gap
    ``H`` it is the plane-strain energy of an incompressible isotropic block
    of modulus ``stiffness H``: opening the gap by ``delta`` takes the
    traction ``stiffness delta``, sliding its faces by ``delta`` a quarter of
    it (the shear modulus of an incompressible solid is a quarter of its
    plane-strain modulus).

    Attributes
    ----------
    master, minion:
        Boundary regexes facing each other across the gap.
    stiffness:
        Spring stiffness per area (Pa/m), a scalar CoefficientFunction or
        number (it may vary along the master boundary).
    search_distance:
        Largest distance (m) between paired points (at least the gap).
    """

    master: str
    minion: str
    stiffness: object
    search_distance: float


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
    pair_forces:
        :class:`PairForce` loads between attachment regions.
    pressure:
        Boundary regex to a follower pressure (Pa) as a function of time
        (:func:`follower_pressure`), positive pushing into the solid.
    membranes:
        Boundary regex to a :class:`~workbench.materials.Membrane` layer.
    contact:
        :class:`PenaltyContact` pairs.
    ties:
        :class:`Tie` springs.
    """

    materials: Mapping[str, object]
    body_force: tuple[float, ...] | Callable | None = None
    active_strain: Mapping[str, ActiveStrain] = field(default_factory=dict)
    pair_forces: tuple[PairForce, ...] = ()
    pressure: Mapping[str, PressureLoad] = field(default_factory=dict)
    membranes: Mapping[str, object] = field(default_factory=dict)
    contact: tuple[PenaltyContact, ...] = ()
    ties: tuple[Tie, ...] = ()

    @property
    def region(self) -> str:
        """Regex of all solid regions."""
        return "|".join(self.materials)


def stored_energy(material, d, E_active=None):
    """W(F(d)): the strain energy per reference volume (its variation is the stress power)."""
    return material.energy(deformation_gradient(d), E_active)


def stress_power(material, d, w, E_active=None):
    """P(F(d)) : grad w."""
    return InnerProduct(first_piola(material, deformation_gradient(d), E_active), Grad(w))


def follower_pressure(p, d, w, dim: int, N=None):
    """p cof(F) N . w per reference area: the residual of a pressure p on a boundary.

    ``-p n da`` is the traction of a pressure acting on a surface with
    outward normal ``n``; moved to the residual side it is ``+p cof(F) N . w
    dA`` (Nanson).  ``d`` None means the identity map (a fixed boundary).
    ``N`` is the outward reference normal (:func:`workbench.kinematics.outward_normal`;
    default the mesh's boundary normal, outward on the mesh's outer boundary).
    Serves the solid's follower loads and the fluid's pressure boundaries.
    """
    return p * InnerProduct(area_vector(d, dim, N), w)


def membrane_stress_power(membrane, d, w, dim: int, S=None):
    """The membrane's internal virtual work per reference area: dW_m/dF_s : grad_s w, or,
    with its stress field ``S`` (the mixed form), ``t S : dE_s(d)[w]``."""
    from ngsolve import specialcf

    N = specialcf.normal(dim)
    if S is not None:
        P = membrane.projector(N)
        Fs = surface_deformation_gradient(d)
        return membrane.thickness * InnerProduct(P * S * P, Fs.trans * Grad(w).Trace())
    Fs = surface_deformation_gradient(d).MakeVariable()
    return InnerProduct(membrane.energy(Fs, N).Diff(Fs), Grad(w).Trace())


def membrane_strain_row(membrane, d, S, T, dim: int):
    """The mixed membrane's constitutive row ``t (E_s(d) - C^-1 S) : T`` (Hellinger-Reissner:
    the stress field S, tested with T, is the membrane stress of E_s(d) at convergence)."""
    from ngsolve import specialcf

    N = specialcf.normal(dim)
    Es = membrane.strain(surface_deformation_gradient(d), N)
    return membrane.thickness * InnerProduct(Es - membrane.compliance(S, N), T)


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


class PairForceLoads:
    """The loads of a solid's :class:`PairForce` list on one mesh, with their lagged directions.

    Holds each pair's unit direction (first -> second) as Parameters, set
    from the regions' current centroids by :meth:`update`.  :meth:`loads`
    gives the region-wise load integrands ``f . w`` of one time level.
    """

    def __init__(self, mesh, pairs, dim: int):
        from ngsolve import VOL, Integrate, Parameter, x, y, z

        self.mesh, self.pairs, self.dim = mesh, tuple(pairs), dim
        names = mesh.GetMaterials()
        for pf in self.pairs:
            for region in (pf.first, pf.second):
                if region not in names:
                    raise ValueError(f"pair-force region {region!r} is not a material of the "
                                     f"mesh ({', '.join(names)})")
        self._index = {n: i for i, n in enumerate(names)}
        coords = (x, y, z)[:dim]
        self.area = np.asarray(Integrate(CoefficientFunction(1.0), mesh, VOL, region_wise=True))
        self.ref_centroid = np.array(
            [np.asarray(Integrate(c, mesh, VOL, region_wise=True)) for c in coords]).T \
            / self.area[:, None]
        self.direction = [[Parameter(0.0) for _ in range(dim)] for _ in self.pairs]
        self.update(None)

    def centroids(self, d) -> np.ndarray:
        """Current centroid of every material region (rows by material index)."""
        if d is None:
            return self.ref_centroid
        from ngsolve import VOL, Integrate

        mean_d = np.array([np.asarray(Integrate(d[i], self.mesh, VOL, region_wise=True))
                           for i in range(self.dim)]).T / self.area[:, None]
        return self.ref_centroid + mean_d

    def update(self, d) -> None:
        """Point every pair's direction along its regions' centroids for the displacement ``d``."""
        c = self.centroids(d)
        for pf, par in zip(self.pairs, self.direction, strict=True):
            e = c[self._index[pf.second]] - c[self._index[pf.first]]
            n = np.linalg.norm(e)
            if not n > 0:
                raise ValueError(f"pair force {pf.first}-{pf.second}: the regions' centroids "
                                 "coincide")
            for p, ei in zip(par, e / n, strict=True):
                p.Set(float(ei))

    def loads(self, t, w) -> dict[str, object]:
        """Region to the load integrand ``f(t) . w`` (per reference area) at time ``t``."""
        out: dict[str, object] = {}
        for pf, par in zip(self.pairs, self.direction, strict=True):
            e = CoefficientFunction(tuple(par))
            mag = pf.magnitude(t)
            for region, sign in ((pf.first, 1.0), (pf.second, -1.0)):
                term = sign * mag / self.area[self._index[region]] * InnerProduct(e, w)
                out[region] = out[region] + term if region in out else term
        return out


def _tie_variation(X, d, w):
    """The first variation of a :class:`Tie`'s energy ``|g - R_b G|^2 / 2`` in the
    direction of the test function ``w``.

    Written out (``e . (dg - dphi J R_b G)``, ``phi`` the polar angle of
    ``F_b``, ``J`` the quarter turn) so that it tests the momentum balance
    whatever field the test function belongs to; NGSolve linearises it into
    the energy's (symmetric) Hessian.
    """
    from ngsolve import specialcf, sqrt

    G = X - X.Other()
    g = X + d - (X.Other() + d.Other())
    T = specialcf.tangential(2)
    t = surface_deformation_gradient(d) * T  # the deformed tangent
    A_inv = Inv(CoefficientFunction((T[0], G[0], T[1], G[1]), dims=(2, 2)))
    Fb = CoefficientFunction((t[0], g[0], t[1], g[1]), dims=(2, 2)) * A_inv
    c, s = Fb[0, 0] + Fb[1, 1], Fb[1, 0] - Fb[0, 1]  # R_b = (c, -s; s, c) / |(c, s)|
    n2 = c * c + s * s
    RG = CoefficientFunction((c * G[0] - s * G[1], s * G[0] + c * G[1])) / sqrt(n2)
    dg = w - w.Other()
    dt = Grad(w).Trace() * T
    dF = CoefficientFunction((dt[0], dg[0], dt[1], dg[1]), dims=(2, 2)) * A_inv
    dphi = (c * (dF[1, 0] - dF[0, 1]) - s * (dF[0, 0] + dF[1, 1])) / n2
    return InnerProduct(g - RG, dg - dphi * CoefficientFunction((-RG[1], RG[0])))


class ContactTerms:
    """The :class:`PenaltyContact` pairs and :class:`Tie` springs of a solid, attached to
    one nonlinear form.

    Parameters
    ----------
    mesh, contacts, ties, materials:
        The mesh, the contact pairs, the ties and the regex of the solid
        regions (to orient the master normals).
    d, w:
        Trial displacement and the test function of the momentum balance.
    form:
        The BilinearForm whose residual and Jacobian get the contact terms.
    order:
        Integration order on the master boundary.
    """

    def __init__(self, mesh, contacts, ties, materials: str, d, w, form, d_state,
                 order: int = 6):
        from ngsolve import ContactBoundary, IfPos, sqrt, x, y, z

        from .kinematics import outward_normal

        self.form, self.order = form, order
        X = CoefficientFunction((x, y, z)[:mesh.dim])
        self.pairs = []
        for c in contacts:
            cb = ContactBoundary(mesh.Boundaries(c.master), mesh.Boundaries(c.minion),
                                 volume=False)
            n = area_vector(d, mesh.dim, outward_normal(mesh, c.master, materials))
            n = n / sqrt(InnerProduct(n, n))  # the master's current outward normal
            g = InnerProduct(X + d - (X.Other() + d.Other()), n)
            # flattened (Compile()): as an expression tree the pair elements cost a
            # Jacobian assembly 15 times as much (docs/performance.md)
            cb.AddIntegrator((IfPos(g, c.stiffness * g, 0.0)
                              * InnerProduct(n, w - w.Other())).Compile())
            self.pairs.append((cb, c))
        self.ties = []
        if ties and mesh.dim != 2:
            raise ValueError("Tie springs are implemented for 2D meshes")
        for t in ties:  # paired once, in the reference configuration
            cb = ContactBoundary(mesh.Boundaries(t.master), mesh.Boundaries(t.minion),
                                 volume=False)
            cb.AddIntegrator((t.stiffness * _tie_variation(X, d, w)).Compile())  # as above
            cb.Update(d_state, form, order, t.search_distance)  # d_state: the reference
            self.ties.append(cb)

    def update(self, d) -> None:
        """Pair the boundaries anew for the displacement GridFunction ``d``."""
        for cb, c in self.pairs:
            cb.Update(d, self.form, self.order, c.search_distance)
