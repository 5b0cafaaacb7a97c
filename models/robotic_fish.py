"""Scene ``robotic_fish``: the MFC-driven soft robotic fish of Zhao et al. (2014), head clamped.

A laminate -- one CFRP plate between two Macro Fiber Composite (MFC) plates,
a steel weight on the head -- clamped at its head in a tank of Fluorinert
FC-3283.  The two MFC plates are driven in antiphase, the laminate bends and
the tail beats laterally; the fluid's reaction is the thrust.

Axes (SI units): x along the body, head at small x, tail at large x; y
vertical (body height); z lateral (the direction of the tail's beat).

* ``dim=3``: the laminate layers as thin solids of the planform (body height
  tapering from the head to the peduncle, then the caudal fin), in the
  590 x 133 x 440 mm tank, open (zero pressure, do-nothing) on top; where
  the water flows in through the opening, the directional do-nothing term
  (``BoundaryConditions.backflow``) takes out the energy the inflow brings.
* ``dim=2``: the section in the plane of motion (x, z): the laminate as a 2D
  strip of the summed layer thicknesses (a plate in cylindrical bending) in
  the 590 x 440 mm tank section.  Forces per metre of depth are multiplied by
  ``depth_2d`` (default the planform's mean body height), so ``thrust_mean``
  is in N.

Actuation: each MFC plate carries the active Green-Lagrange strain
diag(d33, d31) V / W of its drive voltage V(t), the plates driven in
antiphase by a sine or square wave between ``voltage_min`` and
``voltage_max``, ramped in over ``ramp_cycles`` cycles.  Thin layers: one
element layer per material through the thickness, order ``order``.  The
reasoning and measurements: docs/model-notes.md and docs/scenes/robotic_fish.md.

Quantities: ``thrust_mean`` (N, positive forward = tail to head = -x; mean
over the last ``average_cycles`` full drive cycles), ``tail_amplitude`` (m,
half the peak-to-peak lateral tail-tip displacement over those cycles),
``tail_mean``, ``tail_frequency`` (Hz, from the mean crossings of the tail
motion after the ramp, :func:`workbench.quantities.crossing_frequency`),
``thrust_amplitude``, ``lateral_force_mean``; in 2D also
``thrust_mean_per_depth`` (N/m).  Series: ``time``, ``voltage_a``,
``voltage_b``, ``tail_z``, ``tail_x``, ``thrust``, ``force_lateral``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench import params as wp
from workbench.errors import InputError
from workbench.newton import STEP_STARTS
from workbench.params import param
from workbench.scene import Scene

MM = 1e-3

# ------------------------------------------------------------ material data (spec, table)
RHO_CFRP, E_CFRP, NU_CFRP = 1700.0, 29.5e9, 0.3
RHO_STEEL, E_STEEL, NU_STEEL = 7850.0, 20e9, 0.3  # 20 GPa as published
RHO_MFC = 5440.0
MFC_EX, MFC_EY, MFC_G, MFC_NU_XY = 30.336e9, 15.857e9, 5.515e9, 0.31
#: *Assumption* for the through-thickness (z) constants the paper does not give: the
#: MFC is transversely isotropic about the fibre axis (Ez = Ey, nu_xz = nu_xy,
#: G_xz = G_xy) with nu_yz = 0.31 and G_yz = Ey / (2 (1 + nu_yz)).
MFC_NU_YZ = 0.31
#: FC-3283
RHO_FLUID, MU_FLUID = 1820.0, 1.4e-3
#: Piezoelectric coefficients (m/V) per field regime (the MFC P1 data sheet values of the spec).
D_COEFFS = {"low": (400e-12, -170e-12), "high": (460e-12, -210e-12)}


def mfc_nu_yx() -> float:
    return MFC_NU_XY * MFC_EY / MFC_EX


@dataclass(frozen=True)
class Config:
    """Parameters of a robotic-fish run (SI units)."""

    dim: int = param(2, "", "2: section in the plane of motion (x, z); 3: the full scene",
                     choices=(2, 3))
    frequency: float = param(3.0, "Hz", "drive frequency f", min=0.0, min_exclusive=True,
                             max=200.0)
    waveform: str = param("sine", "", "drive voltage wave form (the paper's force sweep used "
                          "square)", choices=("sine", "square"))
    switch_time: float = param(0.0, "s", "square wave: time a switch between the levels takes "
                               "(a smooth swing); 0: an ideal jump", min=0.0, max=1.0)
    voltage_min: float = param(-500.0, "V", "lowest drive voltage (MFC rating: -500 V)",
                               min=-500.0, max=1500.0)
    voltage_max: float = param(1500.0, "V", "highest drive voltage (MFC rating: +1500 V)",
                               min=-500.0, max=1500.0)
    field_regime: str = param("high", "", "piezo coefficients: low field (d33 400, d31 -170 "
                              "pm/V) or high field (460, -210 pm/V)", choices=("low", "high"))
    d33: float | None = param(None, "m/V", "fibre-direction coefficient; none (or 0): the field "
                              "regime's", min=0.0, max=2e-9, resolve="d33_in_use")
    d31: float | None = param(None, "m/V", "cross-fibre coefficient; none (or 0): the field "
                              "regime's", min=-2e-9, max=0.0, resolve="d31_in_use")
    electrode_distance: float = param(0.5e-3, "m", "electrode distance W in eps = d V / W "
                                      "(docs/parameters.md)",
                                      min=1e-6, max=1e-2)
    fluid: bool = param(True, "", "false: the fish in vacuum (no fluid is assembled)")
    cycles: float = param(3.0, "", "drive cycles simulated", min=1.0, max=200.0)
    average_cycles: int = param(1, "", "last full cycles the mean thrust and the tail "
                                "amplitude are taken over", min=1, max=100)
    ramp_cycles: float = param(1.0, "", "cycles over which the voltage is ramped in "
                               "smoothly, (1 - cos) / 2; 0 switches it on at once",
                               min=0.0, max=50.0)
    steps_per_cycle: int = param(80, "", "time steps per drive cycle "
                                 "(docs/parameters.md)", min=4, max=10000)
    max_halvings: int = wp.max_halvings_param(0, "times a fixed step whose Newton solve fails is "
                                              "retried in halves (docs/parameters.md)")
    time_tolerance: float = wp.time_tolerance_param()
    max_dt: float = param(5e-3, "s", "largest time step (bounds dt at low frequencies)",
                          min=0.0, min_exclusive=True, max=1.0)
    order: int = wp.order_param(max=6)
    level: int = param(0, "", "mesh refinement level: each level halves the element sizes "
                       "along the body and in the fluid", min=0, max=4)
    body_h: float | None = param(None, "m", "element size along the body at level 0; none (or "
                                 "0): 2 mm (2D) / 15 mm (3D)", min=0.0, max=0.05,
                                 resolve="body_h_in_use")
    far_h: float | None = param(None, "m", "largest element size in the tank at level 0; none "
                                "(or 0): 40 mm (2D) / 120 mm (3D)", min=0.0, max=0.2,
                                resolve="far_h_in_use")
    length: float = param(0.167, "m", "body length, head to tail tip", min=0.05, max=0.4)
    mfc_length: float = param(0.085, "m", "MFC active length from the head", min=0.01,
                              max=0.3)
    mfc_height: float = param(0.028, "m", "MFC active height (3D; clipped to the body "
                              "outline)", min=0.005, max=0.1)
    head_height: float = param(0.035, "m", "body height at the head (3D)", min=0.005,
                               max=0.1)
    peduncle_height: float = param(0.010, "m", "body height at the peduncle (3D)",
                                   min=0.002, max=0.1)
    peduncle_x: float = param(0.130, "m", "peduncle position from the head", min=0.02,
                              max=0.4)
    fin_height: float = param(0.040, "m", "caudal fin height at the trailing edge (3D)",
                              min=0.002, max=0.13)
    weight_length: float = param(0.010, "m", "length of the steel weight on the head "
                                 "(assumption: not given in the paper)", min=0.001,
                                 max=0.05)
    t_cfrp: float = param(0.2e-3, "m", "CFRP plate thickness", min=1e-5, max=5e-3)
    t_mfc: float = param(0.3e-3, "m", "thickness of each MFC plate", min=1e-5, max=5e-3)
    t_weight: float = param(2.5e-3, "m", "total thickness of the head with the steel "
                            "weight", min=1e-4, max=2e-2)
    depth_2d: float | None = param(None, "m", "2D: depth the per-metre forces are multiplied by; "
                                   "none (or 0): mean body height (docs/parameters.md)",
                                   min=0.0, max=10.0, resolve="depth_2d_in_use")
    time_scheme: str = wp.time_scheme_param()
    theta_shift: float = wp.theta_shift_param(4.0, "c of the shifted Crank-Nicolson scheme, "
                                              "theta = 1/2 + c dt (docs/parameters.md)")
    newton_rtol: float = wp.newton_rtol_param()
    newton_max_iterations: int = wp.newton_max_iterations_param()
    newton_state_rtol: float = wp.newton_state_rtol_param()
    extension: str = wp.extension_param()
    # the laminate's Newton iterations need a third of the factorisations in this form
    # (docs/scenes/robotic_fish.md, "Why a step needs several factorisations")
    solid_form: str = wp.solid_form_param("hu_washizu")
    smagorinsky: float = wp.smagorinsky_param()
    # in the Hu-Washizu form 1e-4 keeps the quantities within 0.1 % at a third fewer Newton
    # iterations (docs/scenes/robotic_fish.md, "The step tolerance in the Hu-Washizu form")
    newton_step_rtol: float | None = wp.newton_step_rtol_param(
        None, "Newton tolerance of later steps; none: 1e-4 (Hu-Washizu), 1e-8 (displacement) "
        "(docs/parameters.md)",
        resolve="newton_step_rtol_in_use")
    newton_secant_pairs: int = wp.secant_pairs_param()
    # in 3D a refresh costs some 60 iterations: Krylov steps on the kept factorisation
    # instead (docs/scenes/robotic_fish.md, "Krylov steps in 3D")
    newton_krylov: int | None = wp.krylov_param(
        None, "GMRES products per Newton correction on a kept Jacobian before a refresh; "
        "none: 20 in 3D, 0 in 2D", resolve="newton_krylov_in_use")
    newton_step_reference: str = wp.newton_step_reference_param("start", "what newton_step_rtol is "
                                                                "relative to: start or last level "
                                                                "(docs/parameters.md)")
    newton_start: str = param("extrapolated", "", "where a later step's Newton iteration "
                              "starts: the extrapolated last two levels, or the last level",
                              choices=STEP_STARTS)
    newton_reuse: bool = param(True, "", "reuse the factorised Jacobian across Newton "
                               "iterations and steps")
    vtk: bool = wp.vtk_param()
    vtk_every: int = wp.vtk_every_param()

    steady = False

    @property
    def time_step(self) -> float:
        return min(1.0 / (self.frequency * self.steps_per_cycle), self.max_dt)

    @property
    def t_end(self) -> float:
        return self.cycles / self.frequency

    @property
    def time_events(self) -> tuple[float, ...]:
        """The drive's events a controlled step meets exactly: the ramp's end and, for
        the square wave, its switches (at the sine's zeros; a swing of ``switch_time``
        starts and ends half of it before and after)."""
        out = [self.ramp_cycles / self.frequency]
        if self.waveform == "square":
            half = 0.5 / self.frequency
            swing = 0.5 * min(self.switch_time, half)
            for k in range(1, int(math.floor(self.t_end / half)) + 1):
                out += [k * half - swing, k * half, k * half + swing]
        return tuple(sorted({e for e in out if 0.0 < e < self.t_end}))

    @property
    def coefficients(self) -> tuple[float, float]:
        """(d33, d31) in m/V: the given ones, else the field regime's."""
        return self.d33_in_use, self.d31_in_use

    @property
    def d33_in_use(self) -> float:
        return self.d33 or D_COEFFS[self.field_regime][0]

    @property
    def d31_in_use(self) -> float:
        return self.d31 or D_COEFFS[self.field_regime][1]

    @property
    def body_h_in_use(self) -> float:
        """The element size along the body at level 0 (m): ``body_h``, or the default."""
        return self.body_h or (H_BODY_2D if self.dim == 2 else H_BODY_3D)

    @property
    def newton_step_rtol_in_use(self) -> float:
        """``newton_step_rtol``, or 1e-4 (Hu-Washizu form) / 1e-8 (displacement form)."""
        if self.newton_step_rtol is not None:
            return self.newton_step_rtol
        return 1e-4 if self.solid_form == "hu_washizu" else 1e-8

    @property
    def newton_krylov_in_use(self) -> int:
        """GMRES products per Krylov correction: ``newton_krylov``, or 20 in 3D, 0 in 2D."""
        return wp.krylov_in_use(self.newton_krylov, self.dim)

    @property
    def far_h_in_use(self) -> float:
        """The largest element size in the tank at level 0 (m): ``far_h``, or the default."""
        return self.far_h or (H_FAR_2D if self.dim == 2 else H_FAR_3D)

    @property
    def depth_2d_in_use(self) -> float:
        """The depth 2D forces are multiplied by (m): ``depth_2d``, or the mean body height."""
        return depth(self)

    def check(self) -> None:
        if not self.voltage_max > self.voltage_min:
            raise InputError("voltage_max", self.voltage_max,
                             f"a number > voltage_min = {self.voltage_min}")
        if self.average_cycles > self.cycles - self.ramp_cycles:
            raise InputError("average_cycles", self.average_cycles,
                             f"at most cycles - ramp_cycles = {self.cycles - self.ramp_cycles}")
        if self.mfc_length + 1e-9 > self.length or self.peduncle_x + 1e-9 > self.length:
            raise InputError("length", self.length, "longer than mfc_length and peduncle_x")
        if self.weight_length + 1e-9 > self.mfc_length:
            raise InputError("weight_length", self.weight_length,
                             f"shorter than mfc_length = {self.mfc_length}")
        if not self.t_weight > self.t_cfrp + 2 * self.t_mfc:
            raise InputError("t_weight", self.t_weight,
                             f"thicker than the laminate, {self.t_cfrp + 2 * self.t_mfc}")
        if self.time_step * 2 > self.t_end:
            raise InputError("cycles", self.cycles, "long enough for two time steps")
        if self.length > 0.9 * TANK[0]:
            raise InputError("length", self.length, f"well inside the tank, {TANK[0]} m")
        if self.dim == 3 and max(self.head_height, self.fin_height) > 0.9 * TANK[1]:
            raise InputError("fin_height", self.fin_height, f"below the tank height {TANK[1]}")


