"""The monolithic ALE problem: spaces, forms and the state of one run.

One system on one conforming fluid/solid mesh, with only the fields the run
needs:

* ``v`` velocity, continuous over fluid and solid (so the interface
  velocities match strongly), order k;
* ``p`` pressure on the fluid only, order k-1 (Taylor-Hood);
* ``d`` displacement: the solid's in the solid, the mesh extension in the
  fluid, order k.

A solid-only run has no ``p`` and no extension (and no ``v`` when steady); a
fluid-only run has no ``d`` (the mesh map is the identity).  With the
Hu-Washizu solid form (``solid_form="hu_washizu"``) the
solid carries two more fields, condensed out of every factorisation, and its
membrane layers one:

* ``E`` Green-Lagrange strain and ``S`` second Piola-Kirchhoff stress,
  symmetric, discontinuous, order k-1, on the solid only; the elastic energy
  is ``W(E) + S : (E(d) - E)``;
* ``Sm`` the membrane layers' stress, symmetric, discontinuous, order k-1, on
  their boundaries (Hellinger-Reissner: ``t (S_m : E_s(d) - S_m : C^-1 S_m / 2)``),
  kept in the factorised system.

Time discretisation (theta scheme, ``theta = 1`` implicit Euler, ``1/2``
Crank-Nicolson, ``1/2 + c dt`` shifted Crank-Nicolson): viscous, convective
and elastic terms are weighted by theta; pressure, incompressibility and the
mesh extension are implicit.  The residual is ``R(x) = a(x) + b`` with the
old-level terms ``b`` assembled once per step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from ngsolve import (
    BND,
    CELL,
    ET,
    H1,
    L2,
    VOL,
    BitArray,
    CoefficientFunction,
    Compress,
    FESpace,
    GridFunction,
    InnerProduct,
    MatrixValued,
    NodeId,
    NumberSpace,
    Parameter,
    SurfaceL2,
    VectorH1,
    x,
    y,
    z,
)

from . import compiling
from . import fluid as fl
from . import solid as so
from .errors import DegenerateMesh, NewtonDivergence
from .extension import get_extension
from .forms import FormBuilder, integration_rules, quadrature_order, rigid_motion_size
from .kinematics import MeshMap
from .linalg import direct_solver
from .newton import Newton, NewtonSettings
from .params import SOLID_FORMS
from .timestepping import ERROR_FIELDS

#: Prescribed velocity on a boundary: a function of the time Parameter returning a CF.
VelocityBC = Callable[[Parameter], CoefficientFunction]


@dataclass(frozen=True)
class BoundaryConditions:
    """Essential conditions and the boundaries forces are measured on.

    Attributes
    ----------
    velocity_dirichlet:
        Regex of boundaries where the velocity is prescribed (zero unless
        given in ``velocity``).
    displacement_dirichlet:
        Regex of boundaries where the displacement is zero (solid clamps and
        the fixed outer boundary of the fluid mesh).
    velocity:
        Boundary regex to a prescribed velocity (e.g. the inflow profile).
    forces:
        Name to boundary regex: the fluid force on those boundaries is
        computed from the residual after every step (``<name>_x``, ...).
    pressure:
        Boundary regex to a prescribed pressure (Pa) as a function of the
        time Parameter: the fluid's traction there is ``-P n`` (an open inlet
        or outlet driven by a pressure; ``P = 0`` is do-nothing).  Implicit
        like the pressure; the current normal and area follow the mesh map.
    backflow:
        Regex of open (natural or pressure) boundaries that get the
        directional do-nothing stabilisation
        (:func:`workbench.fluid.backflow_stabilisation`) against the energy
        an inflow carries in through them.
    symmetry:
        Boundary regex to the axis (0, 1, 2 for x, y, z) of its normal: a plane
        of mirror symmetry of geometry and loads.  The velocity's and the
        displacement's normal components vanish there, the tangential ones
        and the pressure are free (no shear traction): half the body models
        the whole of a symmetric problem.
    rigid_motion:
        Regex of the solid materials of a free body whose rigid motion is
        suppressed: the volume means of its velocity and of its angular
        velocity about its centroid are held at zero by Lagrange multipliers
        (field ``r``), so from rest its centroid and mean rotation stay put
        while it deforms freely.  Unsteady runs only.
    """

    velocity_dirichlet: str = ""
    displacement_dirichlet: str = ""
    velocity: Mapping[str, VelocityBC] | None = None
    forces: Mapping[str, str] | None = None
    pressure: Mapping[str, Callable[[Parameter], CoefficientFunction]] | None = None
    backflow: str = ""
    symmetry: Mapping[str, int] | None = None
    rigid_motion: str = ""


def corner_cells(mesh, region: str) -> list[int]:
    """Numbers of the simplex cells of ``region`` whose vertices all lie on its boundary.

    Such a cell (a box corner of a cavity, a narrow channel one cell wide) has
    no pressure vertex of its own, and the Taylor-Hood pair then has pressure
    modes that no velocity sees: on the two-chamber 3D actuator with rigid
    walls, seven exact zero eigenvalues of the discrete inf-sup operator
    (B A^-1 B^T against the pressure mass matrix), each a pressure spike at a
    cavity corner.  Next to a soft wall such a mode is nearly free: the
    coupled run carried corner pressures of -295 kPa under a 10 kPa inlet
    pressure.  In 3D :class:`MonolithicProblem` gives these cells' velocity
    the cell bubble (order 4), which ties the pressure gradient in them to
    the flow: the zero eigenvalues become 3e-5 and larger (the physical modes
    of chambers joined by a narrow channel).  In 2D the corner triangles
    leave P2-P1 stable (a square with such corners: smallest eigenvalue
    0.126), so 2D spaces are left as they are.  The boundary counts every
    boundary element and every vertex shared with another region.
    """
    fluid = mesh.Materials(region).Mask()
    simplex = ET.TET if mesh.dim == 3 else ET.TRIG
    own, shared = [], set()
    for el in mesh.Elements(VOL):
        vs = [v.nr for v in el.vertices]
        if fluid[el.index]:
            if el.type == simplex:
                own.append((el.nr, vs))
        else:
            shared.update(vs)
    for el in mesh.Elements(BND):
        shared.update(v.nr for v in el.vertices)
    return [nr for nr, vs in own if all(v in shared for v in vs)]


class MonolithicProblem:
    """Spaces, forms, state and Newton solver of a monolithic ALE run.

    Parameters
    ----------
    mesh:
        NGSolve mesh (curved to ``order``) whose materials name the fluid and
        solid regions of ``fluid.region`` and ``solid.materials``.
    order:
        Polynomial order k >= 2 of velocity and displacement.
    fluid, solid:
        :class:`workbench.fluid.FluidModel` and
        :class:`workbench.solid.SolidModel`; ``None`` leaves the physics out.
    bcs:
        :class:`BoundaryConditions`.
    steady:
        Steady solve (no time derivative, no old level).
    mesh_motion:
        Fluid-only runs: a prescribed mesh displacement, a function of the
        time Parameter returning a vector CoefficientFunction.  The fluid is
        then solved on that moving mesh (ALE terms included); ``None`` keeps
        the mesh fixed.
    extension:
        Name of the mesh extension (:data:`workbench.extension.EXTENSIONS`).
    newton:
        :class:`workbench.newton.NewtonSettings`.
    min_mesh_jacobian:
        The run stops with :class:`DegenerateMesh` when det(I + grad d) in the
        fluid falls below this value.
    realcompile:
        Compile the integrands to C++ (:mod:`workbench.compiling`); ``None``
        (default) decides by the work expected (:func:`workbench.compiling.wanted`).
    expected_solves:
        Newton iterations the run is expected to take in all; only used when
        ``realcompile`` is ``None``.
    solid_form:
        ``"displacement"`` (default): the elastic energy W(F(d)).
        ``"hu_washizu"``: strain and stress as element fields of their own,
        ``W(E) + S : (E(d) - E)``, condensed out of the factorised system
        (see the module docs; the reasons: docs/model-notes.md).
    """

    SOLID_FORMS = SOLID_FORMS

    def __init__(self, mesh, *, order: int, fluid: fl.FluidModel | None = None,
                 solid: so.SolidModel | None = None, bcs: BoundaryConditions | None = None,
                 steady: bool = False, extension: str = "harmonic_meshdep",
                 mesh_motion: Callable[[Parameter], CoefficientFunction] | None = None,
                 newton: NewtonSettings | None = None, min_mesh_jacobian: float = 0.05,
                 solver: str | None = None, realcompile: bool | None = None,
                 expected_solves: float = 0.0, solid_form: str = "displacement"):
        if fluid is None and solid is None:
            raise ValueError("a problem needs a fluid, a solid or both")
        if order < 2:
            raise ValueError("Taylor-Hood needs order >= 2")
        if mesh_motion is not None and (solid is not None or steady):
            raise ValueError("a prescribed mesh motion is for unsteady fluid-only runs")
        if solid_form not in self.SOLID_FORMS:
            raise ValueError(f"solid_form {solid_form!r}: allowed {', '.join(self.SOLID_FORMS)}")
        if solid_form == "hu_washizu" and solid is None:
            raise ValueError("solid_form 'hu_washizu' needs a solid")
        if bcs is not None and bcs.rigid_motion and (solid is None or steady):
            raise ValueError("rigid_motion suppression needs an unsteady run with a solid")
        self.hu_washizu = solid_form == "hu_washizu"
        self.mesh, self.order = mesh, order
        self.intorder = quadrature_order(order)  # of every integral (integration_rules)
        self.fluid, self.solid = fluid, solid
        self.bcs = bcs or BoundaryConditions()
        self.steady = steady
        self.dim = mesh.dim
        self.min_mesh_jacobian = min_mesh_jacobian
        self.solver = solver or direct_solver()

        self.has_v = fluid is not None or not steady
        self.has_p = fluid is not None
        self.has_d = solid is not None
        self.fsi = fluid is not None and solid is not None

        self.time = Parameter(0.0)
        self.time_old = Parameter(0.0)
        self.dt = Parameter(1.0)
        self.theta = Parameter(1.0)
        self.load = Parameter(1.0)  # continuation factor of the loads in steady solves

        #: :data:`workbench.compiling.seconds` before this problem compiled anything
        self.compile_start = compiling.seconds
        self._build_spaces()
        # the work is counted on the factorised unknowns: the Hu-Washizu element fields
        # triple the unknowns of a 2D solid, and its compilation takes twice as long
        solved = self.X.FreeDofs(True).NumSet() if self.hu_washizu else self.X.ndof
        self.realcompile = (compiling.wanted(solved * expected_solves)
                            if realcompile is None else realcompile)
        self.mesh_motion = mesh_motion
        if mesh_motion is not None:
            Dm = VectorH1(mesh, order=order)
            self.d_mesh, self.d_mesh_old = GridFunction(Dm), GridFunction(Dm)
            self._motion_new = mesh_motion(self.time)
            self._motion_old = mesh_motion(self.time_old)
            self.d_mesh.Set(self._motion_new)
        self.gfu = GridFunction(self.X)
        self.gfu_old = GridFunction(self.X)
        self._extrapolated = self.gfu.vec.CreateVector()
        self._change = self.gfu.vec.CreateVector()  # the step's change, for _state_test
        # the state extrapolated to the new level, for the explicit eddy viscosity and the
        # extrapolated convecting velocity
        self.gfu_star = (GridFunction(self.X) if fluid is not None and not steady
                         and fluid.needs_extrapolated_state else None)
        self._have_previous = False
        self._extrapolating = self._later = False
        self._step_reference = None  # NewtonSettings.step_reference 'last_level'
        self._build_forms(get_extension(extension) if self.fsi else None)
        self.newton = Newton(self.a, self.b, self.gfu, self.X.FreeDofs(), self.solver,
                             newton, coupling=self.X.FreeDofs(True) if self.hu_washizu else None,
                             linear=self._linear_matrix())
        self._build_force_probes()
        self._build_jacobian_probe()
        self._build_dirichlet_data()

    # ------------------------------------------------------------------ spaces
    def _build_spaces(self) -> None:
        mesh, k, bcs = self.mesh, self.order, self.bcs
        spaces, self.fields = [], []
        normal = {}  # component-wise Dirichlet (dirichletx, ...) on the symmetry planes
        for regex, axis in (bcs.symmetry or {}).items():
            key = "dirichlet" + "xyz"[axis]
            normal[key] = f"{normal[key]}|{regex}" if key in normal else regex
        if self.has_v:
            V = VectorH1(mesh, order=k, dirichlet=bcs.velocity_dirichlet, **normal)
            self.bubble_cells = (corner_cells(mesh, self.fluid.region)
                                 if self.fluid is not None and self.dim == 3 and k < 4 else [])
            for nr in self.bubble_cells:
                V.SetOrder(NodeId(CELL, nr), 4)
            if self.bubble_cells:
                V.Update()
            spaces.append(V)
            self.fields.append("v")
        if self.has_p:
            if self.fsi:
                Q = Compress(H1(mesh, order=k - 1, definedon=mesh.Materials(self.fluid.region)))
            else:
                Q = H1(mesh, order=k - 1)
            spaces.append(Q)
            self.fields.append("p")
        if self.has_d:
            spaces.append(VectorH1(mesh, order=k, dirichlet=bcs.displacement_dirichlet,
                                   **normal))
            self.fields.append("d")
        if self.hu_washizu:
            solid = mesh.Materials(self.solid.region)
            for name in ("E", "S"):
                spaces.append(Compress(MatrixValued(L2(mesh, order=k - 1, definedon=solid),
                                                    dim=self.dim, symmetric=True)))
                self.fields.append(name)
            if self.solid.membranes:  # on the boundary elements: kept in the factorisation
                layers = mesh.Boundaries("|".join(self.solid.membranes))
                spaces.append(Compress(MatrixValued(SurfaceL2(mesh, order=k - 1,
                                                              definedon=layers),
                                                    dim=self.dim, symmetric=True)))
                self.fields.append("Sm")
        if bcs.rigid_motion:  # multipliers of the mean translation and rotation
            spaces.append(NumberSpace(mesh) ** rigid_motion_size(self.dim))
            self.fields.append("r")
        self.X = FESpace(spaces)

    @property
    def ndof(self) -> int:
        """Number of unknowns (all dofs of the product space)."""
        return self.X.ndof

    def field_norms(self, vec, names=("v", "p", "d")) -> dict[str, float]:
        """Euclidean norms of the coefficient blocks ``names`` of a state vector (those of
        the fields the run has)."""
        return {name: vec[self.X.Range(self.fields.index(name))].Norm()
                for name in names if name in self.fields}

    def component(self, name: str, old: bool = False):
        """GridFunction component ``"v"``, ``"p"`` or ``"d"``; None if the run lacks it."""
        if name not in self.fields:
            return None
        gf = self.gfu_old if old else self.gfu
        return gf.components[self.fields.index(name)]

    def _split(self, items):
        return {name: items[i] for i, name in enumerate(self.fields)}

    # ------------------------------------------------------------------- forms
    def _build_forms(self, extension) -> None:
        """Residual ``a(x) + b``, and the fluid-momentum form ``force_form`` for forces:
        the physics blocks of a :class:`~workbench.forms.FormBuilder`, in this order."""
        self.solid_rows_swapped = self._solid_rows_swapped()
        build = FormBuilder(self)
        if self.fluid is not None:
            build.fluid_flow()
            build.fluid_boundaries()
            if extension is not None:
                build.extension(extension)
            build.fluid_body_force()
        if self.solid is not None:
            build.solid_volume()
            build.solid_pressures()
            build.solid_membranes()
            build.rigid_motion()
        self.pair_loads = build.pair_loads()
        self.a, self.b, self.a_linear, self.force_form = build.forms()
        self.contact = None
        if self.solid is not None and (self.solid.contact or self.solid.ties):
            self.contact = so.ContactTerms(self.mesh, self.solid.contact, self.solid.ties,
                                           self.solid.region, build.trial["d"], build.mw,
                                           self.a, self.component("d"))

    def _solid_rows_swapped(self) -> bool:
        """Whether the solid's momentum is tested with d's test function, the kinematic
        row (d - d0)/dt = v with v's.

        The same equations, their rows exchanged, where the exchange is one: an
        unsteady solid-only problem whose velocity and displacement have the
        same free dofs.  The elastic term is then the variation of the stored
        energy and assembles from it (NGSolve's ``Variation``), about five
        times faster than P(F) : grad w with P by symbolic differentiation.
        With a fluid the velocity rows carry the coupled momentum balance and
        stay as they are.
        """
        if self.solid is None or self.fluid is not None or not self.has_v:
            return False
        V, D = (self.X.components[self.fields.index(n)] for n in ("v", "d"))
        return np.array_equal(np.array(list(V.FreeDofs())), np.array(list(D.FreeDofs())))

    # ---------------------------------------------------------- force probes
    def _build_force_probes(self) -> None:
        """Indicator vectors chi e_i: 1 on the boundary's velocity dofs, 0 elsewhere.

        The force the fluid exerts on a boundary is minus the fluid momentum
        residual tested with chi e_i -- exact for the discrete solution, and of
        the same order as the velocity, unlike a boundary integral of
        derivatives.
        """
        self._probes: dict[str, list] = {}
        self._force_vec = self.gfu.vec.CreateVector()
        if self.fluid is None or not self.bcs.forces:
            return
        iv = self.fields.index("v")
        for name, regex in self.bcs.forces.items():
            chis = []
            for i in range(self.dim):
                chi = GridFunction(self.X)
                e = [0.0] * self.dim
                e[i] = 1.0
                chi.components[iv].Set(CoefficientFunction(tuple(e)),
                                       definedon=self.mesh.Boundaries(regex))
                chis.append(chi)
            self._probes[name] = chis

    def forces(self) -> dict[str, np.ndarray]:
        """Fluid force (N, per unit depth in 2D) on each probed boundary set."""
        if not self._probes:
            return {}
        self.force_form.Apply(self.gfu.vec, self._force_vec)
        return {name: np.array([-InnerProduct(self._force_vec, chi.vec) for chi in chis])
                for name, chis in self._probes.items()}

    def kinetic_energy(self) -> float:
        """Kinetic energy (J, per unit depth in 2D) of fluid and solid in the current state."""
        if not self.has_v:
            return 0.0
        from ngsolve import Integrate

        v = self.component("v")
        total = 0.0
        if self.fluid is not None:
            d = self.d_mesh if self.mesh_motion is not None else self.component("d")
            J = MeshMap(d, self.dim).J
            total += Integrate(0.5 * self.fluid.rho * J * InnerProduct(v, v), self.mesh,
                               definedon=self.mesh.Materials(self.fluid.region))
        if self.solid is not None:
            for region, mat in self.solid.materials.items():
                total += Integrate(0.5 * mat.rho * InnerProduct(v, v), self.mesh,
                                   definedon=self.mesh.Materials(region))
        return float(total)

    # ------------------------------------------------------- mesh jacobian
    def _build_jacobian_probe(self) -> None:
        self._jac_points = None
        if not self.fsi:
            return
        self._jac_points = self.mesh.MapToAllElements(
            integration_rules(self.dim, self.intorder), VOL)  # every element type
        self._fluid_mask = self.mesh.MaterialCF({self.fluid.region: 1.0}, default=0.0)
        self._mask = np.asarray(self._fluid_mask(self._jac_points)).ravel() > 0.5
        coords = CoefficientFunction((x, y) if self.dim == 2 else (x, y, z))
        self._coords = np.asarray(coords(self._jac_points)).reshape(-1, self.dim)[self._mask]
        self._J_cf = MeshMap(self.component("d"), self.dim).J

    def mesh_jacobian_min(self) -> tuple[float, tuple[float, ...]]:
        """Smallest det(F) of the mesh map over the fluid and where it is (reference coords)."""
        if self._jac_points is None:
            return 1.0, ()
        vals = np.asarray(self._J_cf(self._jac_points)).ravel()[self._mask]
        i = int(np.argmin(vals))
        return float(vals[i]), tuple(float(c) for c in self._coords[i])

    def _linear_matrix(self):
        """The matrix of the residual's linear part (:attr:`a_linear`), or None."""
        return self.a_linear.mat if self.a_linear is not None else None

    def relax_extension(self) -> int:
        """Solve the mesh extension in the fluid for the current solid displacement.

        For a state that was computed elsewhere (a static step with the fluid
        region as an ersatz solid): its fluid mesh is another extension of the
        same interface motion, and taking it as the first step's old level
        makes that step jump the mesh to this problem's extension, a mesh
        velocity of (difference) / dt.  Only the displacement dofs inside the
        fluid move; the extension rows depend on nothing else.  Returns the
        Newton iterations; raises :class:`DegenerateMesh` (step 0) if the
        extension folds the fluid mesh for this displacement.
        """
        if not self.fsi:
            return 0
        i = self.fields.index("d")
        D = self.X.components[i]
        inside = (D.GetDofs(self.mesh.Materials(self.fluid.region))
                  & ~D.GetDofs(~self.mesh.Materials(self.fluid.region)))
        mask = np.zeros(self.X.ndof, dtype=bool)
        offset = sum(self.X.components[j].ndof for j in range(i))
        mask[offset:offset + D.ndof] = np.array(inside, dtype=bool)
        free = BitArray(mask & np.array(self.X.FreeDofs(), dtype=bool))
        # the extension rows take no right-hand side (no loads, no old level); they are
        # weighted by extension.SCALE, so no absolute tolerance
        newton = Newton(self.a, None, self.gfu, free, self.solver, NewtonSettings(atol=0.0),
                        linear=self._linear_matrix())
        iterations = newton.solve().iterations
        self.newton.invalidate()  # the shared matrix now holds the extension's Jacobian
        self.check_mesh(self.time.Get(), 0)
        return iterations

    def check_mesh(self, time: float, step: int) -> float:
        """Raise :class:`DegenerateMesh` if the mesh map is (nearly) folded.

        Returns the smallest det F; it and its place are kept as
        ``last_mesh_jacobian`` for whoever reports on the step.
        """
        jmin, where = self.last_mesh_jacobian = self.mesh_jacobian_min()
        if not jmin > self.min_mesh_jacobian:
            raise DegenerateMesh(
                f"mesh map det(F) = {jmin:.3g} below {self.min_mesh_jacobian} at reference "
                f"point {tuple(round(c, 5) for c in where)}", time=time, step=step,
                residuals=[], det_F_min=jmin, where=list(where))
        return jmin

    # ---------------------------------------------------------- time levels
    def _build_dirichlet_data(self) -> None:
        """Prescribed velocities: their CFs and the dofs they own.

        ``GridFunction.Set`` on a boundary clears every other dof, so the data
        are interpolated into a scratch field and copied into the state on
        their own dofs only (the rest of the state is the Newton start).
        """
        self._dirichlet = []
        if not self.bcs.velocity or not self.has_v:
            return
        V = self.X.components[self.fields.index("v")]
        self._dirichlet_scratch = GridFunction(V)
        for regex, bc in self.bcs.velocity.items():
            region = self.mesh.Boundaries(regex)
            dofs = np.flatnonzero(np.array(V.GetDofs(region), dtype=bool))
            self._dirichlet.append((self.load * bc(self.time), region, dofs))

    def set_dirichlet(self) -> None:
        """Impose the prescribed velocities at the current time on ``gfu``, nothing else."""
        if not self._dirichlet:
            return
        target = self.component("v").vec.FV().NumPy()
        scratch = self._dirichlet_scratch
        for cf, region, dofs in self._dirichlet:
            scratch.Set(cf, BND, definedon=region)
            target[dofs] = scratch.vec.FV().NumPy()[dofs]

    @property
    def step_reference(self) -> float | None:
        """The residual the current step's ``step_rtol`` is relative to: the last level's
        at the new time (``NewtonSettings.step_reference == "last_level"`` and an
        extrapolated start), or None (relative to the start)."""
        return self._step_reference

    def begin_step(self, t_new: float, dt: float, theta: float, extrapolate: bool = True,
                   varied: bool = False) -> None:
        """Shift the time levels: old <- current, set time, data and old-level terms.

        With ``extrapolate`` the Newton start is the linear extrapolation
        ``2 x_n - x_{n-1}`` of the last two levels (after the first step with
        an unchanged time step), which saves Newton iterations.  ``varied``: a
        step whose length the step control chose (``TimeLoop.tolerance``) counts
        as a later step even where its length changed: its start is the
        extrapolation ``x_n + r (x_n - x_{n-1})`` with the ratio r of the step
        lengths, and the step tolerance applies.
        """
        dt_previous = self.dt.Get()
        same_dt = varied or (dt == dt_previous and theta == self.theta.Get())
        if dt != dt_previous or theta != self.theta.Get():
            self.newton.invalidate()
        self.time_old.Set(self.time.Get())
        self.time.Set(t_new)
        self.dt.Set(dt)
        self.theta.Set(theta)
        # the new level extrapolated from the last two (dt ratio r; 2 x_n - x_{n-1} for
        # an unchanged step): the Newton start, and the state of the explicit terms
        if self._have_previous:
            r = dt / dt_previous
            self._extrapolated.data = (1.0 + r) * self.gfu.vec - r * self.gfu_old.vec
        else:
            self._extrapolated.data = self.gfu.vec
        if self.gfu_star is not None:
            self.gfu_star.vec.data = self._extrapolated
        # a later step: the step tolerance applies; its start extrapolated or the last level
        self._later = same_dt and self._have_previous
        self._extrapolating = (extrapolate and self._later
                               and self.newton.settings.start == "extrapolated")
        self.gfu_old.vec.data = self.gfu.vec
        self._have_previous = True
        if self.mesh_motion is not None:  # both levels from the data, whatever came before
            self.d_mesh_old.Set(self._motion_old)
            self.d_mesh.Set(self._motion_new)
        self._start_from(self._extrapolated if self._extrapolating else self.gfu_old.vec)
        self._step_reference = None
        if self._extrapolating and self.newton.settings.step_reference == "last_level":
            # the step tolerance's reference: the residual of the last level at the new
            # time, with the step's data already set (the right-hand side is the old level's)
            self._set_iterate(self.gfu_old.vec)
            self._step_reference = self.newton.residual_norm()
            self._set_iterate(self._extrapolated)

    def _set_iterate(self, vec) -> None:
        """The iterate ``vec`` with this level's Dirichlet values."""
        self.gfu.vec.data = vec
        self.set_dirichlet()

    def _start_from(self, vec) -> None:
        """Newton's start for the current step: ``vec`` with this level's Dirichlet values,
        and the step's data (state loads of the old level, right-hand side) set."""
        self._set_iterate(vec)
        self.update_state_loads(old=True)
        self.b.Assemble()

    def save_state(self):
        """A copy of both time levels and the time data, for :meth:`restore_state`."""
        vecs = []
        for gf in (self.gfu, self.gfu_old):
            v = gf.vec.CreateVector()
            v.data = gf.vec
            vecs.append(v)
        return (vecs, self.time.Get(), self.time_old.Get(), self.dt.Get(), self.theta.Get(),
                self._have_previous)

    def _state_test(self, g, theta: float) -> bool:
        """Whether the iterate's estimated error ``|g| / (1 - theta)`` (``g`` the next
        Newton correction) is below ``state_rtol`` times the step's change in each of
        velocity and displacement (coefficient blocks, Euclidean norm; a field that
        has not changed is not measured, and a step that changed none is not ended)."""
        change = self._change
        change.data = self.gfu.vec - self.gfu_old.vec
        moved = {k: v for k, v in self.field_norms(change, ERROR_FIELDS).items() if v > 0.0}
        if not moved:
            return False
        bound = self.newton.settings.state_rtol * (1.0 - theta)
        left = self.field_norms(g, tuple(moved))
        return all(left[k] <= bound * moved[k] for k in moved)

    def restore_state(self, saved) -> None:
        """Return to a state from :meth:`save_state` (e.g. to retry a step with a smaller dt)."""
        (new, old), t, t_old, dt, theta, have_previous = saved
        self.gfu.vec.data = new
        self.gfu_old.vec.data = old
        self.time.Set(t)
        self.time_old.Set(t_old)
        self.dt.Set(dt)
        self.theta.Set(theta)
        self._have_previous = have_previous
        self.newton.invalidate()

    def update_state_loads(self, old: bool = False) -> None:
        """Set the loads that follow the deformation from the state: pair-force
        directions, and the contact pairs (from the current iterate).

        ``old`` takes the old time level (the start of the step being solved).
        Call before assembling ``b``; :meth:`begin_step` and steady solves do.
        """
        if self.pair_loads is not None:
            self.pair_loads.update(self.component("d", old=old))
        if self.contact is not None and self.contact.pairs:
            # the kept factorisation stays the iteration's Jacobian (its refresh rule decides);
            # the next refresh finds whether the pairs changed the pattern
            self.contact.update(self.component("d"))

    def solve_current(self, step: int = 0, restart: bool = True, rtol: float | None = None):
        """Newton solve at the current time level; returns :class:`NewtonStats`.

        Time steps after the first (``step >= 2``, extrapolated start) use the
        Newton settings' ``step_rtol``; a given ``rtol`` (relative to the start)
        overrides the tolerance; ``restart`` as in
        :meth:`~workbench.newton.Newton.solve`.
        """
        settings = self.newton.settings
        later = rtol is None and step >= 2 and (
            self._extrapolating or (self._later and settings.start == "last_level"))
        if later:
            rtol = settings.step_rtol
        reference = self._step_reference if later else None
        test = self._state_test if later and settings.state_rtol > 0 else None
        try:
            return self.newton.solve(time=self.time.Get(), step=step, rtol=rtol,
                                     restart=restart, reference=reference, state_test=test)
        except NewtonDivergence as err:
            if not self._extrapolating or math.isfinite(err.residuals[0]):
                raise
            # the extrapolated start has no finite residual (it folds a squeezed cell of
            # the mesh map): start from the last level instead, which had one
            self._extrapolating = False
            self._start_from(self.gfu_old.vec)
            self.newton.invalidate()
            return self.newton.solve(time=self.time.Get(), step=step,
                                     rtol=None if later else rtol, restart=restart)
