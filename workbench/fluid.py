"""Incompressible Newtonian flow in the ALE reference configuration.

With the mesh map F = I + grad d and J = det F, the momentum and mass
balances pulled back to the reference domain read, per unit reference
volume (Taylor-Hood velocity v, pressure p; tests w, q):

    rho J (dv/dt|_X - grad v F^{-1} d_t) . w + rho J (grad v F^{-1} v) . w
      + J sigma F^{-T} : grad w = 0,       J tr(grad v F^{-1}) q = 0,
    sigma = -p I + rho nu (grad v F^{-1} + F^{-T} grad v^T).

These functions return the integrands; the time discretisation combines them.

A linear friction ``alpha J v . w`` (``FluidModel.friction``) models a flow
between two close plates averaged over the gap (the shallow-channel or
Hele-Shaw drag, alpha = 12 mu / d^2 for a gap d: :func:`shallow_channel_friction`).
It is not assembled unless ``friction > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ngsolve import Grad, IfPos, InnerProduct, Trace


@dataclass(frozen=True)
class FluidModel:
    """An incompressible Newtonian fluid.

    Attributes
    ----------
    rho:
        Density (kg/m^3).
    nu:
        Kinematic viscosity (m^2/s).
    convection:
        Include the convective term (switch off for Stokes-like flow).
    region:
        Material name (regex) of the fluid region of the mesh.
    body_force:
        Body force per unit mass (m/s^2): a constant vector, or a function of
        the time Parameter returning a vector CoefficientFunction (of the
        reference coordinates); ``None`` for none.
    friction:
        Linear friction coefficient alpha (kg/(m^3 s)): the momentum balance
        gains ``alpha v`` per unit current volume (``alpha J v . w`` per
        reference volume); 0 (the default) assembles nothing.
    smagorinsky:
        Smagorinsky constant C_s of the eddy viscosity (C_s h)^2 |S|; 0: none.
    eddy_viscosity:
        ``"explicit"`` (default): |S| of the state extrapolated to the new
        level, known data; ``"implicit"``: |S| of the unknown new level, in
        the residual and its Jacobian (the old level's terms take the old
        state's).  At a first step from rest the explicit one is zero.
    convection_velocity:
        The velocity that convects the new level's momentum in a time step:
        ``"implicit"`` (default), the unknown itself (the momentum balance is
        nonlinear in it); ``"extrapolated"``, the state extrapolated to the new
        level from the last two (known data: the step's flow problem is an
        Oseen problem, linear in the velocity on a given geometry; first-order
        consistent, as implicit Euler is).  Steady solves always take the
        unknown.
    """

    rho: float
    nu: float
    convection: bool = True
    region: str = "fluid"
    body_force: object = None
    friction: float = 0.0
    smagorinsky: float = 0.0
    eddy_viscosity: str = "explicit"
    convection_velocity: str = "implicit"

    #: The ways :attr:`eddy_viscosity` may take |S|.
    EDDY_VISCOSITIES = ("explicit", "implicit")
    #: The velocities :attr:`convection_velocity` may name.
    CONVECTION_VELOCITIES = ("implicit", "extrapolated")

    def __post_init__(self):
        for name, allowed in (("eddy_viscosity", self.EDDY_VISCOSITIES),
                              ("convection_velocity", self.CONVECTION_VELOCITIES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} {getattr(self, name)!r}: allowed "
                                 f"{', '.join(allowed)}")

    @property
    def eddy_implicit(self) -> bool:
        """Whether the eddy viscosity is taken from the unknown new level."""
        return bool(self.smagorinsky) and self.eddy_viscosity == "implicit"

    @property
    def eddy_explicit(self) -> bool:
        """Whether the eddy viscosity is taken from the extrapolated state."""
        return bool(self.smagorinsky) and self.eddy_viscosity == "explicit"

    @property
    def convection_extrapolated(self) -> bool:
        """Whether a time step's momentum is convected by the extrapolated velocity."""
        return self.convection_velocity == "extrapolated"

    @property
    def needs_extrapolated_state(self) -> bool:
        """Whether a time step's terms use the state extrapolated to the new level."""
        return self.eddy_explicit or self.convection_extrapolated

    @property
    def mu(self) -> float:
        """Dynamic viscosity (Pa s)."""
        return self.rho * self.nu


def eddy_viscosity(model: FluidModel, v_star, kin_star):
    """Smagorinsky eddy viscosity nu_t = (C_s h)^2 sqrt(2 S:S) (m^2/s).

    ``S`` is the symmetric velocity gradient of ``v_star`` on the geometry
    ``kin_star``, ``h`` the cell size of the reference mesh (nu_t vanishes as
    h^2 under refinement).  Explicit (the default): the state extrapolated to
    the new level, known data, so the momentum balance stays as nonlinear as
    without it; implicit: the trial velocity on the trial geometry.
    """
    from ngsolve import Grad, InnerProduct, specialcf, sqrt

    g = Grad(v_star) * kin_star.Finv
    S = 0.5 * (g + g.trans)
    return (model.smagorinsky * specialcf.mesh_size) ** 2 * sqrt(2 * InnerProduct(S, S)
                                                                 + 1e-30)


def momentum(model: FluidModel, v, w, kin, nu_t=None, convecting=None):
    """Viscous, convective and friction part of the momentum residual (no pressure, no
    time derivative).

    ``kin`` holds J and F^{-1} of the mesh map at the same time level as
    ``v``.  This is the part the theta scheme weights.  ``convecting``: the
    velocity that convects the momentum, ``v`` itself where None.
    """
    J, Finv = kin.J, kin.Finv
    gv = Grad(v) * Finv
    gw = Grad(w) * Finv
    mu = model.mu if nu_t is None else model.mu + model.rho * nu_t
    out = J * mu * InnerProduct(gv + gv.trans, gw)
    if model.convection:
        out = out + model.rho * J * InnerProduct(gv * (v if convecting is None else convecting),
                                                 w)
    if model.friction:
        out = out + model.friction * J * InnerProduct(v, w)
    return out


def shallow_channel_friction(mu: float, depth: float) -> float:
    """alpha = 12 mu / d^2 (kg/(m^3 s)): the gap-averaged drag of a Poiseuille profile.

    Between two no-slip plates a gap ``depth`` apart the parabolic profile's
    wall shear, averaged over the gap, is 12 mu u / d^2 for the mean velocity
    u.  A free uniform flow then decays as exp(-12 nu t / d^2).
    """
    if not depth > 0:
        raise ValueError(f"the channel depth must be positive, got {depth}")
    return 12.0 * mu / depth**2


def pressure_term(p, w, JFinv):
    """-p tr(grad w J F^{-1}): the pressure, always implicit.

    ``JFinv`` is J F^{-1} of the mesh map; the theta scheme passes its
    theta-weighted average over the two time levels, which keeps
    Crank-Nicolson second order on a moving mesh.
    """
    return -p * Trace(Grad(w) * JFinv)


def continuity(v, q, kin):
    """-J tr(grad v F^{-1}) q: incompressibility at the new level, always implicit."""
    return -kin.J * Trace(Grad(v) * kin.Finv) * q


def time_derivative(model: FluidModel, v, v_old, w, dt, J_mass, mesh=None):
    """rho J (v - v_old)/dt . w, minus the ALE mesh-velocity convection when the mesh moves.

    ``mesh`` is None for a fixed mesh, else ``(d, d_old, kin, kin_old, theta)``:
    the convection by the mesh velocity (d - d_old)/dt is weighted by theta
    over the two levels, ``theta J grad v F^{-1} + (1 - theta) J0 grad v0 F0^{-1}``.
    """
    out = model.rho * J_mass * InnerProduct(v - v_old, w) / dt
    if mesh is not None:
        d, d_old, kin, kin_old, theta = mesh
        G = theta * kin.J * Grad(v) * kin.Finv
        if kin_old is not None:
            G = G + (1 - theta) * kin_old.J * Grad(v_old) * kin_old.Finv
        out = out - model.rho * InnerProduct(G * (d - d_old), w) / dt
    return out


def backflow_stabilisation(model: FluidModel, v, w, area):
    """-rho/2 min(v . n, 0) v . w per current area on an open boundary (``area`` = cof(F) N).

    Where the flow enters through a do-nothing or pressure boundary the
    convective term brings in the energy rho/2 |v|^2 (v . n) that nothing
    bounds; this term takes it out again (directional do-nothing) and
    vanishes where the flow leaves.  Implicit, at the level of the unknowns.
    """
    vn = InnerProduct(v, area)
    return -0.5 * model.rho * IfPos(vn, 0.0, vn) * InnerProduct(v, w)