#: Tank (x, y, z) = 590 x 133 x 440 mm; the fish is centred in x, y and z.
TANK = (0.590, 0.133, 0.440)


def head_x(config: Config) -> float:
    """x of the head (the clamp): the fish centred along the tank."""
    return 0.5 * (TANK[0] - config.length)


def body_height(config: Config, s):
    """Planform height at distance ``s`` from the head (numpy)."""
    c = config
    s = np.asarray(s, dtype=float)
    body = c.head_height + (c.peduncle_height - c.head_height) * s / c.peduncle_x
    fin = c.peduncle_height + (c.fin_height - c.peduncle_height) * (s - c.peduncle_x) / (
        c.length - c.peduncle_x)
    return np.where(s <= c.peduncle_x, body, fin)


def planform_area(config: Config) -> float:
    c = config
    return (0.5 * (c.head_height + c.peduncle_height) * c.peduncle_x
            + 0.5 * (c.peduncle_height + c.fin_height) * (c.length - c.peduncle_x))


def depth(config: Config) -> float:
    """The depth 2D forces are multiplied by (m)."""
    return config.depth_2d or planform_area(config) / config.length


# ----------------------------------------------------------------- geometry
#: Element size along the body at level 0 (m), and the far-field size of the tank.
H_BODY_2D, H_FAR_2D = 2.0e-3, 40e-3
H_BODY_3D, H_FAR_3D = 15.0e-3, 120e-3


