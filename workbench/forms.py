"""The residual of a :class:`~workbench.problem.MonolithicProblem`, one physics block at a time.

:class:`FormBuilder` gathers the integrands of each block (the fluid's flow,
its boundaries and body force, the mesh extension, the solid's volume and
surface terms, the pair loads) per region in a few accumulators
(:class:`Terms`), and adds each accumulator's sums to the problem's forms as
one compiled integrand per region.  The order in which the blocks are added
is the order of the sums, so of the floating-point results: keep it.
"""

from __future__ import annotations

from ngsolve import (
    ET,
    BilinearForm,
    CoefficientFunction,
    Cross,
    Grad,
    InnerProduct,
    Integrate,
    IntegrationRule,
    LinearForm,
    Variation,
    ds,
    dx,
    x,
    y,
    z,
)

from . import fluid as fl
from . import solid as so
from .compiling import compile_cf
from .kinematics import MeshMap, area_vector, green_lagrange, outward_normal
from .materials import strain_energy

#: Weight (1/s) of the solid's "v = 0" row in steady solves, a typical 1/dt.
STEADY_KINEMATIC_WEIGHT = 1e3

#: Element types of volume and boundary integrals, by the mesh dimension.
_ELEMENT_TYPES = {
    (2, False): (ET.TRIG, ET.QUAD),
    (2, True): (ET.SEGM,),
    (3, False): (ET.TET, ET.PRISM, ET.HEX, ET.PYRAMID),
    (3, True): (ET.TRIG, ET.QUAD),
}


def quadrature_order(order: int) -> int:
    """The quadrature order of every integral of a problem of polynomial order k: 2k."""
    return 2 * order


def integration_rules(dim: int, order: int, boundary: bool = False) -> dict:
    """Quadrature rules of one order for every element type of a volume or boundary integral.

    NGSolve otherwise picks the order per integrand, lowering it on simplices by
    the derivative orders of the trial and test functions: the elastic stress
    alone is integrated with order 2k - 2, the same stress beside a mass or
    kinematic term with 2k.  A static equilibrium would then not be one of the
    time step's operator.  The problem integrates every term with one order.
    """
    return {et: IntegrationRule(et, order) for et in _ELEMENT_TYPES[dim, boundary]}


def rigid_motion_size(dim: int) -> int:
    """How many multipliers hold a free body's rigid motion (:meth:`FormBuilder.rigid_motion`):
    ``dim`` translations, then the rotations (one in 2D, three in 3D)."""
    return dim + (1 if dim == 2 else 3)


def material_groups(solid) -> list[tuple[str, object, object]]:
    """The solid's regions grouped by material and active strain: (regex of the regions,
    material, active strain or None) -- one integrand, and one compilation, per group.

    Materials are grouped by value (the frozen material dataclasses compare their
    parameters; unhashable ones by identity), active strains by identity."""
    groups: dict[tuple[object, int], tuple[list[str], object, object]] = {}
    for region, mat in solid.materials.items():
        act = solid.active_strain.get(region)
        try:
            hash(mat)
            key = mat  # by value
        except TypeError:
            key = id(mat)
        groups.setdefault((key, id(act)), ([], mat, act))[0].append(region)
    return [("|".join(regions), mat, act) for regions, mat, act in groups.values()]


class Terms:
    """Integrands gathered per region, added to a form as one compiled sum per region.

    Volume regions (materials) by default; ``boundary=True`` gathers boundary
    integrands (regions are boundary names).  Every sum is integrated with the
    quadrature order ``intorder`` (:func:`integration_rules`).  ``energy=True``
    gathers energy densities instead of integrands: the form gets their
    variation (NGSolve's ``Variation``: the residual is the energy's first
    derivative by automatic differentiation, the Jacobian its second).
    """

    def __init__(self, boundary: bool = False, energy: bool = False):
        self.terms: dict[str, list] = {}
        self.boundary = boundary
        self.energy = energy

    def add(self, region: str, expr) -> None:
        self.terms.setdefault(region, []).append(expr)

    def into(self, form, mesh, intorder: int, real: bool = False, maxderiv: int = 2):
        rules = integration_rules(mesh.dim, intorder, self.boundary)
        for region, exprs in self.terms.items():
            total = exprs[0]
            for e in exprs[1:]:
                total = total + e
            measure = (ds(definedon=mesh.Boundaries(region), intrules=rules) if self.boundary
                       else dx(definedon=mesh.Materials(region), intrules=rules))
            if self.energy:  # residual and Jacobian: first and second variation
                form += Variation(compile_cf(total, real, 2) * measure)
            else:
                form += compile_cf(total, real, maxderiv) * measure
        return form