def _layers_2d(c: Config):
    """The laminate's 2D layers as OCC faces named by material (x along body, y lateral)."""
    from netgen.occ import MoveTo

    x0, tc, tm = head_x(c), c.t_cfrp, c.t_mfc
    tw = 0.5 * (c.t_weight - tc - 2 * tm)  # steel above and below the laminate
    faces = []

    def rect(name, xa, ya, lx, ly):
        f = MoveTo(xa, ya).Rectangle(lx, ly).Face()
        f.faces.name = name
        faces.append(f)

    rect("cfrp", x0, -tc / 2, c.length, tc)
    rect("mfc_a", x0, tc / 2, c.mfc_length, tm)
    rect("mfc_b", x0, -tc / 2 - tm, c.mfc_length, tm)
    rect("steel", x0, tc / 2 + tm, c.weight_length, tw)
    rect("steel", x0, -tc / 2 - tm - tw, c.weight_length, tw)
    return faces


def make_mesh_2d(c: Config):
    """2D mesh: regions ``fluid``, ``cfrp``, ``mfc_a``, ``mfc_b``, ``steel``; boundaries
    ``wall``, ``opening`` (behind the tail), ``interface`` (fish in the fluid) and
    ``clamp`` (the head's front face)."""
    from netgen.occ import Glue, MoveTo, X

    s = 0.5**c.level
    solid = Glue(_layers_2d(c))
    solid.edges.name = "interface"
    for e in solid.edges:  # the head's front face, through every layer
        if abs(e.center.x - head_x(c)) < 1e-9:
            e.name = "clamp"
    hb = c.body_h_in_use * s
    for f in solid.faces:
        f.maxh = hb
    tank = MoveTo(0.0, -TANK[2] / 2).Rectangle(TANK[0], TANK[2]).Face()
    tank.edges.name = "wall"
    tank.edges.Max(X).name = "opening"
    return _mesh_in_tank(c, solid, tank, c.far_h_in_use * s, 2)


def _mesh_in_tank(c: Config, solid, tank, far_h: float, dim: int):
    """Mesh the fish (in the 2D tank unless ``c.fluid`` is false), curved to ``c.order``."""
    from netgen.meshing import MeshingParameters
    from netgen.occ import Glue, OCCGeometry
    from ngsolve import Mesh

    shape = solid
    if c.fluid:
        fluid = tank - solid
        fluid.faces.name = "fluid"
        shape = Glue([fluid, solid])
    mp = MeshingParameters(maxh=far_h, grading=0.3)
    mesh = Mesh(OCCGeometry(shape, dim=dim).GenerateMesh(mp))
    mesh.Curve(c.order)
    return mesh


def _planform_face(c: Config, x_from: float, x_to: float, y_clip: float | None = None):
    """The planform polygon (x, y) between x_from and x_to from the head, in z = 0 (one
    vertex per corner, shared by its two edges)."""
    from netgen.occ import MoveTo

    x0 = head_x(c)
    xs = [x_from] + [s for s in (c.peduncle_x,) if x_from < s < x_to] + [x_to]
    if y_clip is not None:  # where the outline crosses the clip: a corner of the clipped face
        cross = []
        for s0, s1 in zip(xs[:-1], xs[1:], strict=True):
            h0, h1 = float(body_height(c, s0)), float(body_height(c, s1))
            if (h0 - y_clip) * (h1 - y_clip) < 0:
                cross.append(s0 + (y_clip - h0) * (s1 - s0) / (h1 - h0))
        xs = sorted(xs + cross)
    top = []
    for s in xs:
        h = float(body_height(c, s)) / 2
        if y_clip is not None:
            h = min(h, y_clip / 2)
        top.append((x0 + s, h))
    pts = [(xp, -yp) for xp, yp in top] + top[::-1]  # counter-clockwise
    wp = MoveTo(*pts[0])
    for p in pts[1:]:
        wp = wp.LineTo(*p)
    return wp.Close().Face()