class FormBuilder:
    """The integrands of a problem's residual ``a(x) + b`` and of its force form.

    Accumulators (:class:`Terms`): ``a`` the residual's nonlinear terms,
    ``b`` the old level and the loads, ``af`` the instantaneous fluid momentum
    (for forces), ``linear`` terms linear in the unknowns (one matrix,
    assembled once), ``apart`` nonlinear terms of few unknowns (integrands of
    their own), ``energies`` stored energies (the form gets their variation),
    ``a_s``, ``b_s``, ``af_s`` their boundary counterparts and ``pairs`` the
    pair loads.  ``mw`` and ``kw`` are the test functions of the solid's
    momentum and kinematic rows (see
    :meth:`~workbench.problem.MonolithicProblem._solid_rows_swapped`).
    """

    def __init__(self, problem):
        self.p = p = problem
        self.trial = p._split(p.X.TrialFunction())
        self.test = p._split(p.X.TestFunction())
        self.old = {name: p.component(name, old=True) for name in p.fields}
        self.a, self.b, self.af = Terms(), Terms(), Terms()
        self.linear, self.apart = Terms(), Terms()
        self.energies = Terms(energy=True)
        self.a_s, self.b_s, self.af_s = Terms(True), Terms(True), Terms(True)
        self.pairs = Terms()
        w, zt = self.test.get("v"), self.test.get("d")
        # without v (steady solid-only) the momentum is tested with zt
        self.mw = w if p.has_v and not p.solid_rows_swapped else zt
        self.kw = w if p.solid_rows_swapped else zt
        self.d, self.d0 = self.trial.get("d"), self.old.get("d")  # the fluid's mesh map
        if p.mesh_motion is not None:  # a known moving mesh: d is data, not unknown
            self.d, self.d0 = p.d_mesh, p.d_mesh_old

    # ------------------------------------------------------------------- fluid
    def fluid_flow(self) -> None:
        """Continuity and momentum in the fluid (ALE, theta-weighted), and the force form's."""
        p, m, th, dt = self.p, self.p.fluid, self.p.theta, self.p.dt
        v, pr, w, q = self.trial.get("v"), self.trial.get("p"), self.test["v"], self.test["p"]
        v0, d, d0, rf = self.old.get("v"), self.d, self.d0, m.region
        self.kin = kin = MeshMap(d, p.dim)
        nu_t = nu_t_old = v_conv = None
        if p.gfu_star is not None:
            star = p._split(p.gfu_star.components)
            if m.eddy_explicit:
                kin_star = MeshMap(star["d"], p.dim) if p.has_d else kin
                nu_t = nu_t_old = fl.eddy_viscosity(m, star["v"], kin_star)
            if m.convection_extrapolated:
                v_conv = star["v"]
        if m.eddy_implicit:
            nu_t = fl.eddy_viscosity(m, v, kin)
        mom = (fl.momentum(m, v, w, kin, nu_t, v_conv)
               + fl.pressure_term(pr, w, kin.J * kin.Finv))
        self.a.add(rf, fl.continuity(v, q, kin))
        if p.steady:
            self.a.add(rf, mom)
            self.af.add(rf, mom)
            return
        self.kin0 = kin0 = MeshMap(d0, p.dim)
        J_mass = th * kin.J + (1 - th) * kin0.J
        moving = p.has_d or p.mesh_motion is not None
        if moving:
            JFinv = th * kin.J * kin.Finv + (1 - th) * kin0.J * kin0.Finv
            mesh_now = (d, d0, kin, None, 1.0)  # the instantaneous form for forces
        else:
            JFinv = kin.J * kin.Finv
            mesh_now = None
        self.a.add(rf, fl.time_derivative(m, v, v0, w, dt, J_mass,
                                          (d, d0, kin, kin0, th) if moving else None)
                   + th * fl.momentum(m, v, w, kin, nu_t, v_conv)
                   + fl.pressure_term(pr, w, JFinv))
        if m.eddy_implicit:  # the old level's momentum with the old level's |S|
            nu_t_old = fl.eddy_viscosity(m, v0, kin0)
        self.b.add(rf, (1 - th) * fl.momentum(m, v0, w, kin0, nu_t_old))
        self.af.add(rf, fl.time_derivative(m, v, v0, w, dt, kin.J, mesh_now) + mom)

    def fluid_boundaries(self) -> None:
        """Prescribed pressures on open boundaries and the backflow stabilisation."""
        p, rf, d, v, w = self.p, self.p.fluid.region, self.d, self.trial["v"], self.test["v"]
        for regex, pressure in (p.bcs.pressure or {}).items():
            N = outward_normal(p.mesh, regex, rf)
            term = so.follower_pressure(pressure(p.time), d, w, p.dim, N)
            self.a_s.add(regex, p.load * term if p.steady else term)
            self.af_s.add(regex, term)
        if p.fluid.convection and p.bcs.backflow:
            N = outward_normal(p.mesh, p.bcs.backflow, rf)
            term = fl.backflow_stabilisation(p.fluid, v, w, area_vector(d, p.dim, N))
            self.a_s.add(p.bcs.backflow, term)
            self.af_s.add(p.bcs.backflow, term)

    def extension(self, extension) -> None:
        """The mesh extension in the fluid, apart from the flow.

        In the fluid's integrand its test function would add a row block, over
        all of the flow's unknowns, to every element matrix and residual
        assembled.  A linear one is a matrix of its own (docs/performance.md),
        a nonlinear one an integrand of its own (of d alone).
        """
        split = getattr(extension, "linear", False) and not self.p.hu_washizu
        (self.linear if split else self.apart).add(
            self.p.fluid.region, extension(self.d, self.test["d"], self.p.mesh))

    def fluid_body_force(self) -> None:
        """The fluid's body force (per mass), weighted like the momentum."""
        p, m, th, w, rf = self.p, self.p.fluid, self.p.theta, self.test["v"], self.p.fluid.region
        f = so.time_function(m.body_force)
        if f is None:
            return
        force = -m.rho * self.kin.J * InnerProduct(f(p.time), w)
        if p.steady:
            self.b.add(rf, p.load * force)
        elif p.has_d:  # J depends on the unknown displacement
            self.a.add(rf, th * force)
            self.b.add(rf, -(1 - th) * m.rho * self.kin0.J * InnerProduct(f(p.time_old), w))
        else:
            self.b.add(rf, th * force - (1 - th) * m.rho * self.kin0.J
                       * InnerProduct(f(p.time_old), w))

    # ------------------------------------------------------------------- solid
    def solid_volume(self) -> None:
        """The solid's inertia, kinematic row, elastic stress and body force, per material."""
        p, g = self.p, so.time_function(self.p.solid.body_force)
        for rs, mat, act in material_groups(p.solid):
            Ea = act(p.time) if act is not None else None
            if p.steady:
                self._solid_steady(rs, mat, Ea)
                if g is not None:
                    self.b.add(rs, -p.load * so.body_force(mat, g(p.time), self.mw))
                continue
            self._solid_unsteady(rs, mat, Ea, act(p.time_old) if act is not None else None)
            if g is not None:
                self.b.add(rs, -(p.theta * so.body_force(mat, g(p.time), self.mw)
                                 + (1 - p.theta) * so.body_force(mat, g(p.time_old), self.mw)))

    def _solid_steady(self, rs, mat, Ea) -> None:
        if self.p.has_v:
            self.a.add(rs, self._stress_power(mat, self.trial, self.test, Ea))
            # the solid is at rest; weighted like the unsteady kinematic row (1/dt) so the
            # mesh extension cannot perturb the interface
            self.a.add(rs, STEADY_KINEMATIC_WEIGHT * InnerProduct(self.trial["v"],
                                                                  self.test["d"]))
        else:
            # tested with d's own test function, the stress power is the energy's
            # variation: assembled from the energy, about five times faster than
            # P(F) : grad w with P by symbolic differentiation (Yeoh, P2 tets, measured)
            self.energies.add(rs, self._stored_energy(mat, self.trial, Ea))

    def _solid_unsteady(self, rs, mat, Ea, Ea0) -> None:
        p, th, dt, mw, kw = self.p, self.p.theta, self.p.dt, self.mw, self.kw
        v, d, v0, d0 = self.trial["v"], self.trial["d"], self.old["v"], self.old["d"]
        self.a.add(rs, mat.rho * InnerProduct(v - v0, mw) / dt
                   + InnerProduct((d - d0) / dt - th * v, kw))
        if p.solid_rows_swapped:  # the stress power is the energy's variation
            self.energies.add(rs, th * self._stored_energy(mat, self.trial, Ea))
        else:
            self.a.add(rs, th * self._stress_power(mat, self.trial, self.test, Ea))
        self.b.add(rs, (1 - th) * self._stress_power(mat, self.old, None, Ea0)
                   - (1 - th) * InnerProduct(v0, kw))

    def _stored_energy(self, mat, fields, Ea):
        """The solid's elastic energy density: W(F(d)), or W(E) + S : (E(d) - E)."""
        d = fields["d"]
        if not self.p.hu_washizu:
            return so.stored_energy(mat, d, Ea)
        E, S = fields["E"], fields["S"]
        return strain_energy(mat, E, Ea) + InnerProduct(
            S, green_lagrange(so.deformation_gradient(d)) - E)

    def _stress_power(self, mat, fields, test, Ea):
        """The elastic term tested with ``mw``: P(F(d)) : grad mw, or with the Hu-Washizu
        fields S : dE(d)[mw] and (with ``test``, the new level) the strain's and the
        stress's own rows."""
        d, mw = fields["d"], self.mw
        if not self.p.hu_washizu:
            return so.stress_power(mat, d, mw, Ea)
        E, S = fields["E"], fields["S"]
        F = so.deformation_gradient(d)
        term = InnerProduct(S, F.trans * Grad(mw))  # S symmetric: S : sym(F^T grad w)
        if test is None:
            return term
        Ev = (1.0 * E).MakeVariable()  # every entry independent: dW/dE is then S(E)
        dW = strain_energy(mat, Ev, Ea).Diff(Ev)
        return (term + InnerProduct(dW - S, test["E"])
                + InnerProduct(green_lagrange(F) - E, test["S"]))

    def solid_pressures(self) -> None:
        """Follower pressures on the solid's boundaries, weighted like the elastic stress
        (theta new, 1 - theta old); steady solves scale them by the load factor."""
        p, s, th, mw = self.p, self.p.solid, self.p.theta, self.mw
        d, d0 = self.trial["d"], self.old["d"]
        for regex, pressure in s.pressure.items():
            N = outward_normal(p.mesh, regex, s.region)
            if p.steady:
                self.a_s.add(regex, p.load * so.follower_pressure(pressure(p.time), d, mw,
                                                                  p.dim, N))
            else:
                self.a_s.add(regex, th * so.follower_pressure(pressure(p.time), d, mw, p.dim,
                                                              N))
                self.b_s.add(regex, (1 - th) * so.follower_pressure(pressure(p.time_old), d0,
                                                                    mw, p.dim, N))

    def solid_membranes(self) -> None:
        """Membrane layers on the solid's boundaries: their stress, inertia and weight; in
        the Hu-Washizu form with their stress ``Sm`` as a field (and its constitutive row)."""
        p, th, dt, mw = self.p, self.p.theta, self.p.dt, self.mw
        d, v, d0, v0 = self.trial["d"], self.trial.get("v"), self.old["d"], self.old.get("v")
        S, S0 = self.trial.get("Sm"), self.old.get("Sm")
        g = so.time_function(p.solid.body_force)
        for regex, mem in p.solid.membranes.items():
            rho_t = mem.mass_per_area
            row = (so.membrane_strain_row(mem, d, S, self.test["Sm"], p.dim)
                   if S is not None else 0.0)
            if p.steady:
                self.a_s.add(regex, so.membrane_stress_power(mem, d, mw, p.dim, S) + row)
                if g is not None and rho_t:
                    self.b_s.add(regex, -p.load * rho_t * InnerProduct(g(p.time), mw))
                continue
            self.a_s.add(regex, rho_t * InnerProduct(v - v0, mw) / dt
                         + th * so.membrane_stress_power(mem, d, mw, p.dim, S) + row)
            self.b_s.add(regex, (1 - th) * so.membrane_stress_power(mem, d0, mw, p.dim, S0))
            if g is not None and rho_t:
                self.b_s.add(regex, -rho_t * InnerProduct(th * g(p.time)
                                                          + (1 - th) * g(p.time_old), mw))

    def rigid_motion(self) -> None:
        """The free body's rigid-motion suppression (``bcs.rigid_motion``): the volume
        means of the velocity and of (X - X_c) x v over the body vanish, and their
        multipliers r act on the body's momentum rows as a uniform force and a
        rotation about the centroid X_c.  Scaled by the body's volume, r's first
        ``dim`` entries are the total holding force on the body (N, per unit depth
        in 2D), the rest the holding moment over the body's mean square radius
        about X_c."""
        p, regex = self.p, self.p.bcs.rigid_motion
        if not regex:
            return
        mesh, dim = p.mesh, p.dim
        body = mesh.Materials(regex)
        X = CoefficientFunction((x, y) if dim == 2 else (x, y, z))
        volume = Integrate(CoefficientFunction(1.0), mesh, definedon=body)
        if not volume > 0:
            raise ValueError(f"rigid_motion {regex!r}: no solid material matches")
        centroid = [Integrate(X[i], mesh, definedon=body) / volume for i in range(dim)]
        R = X - CoefficientFunction(tuple(centroid))

        def rotation(u):  # (X - X_c) x u: a scalar in 2D
            return R[0] * u[1] - R[1] * u[0] if dim == 2 else Cross(R, u)

        r, s, v, mw = self.trial["r"], self.test["r"], self.trial["v"], self.mw

        def pair(m, u):  # m's translation part against u, its rotation part against u's
            t = sum(m[i] * u[i] for i in range(dim))
            rot = rotation(u)
            return t + (m[dim] * rot if dim == 2
                        else sum(m[dim + i] * rot[i] for i in range(3)))

        self.apart.add(regex, -(pair(r, mw) + pair(s, v)) / volume)

    def pair_loads(self):
        """The pair forces' loads (:class:`workbench.solid.PairForceLoads`), or None.

        Small integrands, one per attachment region -- interpreted, since
        compiling each would cost more than it saves (they enter ``b`` only).
        """
        p = self.p
        if p.solid is None or not p.solid.pair_forces:
            return None
        loads = so.PairForceLoads(p.mesh, p.solid.pair_forces, p.dim)
        if p.steady:
            for region, f in loads.loads(p.time, self.mw).items():
                self.pairs.add(region, -p.load * f)
        else:
            new, prev = loads.loads(p.time, self.mw), loads.loads(p.time_old, self.mw)
            for region, f in new.items():
                self.pairs.add(region, -(p.theta * f + (1 - p.theta) * prev[region]))
        return loads

    # ------------------------------------------------------------------- forms
    def forms(self):
        """``(a, b, a_linear, force_form)``: the residual's forms (``a_linear`` assembled,
        or None), and the force form (None without fluid terms)."""
        p = self.p
        real, mesh, q = p.realcompile, p.mesh, p.intorder
        a = BilinearForm(p.X, condense=p.hu_washizu)
        a = self.energies.into(a, mesh, q, real)
        for terms in (self.a, self.apart, self.a_s):
            a = terms.into(a, mesh, q, real, 1)
        b = LinearForm(p.X)
        for terms in (self.b, self.b_s):
            b = terms.into(b, mesh, q, real, 0)
        b = self.pairs.into(b, mesh, q, False, 0)
        a_linear = None
        if self.linear.terms:
            a_linear = self.linear.into(BilinearForm(p.X), mesh, q, False, 1)
            a_linear.Assemble()
        force_form = None
        if self.af.terms:
            force_form = self.af_s.into(self.af.into(BilinearForm(p.X), mesh, q, real, 0),
                                        mesh, q, real, 0)
        return a, b, a_linear, force_form