def make_mesh_3d(c: Config):
    """3D mesh of the fish alone (in vacuum): the layers as thin solids meshed with one
    prism layer each (Netgen's close-surface identification); names as in 2D.  In the
    tank: :func:`make_mesh_3d_layered`."""
    from netgen.meshing import IdentificationType
    from netgen.occ import Glue, Vec, Z

    s = 0.5**c.level
    tc, tm = c.t_cfrp, c.t_mfc
    tw = 0.5 * (c.t_weight - tc - 2 * tm)
    parts = []

    def plate(face, name, z0, t):
        body = face.Move(Vec(0, 0, z0)).Extrude(Vec(0, 0, t))
        body.faces.name = "interface"
        body.solids.name = name
        body.faces.Max(Z).Identify(body.faces.Min(Z), name + "_thin",
                                   IdentificationType.CLOSESURFACES)
        parts.append(body)

    # the CFRP plate in pieces so that every interface between layers matches face to face
    xw, xm = c.weight_length, c.mfc_length
    plate(_planform_face(c, 0.0, xw), "cfrp", -tc / 2, tc)
    plate(_planform_face(c, xw, xm), "cfrp", -tc / 2, tc)
    plate(_planform_face(c, xm, c.length), "cfrp", -tc / 2, tc)
    for a, b in ((0.0, xw), (xw, xm)):
        f = _planform_face(c, a, b, y_clip=c.mfc_height)
        plate(f, "mfc_a", tc / 2, tm)
        plate(f, "mfc_b", -tc / 2 - tm, tm)
    fw = _planform_face(c, 0.0, xw, y_clip=c.mfc_height)
    plate(fw, "steel", tc / 2 + tm, tw)
    plate(fw, "steel", -tc / 2 - tm - tw, tw)
    solid = Glue(parts)
    x0 = head_x(c)
    for f in solid.faces:
        if abs(f.center.x - x0) < 1e-9:
            f.name = "clamp"
    hb = c.body_h_in_use * s
    for f in solid.faces:
        f.maxh = hb
    return _mesh_in_tank(c, solid, None, c.far_h_in_use * s, 3)


#: The 3D tank's fluid layers (:func:`make_mesh_3d_layered`): the first one next to the
#: fish is body_h / 2 thick, each further one LAYER_GROWTH times the one before, up to far_h.
LAYER_GROWTH = 2.0

#: Netgen's grading of the 3D section: from the planform's 2.5-3.5 mm rims (where the MFC
#: is lower than the body) the cells grow fast to far_h, so that the extruded mesh stays
#: within what a direct solver factorises in seconds.
SECTION_GRADING = 0.7

#: Material of each of the five fish layers (z from below: steel, mfc_b, cfrp, mfc_a,
#: steel) in each column of the cross-section (:func:`_cross_section`).
COLUMNS = {"head": ("steel", "mfc_b", "cfrp", "mfc_a", "steel"),
           "mfc": ("fluid", "mfc_b", "cfrp", "mfc_a", "fluid"),
           "head_rim": ("fluid", "fluid", "cfrp", "fluid", "fluid"),
           "mfc_rim": ("fluid", "fluid", "cfrp", "fluid", "fluid"),
           "tail": ("fluid", "fluid", "cfrp", "fluid", "fluid"),
           "fluid": ("fluid",) * 5}


def _cross_section(c: Config, hb: float, hf: float):
    """Triangle mesh of the tank's (x, y) section with the planform's columns as regions:
    (points (n, 2), counter-clockwise triangles (m, 3), column name per triangle)."""
    from netgen.meshing import MeshingParameters
    from netgen.occ import Glue, MoveTo, OCCGeometry

    xw, xm = c.weight_length, c.mfc_length
    pieces = {"head": _planform_face(c, 0.0, xw, y_clip=c.mfc_height),
              "head_rim": _planform_face(c, 0.0, xw) - _planform_face(c, 0.0, xw, c.mfc_height),
              "mfc": _planform_face(c, xw, xm, y_clip=c.mfc_height),
              "mfc_rim": _planform_face(c, xw, xm) - _planform_face(c, xw, xm, c.mfc_height),
              "tail": _planform_face(c, xm, c.length)}
    for name, shape in pieces.items():
        shape.faces.name = name
        shape.faces.maxh = hb
    fish = Glue([shape for shape in pieces.values() if len(shape.faces)])
    tank = MoveTo(0.0, -TANK[1] / 2).Rectangle(TANK[0], TANK[1]).Face()
    fluid = tank - fish
    fluid.faces.name = "fluid"
    ng = OCCGeometry(Glue([fluid, fish]), dim=2).GenerateMesh(
        MeshingParameters(maxh=hf, grading=SECTION_GRADING))
    pts = np.array([p.p[:2] for p in ng.Points()])
    tris, names = [], []
    for el in ng.Elements2D():
        v = [p.nr - 1 for p in el.vertices]
        a, b, cc = pts[v]
        if (b[0] - a[0]) * (cc[1] - a[1]) - (b[1] - a[1]) * (cc[0] - a[0]) < 0:
            v = [v[0], v[2], v[1]]
        tris.append(v)
        names.append(ng.GetMaterial(el.index))
    return pts, np.array(tris), names


def _z_levels(c: Config, hb: float, hf: float) -> tuple[list[float], int]:
    """Layer boundaries across the tank (z) and the index of the fish's lowest one: one
    element layer per material, graded fluid layers to the walls."""
    tc, tm = c.t_cfrp, c.t_mfc
    tw = 0.5 * (c.t_weight - tc - 2 * tm)
    upper = [tc / 2, tc / 2 + tm, tc / 2 + tm + tw]
    z, h = upper[-1], hb / 2
    while z + 1.5 * h < TANK[2] / 2:  # the last layer at least half as thick as the one before
        z += h
        upper.append(z)
        h = min(LAYER_GROWTH * h, hf)
    upper.append(TANK[2] / 2)
    lower = [-u for u in reversed(upper)]
    return lower + upper, len(lower) - 3


def make_mesh_3d_layered(c: Config):
    """3D mesh in the tank: the (x, y) section (:func:`_cross_section`) extruded across
    the tank into prisms, one prism layer per laminate material and graded fluid layers.

    Netgen cannot close a tetrahedral tank mesh on the quadrilateral faces of the
    laminate's prisms, and with tetrahedra throughout it grades from the 0.2 mm layer
    edges into the fluid (430 933 unknowns at the coarsest mesh).  Extruded, every cell
    is as thin across the tank as its layer and as wide along the body as the section's
    triangle.  Regions and boundaries as :func:`make_mesh_3d`.
    """
    from netgen.meshing import Element2D, Element3D, FaceDescriptor, MeshPoint, Pnt
    from netgen.meshing import Mesh as NetgenMesh
    from ngsolve import Mesh

    s = 0.5**c.level
    hb, hf = c.body_h_in_use * s, c.far_h_in_use * s
    pts, tris, columns = _cross_section(c, hb, hf)
    zs, fish0 = _z_levels(c, hb, hf)
    regions = ("fluid", "cfrp", "mfc_a", "mfc_b", "steel")
    index = {r: i + 1 for i, r in enumerate(regions)}

    def material(t: int, layer: int) -> str:
        k = layer - fish0
        return COLUMNS[columns[t]][k] if 0 <= k < 5 else "fluid"

    ng = NetgenMesh(dim=3)
    ids = [[ng.Add(MeshPoint(Pnt(x, y, z))) for x, y in pts] for z in zs]
    for r in regions:
        ng.SetMaterial(index[r], r)
    for k in range(len(zs) - 1):
        lo, hi = ids[k], ids[k + 1]
        for t, (a, b, cc) in enumerate(tris):  # the bottom turns away from the top
            ng.Add(Element3D(index[material(t, k)], [lo[a], lo[cc], lo[b], hi[a], hi[cc], hi[b]]))
    descriptors: dict[tuple, int] = {}

    def face(name: str, inside: str, outside: str, vertices) -> None:
        """A boundary face whose vertices turn (right-handed) out of region ``inside``."""
        key = (name, inside, outside)
        if key not in descriptors:
            descriptors[key] = ng.Add(FaceDescriptor(
                surfnr=len(descriptors) + 1, domin=index[inside],
                domout=index.get(outside, 0), bc=len(descriptors) + 1))
        ng.Add(Element2D(descriptors[key], vertices))

    top = len(zs) - 1
    for t, (a, b, cc) in enumerate(tris):
        face("wall", "fluid", "", [ids[0][a], ids[0][cc], ids[0][b]])
        face("wall", "fluid", "", [ids[top][a], ids[top][b], ids[top][cc]])
        for k in range(fish0, fish0 + 6):  # between the fish layers and the fluid
            below, above = material(t, k - 1), material(t, k)
            if (below == "fluid") != (above == "fluid"):
                lvl = ids[k]
                if above == "fluid":
                    face("interface", below, above, [lvl[a], lvl[b], lvl[cc]])
                else:
                    face("interface", above, below, [lvl[a], lvl[cc], lvl[b]])
    edges: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for t, tri in enumerate(tris):
        for i in range(3):
            a, b = int(tri[i]), int(tri[(i + 1) % 3])
            edges.setdefault((min(a, b), max(a, b)), []).append((t, a, b))
    x0 = head_x(c)
    for sides in edges.values():
        if len(sides) == 1:  # on the tank's side walls: out of t, the edge turning a -> b
            t, a, b = sides[0]
            name = "opening" if min(pts[a][1], pts[b][1]) > TANK[1] / 2 - 1e-9 else "wall"
            for k in range(top):
                face(name, "fluid", "", [ids[k][a], ids[k][b], ids[k + 1][b], ids[k + 1][a]])
            continue
        clamp = max(abs(pts[sides[0][1]][0] - x0), abs(pts[sides[0][2]][0] - x0)) < 1e-9
        for k in range(fish0, fish0 + 5):
            mats = [material(t, k) for t, _, _ in sides]
            if (mats[0] == "fluid") == (mats[1] == "fluid"):
                continue
            solid = 0 if mats[1] == "fluid" else 1
            _, a, b = sides[solid]
            face("clamp" if clamp else "interface", mats[solid], mats[1 - solid],
                 [ids[k][a], ids[k][b], ids[k + 1][b], ids[k + 1][a]])
    for (name, _, _), nr in descriptors.items():
        ng.SetBCName(nr - 1, name)  # the name of face descriptor nr (numbered from 1)
    return Mesh(ng)


def make_mesh(config: Config):
    if config.dim == 2:
        return make_mesh_2d(config)
    return make_mesh_3d_layered(config) if config.fluid else make_mesh_3d(config)


# ---------------------------------------------------------------- materials
def materials(dim: int) -> dict:
    """Region to material.  2D: plate in cylindrical bending (docs/model-notes.md)."""
    from workbench.materials import OrthotropicSVK, StVenantKirchhoff

    cfrp = StVenantKirchhoff.from_young(E_CFRP, NU_CFRP, RHO_CFRP)
    steel = StVenantKirchhoff.from_young(E_STEEL, NU_STEEL, RHO_STEEL)
    if dim == 2:
        # (x, z) plane: fibre modulus of the plate (no strain along the height y); the
        # thickness direction z takes the cross-fibre constants (transverse isotropy)
        ex_plate = MFC_EX / (1 - MFC_NU_XY * mfc_nu_yx())
        mfc = OrthotropicSVK.plane_stress(ex_plate, MFC_EY, MFC_NU_XY, MFC_G, RHO_MFC)
    else:
        mfc = OrthotropicSVK.from_engineering(
            MFC_EX, MFC_EY, MFC_EY, MFC_NU_XY, MFC_NU_XY, MFC_NU_YZ, MFC_G, MFC_G,
            MFC_EY / (2 * (1 + MFC_NU_YZ)), rho=RHO_MFC)
    return {"cfrp": cfrp, "steel": steel, "mfc_a": mfc, "mfc_b": mfc}


# ---------------------------------------------------------------- actuation
#: Sign of ``tail_z`` toward which the drive's positive half-wave (``voltage_a > voltage_b``)
#: bends the tail: ``mfc_a`` lies on the +z (2D: +y) side of the CFRP plate and lengthens
#: along its fibres under a positive field (d33 > 0), so the laminate curves toward -z
#: (measured: the 1 Hz 3D run's first half-cycle, docs/scenes/robotic_fish.md).
POSITIVE_DRIVE_SIDE = -1


def voltages(config: Config, t):
    """(V_a, V_b) at time t: an NGSolve Parameter/CF gives CFs, a float gives floats."""
    c = config
    v_mid = 0.5 * (c.voltage_max + c.voltage_min)
    v_amp = 0.5 * (c.voltage_max - c.voltage_min)
    w = 2 * math.pi * c.frequency
    t_ramp = c.ramp_cycles / c.frequency
    # a square wave that swings over switch_time: sin(pi/2 u), u = sin(w t) / sin(pi f t_s)
    # clipped to [-1, 1] (u rises linearly through a zero of the sine, over t_s)
    a = math.sin(min(math.pi * c.frequency * c.switch_time, 0.5 * math.pi))
    if isinstance(t, (int, float)):
        sn = math.sin(w * t)
        if c.waveform == "sine":
            wave = sn
        elif a > 0:
            wave = math.sin(0.5 * math.pi * max(-1.0, min(1.0, sn / a)))
        else:
            wave = 1.0 if sn > 0 else -1.0 if sn < 0 else 0.0
        ramp = 1.0 if t >= t_ramp else 0.5 * (1 - math.cos(math.pi * t / t_ramp))
    else:
        from ngsolve import IfPos, cos, sin

        sn = sin(w * t)
        if c.waveform == "sine":
            wave = sn
        elif a > 0:
            u = IfPos(sn - a, 1.0, IfPos(-sn - a, -1.0, sn / a))
            wave = sin(0.5 * math.pi * u)
        else:
            wave = IfPos(sn, 1.0, IfPos(-sn, -1.0, 0.0))
        ramp = (IfPos(t - t_ramp, 1.0, 0.5 * (1 - cos(math.pi * t / t_ramp)))
                if t_ramp > 0 else 1.0)
    return ramp * (v_mid + v_amp * wave), ramp * (v_mid - v_amp * wave)


def free_strain_per_volt(config: Config) -> tuple[float, float]:
    """(eps_x, eps_y) per volt: d33 / W and d31 / W."""
    d33, d31 = config.coefficients
    return d33 / config.electrode_distance, d31 / config.electrode_distance


def active_strains(config: Config) -> dict:
    """Region to a function of time returning the active Green-Lagrange strain."""
    from ngsolve import CoefficientFunction

    ex, ey = free_strain_per_volt(config)
    dim = config.dim

    def plate(index):
        def strain(t):
            V = voltages(config, t)[index]
            if dim == 2:  # cylindrical bending: the height cannot contract
                return CoefficientFunction(((ex + mfc_nu_yx() * ey) * V, 0.0, 0.0, 0.0),
                                           dims=(2, 2))
            return CoefficientFunction((ex * V, 0.0, 0.0, 0.0, ey * V, 0.0, 0.0, 0.0, 0.0),
                                       dims=(3, 3))
        return strain

    return {"mfc_a": plate(0), "mfc_b": plate(1)}


# -------------------------------------------------------------------- build
def build(config: Config):
    """The mesh and the :class:`~workbench.problem.MonolithicProblem` of a run."""
    from workbench.fluid import FluidModel
    from workbench.newton import NewtonSettings
    from workbench.problem import BoundaryConditions, MonolithicProblem
    from workbench.solid import SolidModel

    mesh = make_mesh(config)
    solid = SolidModel(materials(config.dim), active_strain=active_strains(config))
    fluid = None
    if config.fluid:
        fluid = FluidModel(rho=RHO_FLUID, nu=MU_FLUID / RHO_FLUID,
                           smagorinsky=config.smagorinsky)
        # the opening's backflow term: without it, the 2D square drive's jets feed a
        # circulation in through the opening until the run fails (docs/scenes/robotic_fish.md)
        bcs = BoundaryConditions(velocity_dirichlet="wall|clamp",
                                 displacement_dirichlet="wall|opening|clamp",
                                 forces={"fish": "interface|clamp"}, backflow="opening")
    else:
        bcs = BoundaryConditions(velocity_dirichlet="clamp", displacement_dirichlet="clamp")
    newton = NewtonSettings.from_config(config)
    # the stiff laminate takes about five Newton iterations per step (measured 3-8)
    solves = 5 * round(config.t_end / config.time_step)
    problem = MonolithicProblem(mesh, order=config.order, fluid=fluid, solid=solid, bcs=bcs,
                                newton=newton, extension=config.extension,
                                expected_solves=solves, solid_form=config.solid_form)
    return mesh, problem


def tail_point(config: Config) -> tuple[float, ...]:
    x = head_x(config) + config.length
    return (x, 0.0) if config.dim == 2 else (x, 0.0, 0.0)


# ---------------------------------------------------------------------- run
def headline(config: Config) -> tuple[str, ...]:
    return ("thrust_mean", "tail_amplitude") if config.fluid else ("tail_amplitude",)


def cycle_statistics(config: Config, series: dict) -> dict[str, float]:
    """Means and amplitudes over the last ``average_cycles`` full drive cycles; the tail's
    frequency from its mean crossings after the ramp."""
    from workbench.quantities import crossing_frequency

    t = series["time"]
    T = 1.0 / config.frequency
    t1 = t[-1]
    t0 = t1 - config.average_cycles * T
    win = t >= t0 - 1e-9 * T
    after = t >= config.ramp_cycles * T - 1e-9 * T

    def mean(q):
        return float(np.trapezoid(series[q][win], t[win]) / (t[win][-1] - t[win][0]))

    z = series["tail_z"][win]
    out = {"tail_amplitude": float(0.5 * (z.max() - z.min())),
           "tail_mean": float(0.5 * (z.max() + z.min())),
           "tail_frequency": crossing_frequency(t[after], series["tail_z"][after])}
    if "thrust" in series:
        th = series["thrust"][win]
        out.update(thrust_mean=mean("thrust"),
                   thrust_amplitude=float(0.5 * (th.max() - th.min())),
                   lateral_force_mean=mean("force_lateral"))
        if config.dim == 2:
            out["thrust_mean_per_depth"] = out["thrust_mean"] / depth(config)
            out["depth_2d"] = depth(config)
    return out


def run(config: Config, progress=None, out_dir=None, context=None):
    """Run the fish (in the :class:`~workbench.runner.RunContext` ``context``); returns a
    :class:`workbench.result.Result`."""
    from workbench.runner import SceneRun

    mesh, problem = build(config)
    job = SceneRun("robotic_fish", config, problem, out_dir=out_dir, progress=progress,
                   context=context)
    rec = job.rec
    tip = rec.point(tail_point(config))
    lateral = 1 if config.dim == 2 else 2
    scale = depth(config) if config.dim == 2 else 1.0

    def record(step: int, t: float) -> None:
        d = tip(problem.component("d"))
        va, vb = voltages(config, t)
        row = {"time": t, "voltage_a": va, "voltage_b": vb, "tail_z": d[lateral],
               "tail_x": d[0], "kinetic_energy": problem.kinetic_energy() * scale}
        forces = problem.forces()
        if "fish" in forces:
            f = forces["fish"] * scale
            row.update(thrust=-f[0], force_lateral=f[lateral])
        rec.add(step, row)

    job.record, job.quantities = record, lambda s: cycle_statistics(config, s)
    return job.run()


def accuracy_ladder(base: dict):
    """The accuracy study's ladder: the 2D fish in vacuum at 5 Hz, two cycles (one ramped in,
    one measured), order 2 and 3, body_h 4, 2, 1 mm, 40, 80 and 160 steps per cycle.

    Errors against the finest rung (no published value); the observed order along
    body_h at k = 2 and 80 steps per cycle.
    """
    from workbench.ladder import LadderSpec

    fixed = {"dim": 2, "fluid": False, "frequency": 5.0, "cycles": 2.0, "ramp_cycles": 1.0,
             "average_cycles": 1, **dict(base)}

    def rung(k, h_mm, steps):
        return (f"k{k} h{h_mm:g} s{steps}",
                {"order": k, "body_h": h_mm * MM, "steps_per_cycle": steps})

    rungs = (rung(2, 4, 80), rung(2, 2, 80), rung(2, 1, 80), rung(3, 4, 80), rung(3, 2, 80),
             rung(2, 2, 40), rung(2, 2, 160))
    return LadderSpec(base=fixed, rungs=rungs, quantities=("tail_amplitude", "tail_frequency"),
                      sequence=("k2 h4 s80", "k2 h2 s80", "k2 h1 s80"))


SCENE = Scene(name="robotic_fish",
              summary="MFC-driven soft robotic fish, head clamped in FC-3283 (Zhao et al. 2014)",
              config=Config, run=run, headline=headline,
              coarse={"dim": 2, "fluid": False, "order": 2, "frequency": 5.0,
                      "cycles": 1.5, "average_cycles": 1, "ramp_cycles": 0.5,
                      "body_h": 0.004},
              ladder=accuracy_ladder,
              # a 2D run's forces and energy are multiplied by the tank's depth (depth_2d)
              units={"thrust": "N", "force_lateral": "N", "thrust_mean": "N",
                     "kinetic_energy": "J"})
