"""Scene ``pneunet``: a PneuNets soft pneumatic bending actuator with the air inside.

Maruthavanan, Seibel, Schlattmann (2021), Actuators 10(7), 163: eleven
silicone chambers on a base with an inextensible paper layer, pressurised
through an inlet tube above the first chamber.  Axes (SI units): x along the
actuator, y up (gravity -y), z the depth (3D).

Variants (``variant``): ``chamber2d``, one chamber on its base, clamped at
both outer edges; ``section2d`` (default), a plane-strain section through the
channel (with springs across it, ``channel_bridges``); ``full3d``, the
actuator in 3D (``symmetry``: the half depth).  ``clamp`` selects the fixed
faces.  Models (``model``): ``fsi``, incompressible Navier-Stokes air
(unknown p_dyn = p - P(t)) coupled monolithically (ALE) to the silicone;
``fem``, the follower pressure P(t) on the cavity walls.  The inlet pressure
is P(t) = peak_pressure min(t / ramp_time, 1).

Run: a static step under gravity, then the pressurisation from t = 0 to
``ramp_time`` (+ ``hold_time``) in ``steps`` steps (``max_halvings``).
Silicone: Yeoh with a volumetric term (``bulk_modulus``), order ``order``;
paper: a :class:`workbench.materials.Membrane`; contact: ``contact`` with a
:class:`workbench.contact.GapMonitor` that raises
:class:`workbench.errors.ContactRequired`.

Quantities (at t = ramp_time): ``tip_dx``, ``tip_dy``, ``tip_dx_gravity``,
``tip_dy_gravity``, ``tip_top_dx_gravity``, ``tip_top_dy_gravity`` (m),
``dP_ave_max``, ``dP_first_max``, ``dP_last_max`` (Pa), ``inlet_velocity_max``,
``air_velocity_max`` (m/s), ``gap_min`` (m), ``peak_pressure`` (Pa).  Series:
``time``, ``inlet_pressure``, ``tip_dx``, ``tip_dy``, ``dP_ave``, ``dP_first``,
``dP_last``, ``inlet_velocity``, ``air_velocity``, ``gap``, ``wall_outward``,
``volume_01`` ...  The geometry, the assumptions, the reasoning and the
measurements: docs/model-notes.md and docs/scenes/pneunet.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench import params as wp
from workbench.errors import InputError
from workbench.params import param
from workbench.scene import Scene

MM = 1e-3

# ---------------------------------------------------------------- material data
C1, C2, C3, RHO_SILICONE = 0.11e6, 0.02e6, 0.0, 1130.0
E_PAPER, NU_PAPER, RHO_PAPER, T_PAPER = 6.5e9, 0.2, 750.0, 0.1 * MM
RHO_AIR, MU_AIR = 1.204, 1.81e-5
GRAVITY = 9.81

# --------------------------------------------------------------- dimensions (m)
CHAMBER_W, CHAMBER_H, CHAMBER_GAP = 8 * MM, 15 * MM, 2 * MM
SIDE_WALL, TOP_WALL = 1 * MM, 2 * MM
CHANNEL = 2 * MM
BASE_LAYER = 2 * MM  # each of the two silicone layers
INLET_D = 2 * MM
#: Geometric tolerance (m) of the naming of faces and edges (OCC boxes are padded by 1e-7).
TOL = 1e-6

#: ``h_channel`` (full3d) that puts at least three air cells across the 2 mm channel and the
#: inlet tube (tests/test_pneunet.py; docs/scenes/pneunet.md, "full3d").
H_CHANNEL_3_CELLS = 0.48 * MM

VARIANTS = ("chamber2d", "section2d", "full3d")
#: Readings of the clamp (``clamp``; chamber2d has its own: both outer edges).
CLAMPS = ("left_top", "chamber_left_top", "left", "chamber_left", "chamber_sides_top")
#: Readings of the silicone that joins neighbouring chambers across their gap (``channel_link``).
CHANNEL_LINKS = ("tube", "full")

#: The gravity step: load increments down to 2^-GRAVITY_SPLITS of the weight (the free
#: actuator sags by centimetres, which one Newton solve does not reach).
GRAVITY_SPLITS = 10
#: The gravity step's continuation starts at this fraction of the weight and doubles it
#: after easy increments: measured on the eleven-chamber actuator (FEM), 2D section 501
#: Newton iterations in 64 s against 457 in 97 s from the full weight (seven failed halvings
#: first); in 3D the full weight and its half each failed after 20-25 s, its quarter after
#: 30 iterations (372 s), where 1/256 converged in 18 and the next ones in 4.
GRAVITY_FIRST_INCREMENT = 2.0**-8
#: Relative Newton tolerance of the gravity step's increments short of the full weight
#: (stepping stones; the last increment is solved to ``newton_rtol``): measured on the
#: eleven-chamber section, 308 Newton iterations and 127 factorisations against 501 and 162
#: at ``newton_rtol`` (1e-8), 96 s against 121 s, the same tip to 4e-10 m.
GRAVITY_INCREMENT_RTOL = 1e-6
#: Newton iterations a gravity step is expected to take (for the choice to compile integrands).
GRAVITY_SOLVES = 500


@dataclass(frozen=True)
class Config:
    """Parameters of a PneuNets run (SI units)."""

    variant: str = param("section2d", "", "chamber2d: 2D single chamber; section2d: plane-strain "
                         "section; full3d: the actuator in 3D", choices=VARIANTS)
    model: str = param("fsi", "", "fsi: the air inside, coupled; fem: the silicone only with "
                       "a uniform pressure on the cavity walls", choices=("fsi", "fem"))
    ramp_time: float = param(1.0, "s", "the inlet pressure rises linearly from 0 to "
                             "peak_pressure over this time", min=1e-4, min_exclusive=False,
                             max=100.0)
    peak_pressure: float = param(50e3, "Pa", "inlet pressure at the end of the ramp "
                                 "(gauge)", min=0.0, max=200e3)
    hold_time: float = param(0.0, "s", "time simulated at the peak pressure after the ramp",
                             min=0.0, max=100.0)
    steps: int = param(20, "", "time steps over the ramp (the hold uses the same step)",
                       min=1, max=100000)
    max_halvings: int = wp.max_halvings_param(6)
    time_tolerance: float = wp.time_tolerance_param()
    chambers: int = param(11, "", "number of chambers (section2d, full3d; chamber2d has "
                          "one)", min=2, max=11)
    order: int = wp.order_param(doc="order k of velocity and displacement (air pressure k-1) "
                                "and of the geometry (docs/parameters.md)")
    h: float | None = param(None, "m", "element size in the silicone; none (or 0): 1 mm (2D) / "
                            "2 mm (3D)", min=0.0, max=0.01, resolve="h_solid")
    h_air: float | None = param(None, "m", "element size in the air; none (or 0): 1 mm (2D) / "
                                "3 mm (3D)", min=0.0, max=0.01, resolve="h_fluid")
    h_channel: float | None = param(None, "m", "element size in the air of the channels and "
                                    "the inlet tube; none (or 0): h_air (docs/parameters.md)",
                                    min=0.0, max=0.01, resolve="h_channel_air")
    bulk_modulus: float = param(22e6, "Pa", "bulk modulus kappa of the silicone's volumetric "
                                "term (100 x the shear modulus 2 C1: Poisson 0.495)",
                                min=0.0, min_exclusive=True, max=1e10)
    gravity: bool = param(True, "", "gravity (-y) on the silicone and the paper")
    depth: float = param(15 * MM, "m", "out-of-plane depth of chambers and base (3D; the "
                         "Soft Robotics Toolkit's chamber width)", min=5 * MM, max=0.1)
    channel_roof: float = param(1 * MM, "m", "silicone over (and, in 3D, beside) the "
                                "channel between chambers (assumption)", min=0.3 * MM,
                                max=3 * MM)
    channel_link: str = param("tube", "", "what joins the chambers across their gap: tube "
                              "round the channel, or full depth (docs/parameters.md)",
                              choices=CHANNEL_LINKS)
    end_wall: float = param(1 * MM, "m", "full3d: the chambers' front and back walls (normal "
                            "to z) (docs/parameters.md)",
                            min=0.5 * MM, max=3 * MM)
    contact: str = param("penalty", "", "contact between facing chamber walls: penalty, or monitor "
                         "(stop on touch) (docs/parameters.md)",
                         choices=("penalty", "monitor"))
    contact_penalty: float = param(30.0, "", "penalty stiffness in units of the silicone's "
                                   "shear modulus per element size, 2 C1 / h", min=0.1,
                                   max=1e4)
    channel_bridges: bool = param(True, "", "section2d: springs across the channel for the "
                                  "cut-away silicone (docs/parameters.md)")
    min_gap: float = param(0.0, "m", "contact=monitor: the least gap of facing walls before the "
                           "run stops (docs/parameters.md)", min=-1e-3, max=1e-3)
    extension: str = wp.extension_param(doc="mesh extension operator in the air "
                                        "(docs/parameters.md)")
    smagorinsky: float = wp.smagorinsky_param()
    eddy_viscosity: str = wp.eddy_viscosity_param()
    convection_velocity: str = wp.convection_velocity_param()
    time_scheme: str = wp.time_scheme_param("implicit_euler", "time discretisation "
                                            "(docs/parameters.md)")
    theta_shift: float = wp.theta_shift_param(doc="c of the shifted Crank-Nicolson scheme")
    solid_form: str = wp.solid_form_param()
    newton_rtol: float = wp.newton_rtol_param()
    newton_step_rtol: float = wp.newton_step_rtol_param(1e-6, "Newton tolerance of later time "
                                                        "steps (from the extrapolated start)")
    newton_max_iterations: int = wp.newton_max_iterations_param(30)
    newton_state_rtol: float = wp.newton_state_rtol_param()
    newton_secant_pairs: int = wp.secant_pairs_param()
    # on the 3D actuator's larger meshes a refresh costs more than Krylov steps on the kept
    # factorisation (docs/scenes/pneunet.md, "full3d")
    newton_krylov: int | None = wp.krylov_param(
        None, "GMRES products per Newton correction on a kept Jacobian before a refresh; "
        "none: 20 in 3D, 0 in 2D", resolve="newton_krylov_in_use")
    clamp: str = param("left_top", "", "section2d, full3d: which faces are fixed (readings of "
                       "the paper's clamp, docs/model-notes.md)", choices=CLAMPS)
    symmetry: bool = param(True, "", "full3d: model the half z <= depth/2 with a mirror plane; "
                           "false: all (docs/parameters.md)")
    vtk: bool = wp.vtk_param()
    vtk_every: int = wp.vtk_every_param(1)

    steady = False

    @property
    def dim(self) -> int:
        return 3 if self.variant == "full3d" else 2

    @property
    def n_chambers(self) -> int:
        return 1 if self.variant == "chamber2d" else self.chambers

    @property
    def time_step(self) -> float:
        return self.ramp_time / self.steps

    @property
    def t_end(self) -> float:
        return self.ramp_time + self.hold_time

    @property
    def time_events(self) -> tuple[float, ...]:
        """The drive's events a controlled step meets exactly: the ramp's end."""
        return (self.ramp_time,)

    #: The local error is the displacement's: the air's and the walls' velocity ring after
    #: the ramp's onset, which the tip does not depend on (docs/time-stepping.md).
    time_error_fields = ("d",)

    @property
    def h_solid(self) -> float:
        return self.h or (1 * MM if self.dim == 2 else 2 * MM)

    @property
    def h_fluid(self) -> float:
        return self.h_air or (1 * MM if self.dim == 2 else 3 * MM)

    @property
    def newton_krylov_in_use(self) -> int:
        """GMRES products per Krylov correction: ``newton_krylov``, or 20 in 3D, 0 in 2D."""
        return wp.krylov_in_use(self.newton_krylov, self.dim)

    @property
    def h_channel_air(self) -> float:
        return self.h_channel or self.h_fluid

    @property
    def clamp_base(self) -> bool:
        """Whether the left face is fixed over the base too (else above the base only)."""
        return not self.clamp.startswith("chamber_")

    @property
    def clamp_top(self) -> bool:
        """Whether the first chamber's top face is fixed."""
        return self.clamp.endswith("_top")

    @property
    def clamp_boundaries(self) -> str:
        """The fixed boundaries (a regex of boundary names)."""
        if self.variant != "chamber2d" and self.clamp == "chamber_sides_top":
            return "clamp|gap1a"  # the first chamber's right wall keeps its contact name
        return "clamp"

    def check(self) -> None:
        if self.channel_roof + CHANNEL > CHAMBER_H - TOP_WALL - 1 * MM:
            raise InputError("channel_roof", self.channel_roof,
                             "a roof leaving at least 1 mm of wall above the channel")
        if self.dim == 3 and CHANNEL + 2 * self.channel_roof > self.depth - 2 * self.end_wall:
            raise InputError("channel_roof", self.channel_roof,
                             f"a channel with its walls inside the depth {self.depth}")
        if self.hold_time > 0 and self.hold_time < self.time_step:
            raise InputError("hold_time", self.hold_time,
                             f"0 or at least one time step ({self.time_step:g} s)")


def inlet_pressure(config: Config, t):
    """P(t) = peak min(t / ramp, 1): a float for a float, a CoefficientFunction for a Parameter."""
    if isinstance(t, (int, float)):
        return config.peak_pressure * min(max(t, 0.0) / config.ramp_time, 1.0)
    from ngsolve import IfPos

    s = t / config.ramp_time
    return config.peak_pressure * IfPos(s - 1.0, 1.0, s)


# ------------------------------------------------------------------ geometry
@dataclass(frozen=True)
class Layout:
    """Coordinates (m) of the actuator's parts for ``n`` chambers."""

    n: int
    roof: float
    depth: float = 15 * MM
    #: Thickness (m) of the chambers' walls normal to z (3D).
    end_wall: float = SIDE_WALL
    #: Whether the silicone between neighbouring chambers spans the whole depth (else a
    #: tube of ``roof`` around the channel).
    full_link: bool = False

    @property
    def pitch(self) -> float:
        return CHAMBER_W + CHAMBER_GAP

    @property
    def length(self) -> float:
        return self.n * CHAMBER_W + (self.n - 1) * CHAMBER_GAP

    @property
    def y0(self) -> float:
        """Top of the base = bottom of the chambers."""
        return 2 * BASE_LAYER

    @property
    def y_top(self) -> float:
        return self.y0 + CHAMBER_H

    def chamber_x(self, i: int) -> tuple[float, float]:
        """Outer x-range of chamber i (0-based)."""
        return i * self.pitch, i * self.pitch + CHAMBER_W

    def cavity(self, i: int) -> tuple[float, float, float, float]:
        x0, x1 = self.chamber_x(i)
        return x0 + SIDE_WALL, x1 - SIDE_WALL, self.y0, self.y_top - TOP_WALL

    def channel(self, i: int) -> tuple[float, float, float, float]:
        """The channel from chamber i to i + 1."""
        x1 = self.chamber_x(i)[1]
        return x1 - SIDE_WALL, x1 + CHAMBER_GAP + SIDE_WALL, self.y0, self.y0 + CHANNEL

    @property
    def inlet_x(self) -> float:
        return 0.5 * CHAMBER_W


def layout(config: Config) -> Layout:
    return Layout(config.n_chambers, config.channel_roof, config.depth, config.end_wall,
                  config.channel_link == "full")


def _close(a: float, b: float) -> bool:
    return abs(a - b) < TOL


def _rect(x0, x1, y0, y1):
    from netgen.occ import MoveTo

    return MoveTo(x0, y0).Rectangle(x1 - x0, y1 - y0).Face()


def geometry_2d(config: Config, with_air: bool):
    """The 2D OCC geometry: faces ``silicone`` (and ``air``), edges named as in
    :func:`name_boundaries_2d`."""
    g = layout(config)
    L = g.length
    lower = _rect(0, L, 0, BASE_LAYER)
    top = _rect(0, L, BASE_LAYER, g.y0)
    for i in range(g.n):
        x0, x1 = g.chamber_x(i)
        top = top + _rect(x0, x1, g.y0, g.y_top)
        if i < g.n - 1:
            c = g.channel(i)
            top = top + _rect(x1, x1 + CHAMBER_GAP, g.y0, c[3] + g.roof)
    r = 0.5 * INLET_D
    parts = [_rect(*g.cavity(i)) for i in range(g.n)]
    parts += [_rect(*g.channel(i)) for i in range(g.n - 1)]
    parts.append(_rect(g.inlet_x - r, g.inlet_x + r, g.cavity(0)[3], g.y_top))
    shape = _glue_with_air(config, lower, top, parts, with_air, 2)
    name_boundaries_2d(config, shape)
    return shape


def _glue_with_air(config: Config, lower, top, parts, with_air: bool, dim: int):
    """Cut the cavity network ``parts`` (the cavities, then the channels and the inlet
    tube) out of the chamber layer ``top``; glue the base, the chamber layer and
    (``with_air``) the air parts into one conforming shape, the channels and the tube
    meshed at ``h_channel``.

    The air parts are glued in even without air, so that the walls are split
    where cavities and channels meet (their names differ)."""
    from netgen.occ import Glue

    hole = parts[0]
    for p in parts[1:]:
        hole = hole + p
    top = top - hole

    def regions(shape):
        return shape.faces if dim == 2 else shape.solids

    silicone = [lower, top]
    if config.variant != "chamber2d" and not config.clamp_base:
        # the left face ends at the chamber floor: the base's upper layer and the chamber
        # layer as two solids, so that the left face is split at y = y0
        g = layout(config)
        silicone = [lower] + _split_at_height(top, g.y0, g.length, dim)
    for s in silicone:
        regions(s).name = "silicone"
        regions(s).maxh = config.h_solid
    n = layout(config).n  # the cavities come first, then the channels and the tube
    for k, p in enumerate(parts):
        regions(p).name = "air"
        regions(p).maxh = config.h_fluid if k < n else config.h_channel_air
        if k >= n:  # and their walls, shared with the silicone and the cavities
            (p.edges if dim == 2 else p.faces).maxh = config.h_channel_air
    shape = Glue(silicone + parts)
    if not with_air:  # the silicone alone, its walls split where the air parts meet
        shape = Glue([r for r in regions(shape) if r.name == "silicone"])
    return shape


def _split_at_height(shape, y: float, length: float, dim: int) -> list:
    """``shape`` cut by the plane y = const into the parts below and above it."""
    big = 2 * length + 1.0
    if dim == 2:
        below, above = _rect(-big, big, -big, y), _rect(-big, big, y, big)
    else:
        from netgen.occ import Box, Pnt

        below = Box(Pnt(-big, -big, -big), Pnt(big, y, big))
        above = Box(Pnt(-big, y, -big), Pnt(big, big, big))
    return [shape * below, shape * above]


def _edge_box(e):
    (x0, y0, _), (x1, y1, _) = e.bounding_box
    return x0, x1, y0, y1


def _on_rect_side(box, rect) -> bool:
    """Whether an edge (bounding box) lies on a side of the rectangle ``rect``."""
    x0, x1, y0, y1 = box
    a0, a1, b0, b1 = rect
    tol = TOL
    inside_x = x0 >= a0 - tol and x1 <= a1 + tol
    inside_y = y0 >= b0 - tol and y1 <= b1 + tol
    on_x = _close(x0, x1) and (_close(x0, a0) or _close(x0, a1))
    on_y = _close(y0, y1) and (_close(y0, b0) or _close(y0, b1))
    return inside_x and inside_y and (on_x or on_y)


def _inside(box, rect) -> bool:
    """Whether the edge's midpoint lies strictly inside ``rect``."""
    x0, x1, y0, y1 = box
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    a0, a1, b0, b1 = rect
    tol = TOL
    return a0 + tol < cx < a1 - tol and b0 + tol < cy < b1 - tol


def _air_wall_name(g: Layout, k: int, in_top_face: bool, flat_y: float | None) -> str:
    """Name of a wall of air part k (cavities, then channels, then the inlet tube);
    ``flat_y`` is the height of a horizontal wall, None otherwise."""
    if k < g.n:
        return f"chamber{k + 1}"
    if k < 2 * g.n - 1:
        if flat_y is not None and _close(flat_y, g.y0):
            return "channel_floor"
        if flat_y is not None and _close(flat_y, g.y0 + CHANNEL):
            return "channel_roof"
        return "channel"
    return "inlet" if in_top_face else "inlet_wall"


def name_boundaries_2d(config: Config, shape) -> None:
    """Name every edge by where it is.

    ``chamber<i>`` (1-based) the walls of cavity i, ``channel`` the channel
    walls, ``inlet_wall`` the tube through the top wall, ``inlet`` its end in
    the top face, ``air_internal`` edges between air parts,
    ``paper`` the base's mid-line, ``clamp`` the fixed faces, ``gap<i>a`` /
    ``gap<i>b`` the outer faces of chamber i's right / chamber i+1's left
    wall, ``outer`` the rest of the silicone's outside.
    """
    g = layout(config)
    r = 0.5 * INLET_D
    cavities = [g.cavity(i) for i in range(g.n)]
    channels = [g.channel(i) for i in range(g.n - 1)]
    tube_in = (g.inlet_x - r, g.inlet_x + r, cavities[0][3], g.y_top)
    air = cavities + channels + [tube_in]
    for e in shape.edges:
        box = _edge_box(e)
        x0, x1, y0, y1 = box
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        name = None
        hits = [k for k, a in enumerate(air) if _on_rect_side(box, a)]
        if len(hits) > 1 or any(_inside(box, a) for a in air):
            name = "air_internal"
        elif hits:
            name = _air_wall_name(g, hits[0], _close(y0, y1) and _close(cy, g.y_top),
                                  cy if _close(y0, y1) else None)
        elif _close(y0, y1) and _close(cy, BASE_LAYER):
            name = "paper"
        elif config.variant == "chamber2d":
            name = "clamp" if (_close(x0, x1) and (_close(cx, 0.0) or _close(cx, g.length))
                               ) else "outer"
        elif _close(x0, x1) and _close(cx, 0.0):
            name = "clamp" if config.clamp_base or cy > g.y0 else "outer"
        elif _close(y0, y1) and _close(cy, g.y_top) and x1 <= CHAMBER_W + TOL:
            name = "clamp" if config.clamp_top else "outer"
        elif _close(x0, x1):
            name = "outer"
            for i in range(g.n - 1):
                right = g.chamber_x(i)[1]
                if _close(cx, right) and cy > g.y0:
                    name = f"gap{i + 1}a"
                elif _close(cx, right + CHAMBER_GAP) and cy > g.y0:
                    name = f"gap{i + 1}b"
        else:
            name = "outer"
        e.name = name


def geometry_3d(config: Config, with_air: bool):
    """The 3D OCC geometry (solids ``silicone`` and ``air``), faces named as in 2D."""
    from netgen.occ import Box, Cylinder, Pnt, Y

    g = layout(config)
    L, D = g.length, g.depth
    zc = 0.5 * D
    lower = Box(Pnt(0, 0, 0), Pnt(L, BASE_LAYER, D))
    top = Box(Pnt(0, BASE_LAYER, 0), Pnt(L, g.y0, D))
    hw = 0.5 * CHANNEL + g.roof
    for i in range(g.n):
        x0, x1 = g.chamber_x(i)
        top = top + Box(Pnt(x0, g.y0, 0), Pnt(x1, g.y_top, D))
        if i < g.n - 1:
            c = g.channel(i)
            z0, z1 = (0.0, D) if g.full_link else (zc - hw, zc + hw)
            top = top + Box(Pnt(x1, g.y0, z0), Pnt(x1 + CHAMBER_GAP, c[3] + g.roof, z1))
    r = 0.5 * INLET_D
    parts = []
    for i in range(g.n):
        a0, a1, b0, b1 = g.cavity(i)
        parts.append(Box(Pnt(a0, b0, g.end_wall), Pnt(a1, b1, D - g.end_wall)))
    for i in range(g.n - 1):
        a0, a1, b0, b1 = g.channel(i)
        parts.append(Box(Pnt(a0, b0, zc - 0.5 * CHANNEL), Pnt(a1, b1, zc + 0.5 * CHANNEL)))
    b1 = g.cavity(0)[3]
    parts.append(Cylinder(Pnt(g.inlet_x, b1, zc), Y, r, g.y_top - b1))
    if config.symmetry:  # the half z <= zc
        half = Box(Pnt(-L, -L, -D), Pnt(2 * L, 2 * L, zc))
        lower, top = lower * half, top * half
        parts = [p * half for p in parts]
    shape = _glue_with_air(config, lower, top, parts, with_air, 3)
    name_boundaries_3d(config, shape)
    return shape


def name_boundaries_3d(config: Config, shape) -> None:
    """Name every face as :func:`name_boundaries_2d` names the 2D edges; with
    ``symmetry`` the faces in the mid-plane are ``symmetry``."""
    g = layout(config)
    r = 0.5 * INLET_D
    D, zc = g.depth, 0.5 * g.depth
    tol = TOL
    z_tube = zc if config.symmetry else zc + r  # the tube's far side
    cav = [g.cavity(i) for i in range(g.n)]
    chan = [g.channel(i) for i in range(g.n - 1)]

    def in_box(p, a0, a1, b0, b1, c0, c1, strict=False):
        t = -tol if strict else tol
        return (a0 - t <= p[0] <= a1 + t and b0 - t <= p[1] <= b1 + t
                and c0 - t <= p[2] <= c1 + t)

    for f in shape.faces:
        (x0, y0, z0), (x1, y1, z1) = f.bounding_box
        c = f.center
        p = (c.x, c.y, c.z)
        boxes = [(a0, a1, b0, b1, g.end_wall, D - g.end_wall) for a0, a1, b0, b1 in cav]
        boxes += [(a0, a1, b0, b1, zc - 0.5 * CHANNEL, zc + 0.5 * CHANNEL)
                  for a0, a1, b0, b1 in chan]
        tube_in = (g.inlet_x - r, g.inlet_x + r, cav[0][3], g.y_top, zc - r, z_tube)
        on = [k for k, b in enumerate(boxes + [tube_in])  # the whole face in the part's box
              if in_box((x0, y0, z0), *b) and in_box((x1, y1, z1), *b)]
        inner = [k for k, b in enumerate(boxes + [tube_in]) if in_box(p, *b, strict=True)]
        flat_x, flat_y = _close(x0, x1), _close(y0, y1)
        tube_side = not flat_y and all(_close(a, b) for a, b in zip(
            (x0, x1, y0, y1, z0, z1), tube_in, strict=True))  # its centre is on the axis
        if config.symmetry and _close(z0, z1) and _close(c.z, zc):
            name = "symmetry"
        elif tube_side:
            name = "inlet_wall"
        elif len(on) > 1 or inner:
            name = "air_internal"
        elif on:
            name = _air_wall_name(g, on[0], flat_y and _close(c.y, g.y_top),
                                  c.y if flat_y else None)
        elif flat_y and _close(c.y, BASE_LAYER):
            name = "paper"
        elif flat_x and _close(c.x, 0.0):
            name = "clamp" if config.clamp_base or c.y > g.y0 else "outer"
        elif flat_y and _close(c.y, g.y_top) and x1 <= CHAMBER_W + tol:
            name = "clamp" if config.clamp_top else "outer"
        else:
            name = "outer"
            if flat_x and c.y > g.y0 + g.roof + CHANNEL + tol:
                for i in range(g.n - 1):
                    right = g.chamber_x(i)[1]
                    if _close(c.x, right):
                        name = f"gap{i + 1}a"
                    elif _close(c.x, right + CHAMBER_GAP):
                        name = f"gap{i + 1}b"
        f.name = name


def make_mesh(config: Config):
    """The mesh of a run (air meshed only for ``model=fsi``), curved to ``order``."""
    from netgen.occ import OCCGeometry
    from ngsolve import Mesh

    fsi = config.model == "fsi"
    if config.dim == 2:
        shape = geometry_2d(config, fsi)
    else:
        shape = geometry_3d(config, fsi)
    h = max(config.h_solid, config.h_fluid if fsi else 0.0)
    mesh = Mesh(OCCGeometry(shape, dim=config.dim).GenerateMesh(maxh=h, grading=0.3))
    mesh.Curve(config.order)
    return mesh


# --------------------------------------------------------------------- build
CAVITY_WALLS = "chamber[0-9]+|channel.*|inlet_wall"
AIR_WALLS = CAVITY_WALLS


def silicone(config: Config):
    from workbench.materials import Yeoh

    return Yeoh(C1, C2, C3, kappa=config.bulk_modulus, rho=RHO_SILICONE)


def paper():
    from workbench.materials import Membrane

    return Membrane(E_PAPER, NU_PAPER, T_PAPER, RHO_PAPER)


def gap_pairs(config: Config) -> dict[str, tuple[str, str]]:
    """Facing outer walls of neighbouring chambers: ``gap<i>`` -> (chamber i's, i+1's)."""
    if config.variant == "chamber2d":
        return {}
    return {f"gap{i}": (f"gap{i}a", f"gap{i}b") for i in range(1, config.n_chambers)}


def bridge_stiffness(config: Config):
    """Stiffness per area (Pa/m) of the silicone bridging the channel out of the section.

    In 3D the side walls continue beside the channel over (depth - 2 mm) of
    the depth, and between the chambers the channel's own side walls
    (``channel_roof`` thick on each side) span it; a plane section through
    the channel cuts both away.  They enter section2d as springs across the
    channel, their plane-strain modulus 8 C1 times the fraction of the depth
    they fill over the channel height.
    """
    from ngsolve import IfPos, x

    g = layout(config)
    e_ps = 8 * C1
    wall = (g.depth - CHANNEL) / g.depth
    bridge = wall if g.full_link else 2 * g.roof / g.depth
    f = bridge
    for i in range(g.n - 1):
        x1 = g.chamber_x(i)[1]
        for a, b in ((x1 - SIDE_WALL, x1), (x1 + CHAMBER_GAP, x1 + CHAMBER_GAP + SIDE_WALL)):
            f = f + (wall - bridge) * IfPos(x - a, 1.0, 0.0) * IfPos(b - x, 1.0, 0.0)
    return e_ps * f / CHANNEL


def gap_limit(config: Config) -> float:
    """The smallest gap (m) a run accepts before it stops with ContactRequired."""
    if config.contact == "penalty":
        return min(config.min_gap, -0.2 * config.h_solid)
    return config.min_gap


def build(config: Config, steady: bool = False):
    """The mesh and the :class:`~workbench.problem.MonolithicProblem` of a run.

    ``steady`` builds the static problem of the gravity step on the same mesh.
    """
    mesh = make_mesh(config)
    return mesh, build_problem(config, mesh, steady)


#: The static gravity step of an FSI run treats the air as a solid this much softer than
#: the silicone: it only carries the air's mesh along with the silicone.
ERSATZ_AIR = 1e-6


def build_problem(config: Config, mesh, steady: bool = False, air_as_solid: bool = False):
    """The problem on ``mesh``; ``air_as_solid`` (FSI meshes) the static gravity step's.

    The air at rest under gravity carries no load (v = 0, p_dyn = 0: the
    air's own weight, 1e-3 of the silicone's, is left out), so the gravity
    step of an FSI run is the silicone's static problem, with the air region
    as a solid :data:`ERSATZ_AIR` times softer than the silicone that moves
    the air mesh along (the coupled steady problem converges far worse under
    the large sag of the free actuator).  The ersatz solid is neo-Hookean: its
    ln J term keeps the air cells from folding where the sagging chambers
    squeeze them; a St. Venant-Kirchhoff one, whose energy softens under
    compression, stalled the eleven-chamber section's gravity step at a fifth
    of its weight (residual floor 3.5e-5 at every load increment down to
    1/1024), where the silicone alone (the FEM baseline) goes on.
    :meth:`~workbench.problem.MonolithicProblem.relax_extension` then replaces
    its air mesh by the run's own mesh extension; left to the first time step,
    that change moved the eleven-chamber section's air mesh by 6 mm in one
    step, a mesh velocity of 19 m/s at a sixteenth of the step.
    """
    from workbench.fluid import FluidModel
    from workbench.materials import NeoHooke
    from workbench.newton import NewtonSettings
    from workbench.problem import BoundaryConditions, MonolithicProblem
    from workbench.solid import PenaltyContact, SolidModel, Tie

    dim = config.dim
    g = (0.0, -GRAVITY) if dim == 2 else (0.0, -GRAVITY, 0.0)
    body = g if config.gravity else None
    # FEM: the inlet pressure on the walls.  FSI: the same follower load carries the uniform
    # part of the air pressure, p = P_inlet(t) + p_dyn (docs/model-notes.md)
    pressure = {} if air_as_solid else {CAVITY_WALLS: lambda t: inlet_pressure(config, t)}
    contact = ()
    if config.contact == "penalty":
        k = config.contact_penalty * 2 * C1 / config.h_solid
        contact = tuple(PenaltyContact(a, b, stiffness=k, search_distance=1.5 * CHAMBER_GAP)
                        for a, b in gap_pairs(config).values())
    ties = ()
    if config.variant == "section2d" and config.channel_bridges:
        ties = (Tie("channel_roof", "channel_floor", bridge_stiffness(config),
                    search_distance=1.5 * CHANNEL),)
    materials = {"silicone": silicone(config)}
    if air_as_solid:
        materials["air"] = NeoHooke.from_young(ERSATZ_AIR * 6 * C1, 0.3)
    solid = SolidModel(materials, body_force=body, pressure=pressure,
                       membranes={"paper": paper()}, contact=contact, ties=ties)
    fluid = None
    if config.model == "fsi" and not air_as_solid:
        fluid = FluidModel(rho=RHO_AIR, nu=MU_AIR / RHO_AIR, region="air",
                           smagorinsky=config.smagorinsky,
                           eddy_viscosity=config.eddy_viscosity,
                           convection_velocity=config.convection_velocity)
    fixed = config.clamp_boundaries
    bcs = BoundaryConditions(velocity_dirichlet=fixed, displacement_dirichlet=fixed,
                             backflow="inlet" if fluid is not None else "",
                             symmetry={"symmetry": 2} if dim == 3 and config.symmetry else None)
    newton = NewtonSettings.from_config(config)
    # Newton iterations expected (compiled integrands pay from about 5e6 unknown-iterations):
    # the eleven-chamber section's gravity step took 457, a time step about 20 (section2d)
    solves = GRAVITY_SOLVES if steady else 20 * round(config.t_end / config.time_step)
    return MonolithicProblem(mesh, order=config.order, fluid=fluid, solid=solid, bcs=bcs,
                             steady=steady, newton=newton, extension=config.extension,
                             expected_solves=solves, solid_form=config.solid_form)


def tip_point(config: Config) -> tuple[float, ...]:
    """The reference point whose displacement is the 'tip' (docs/model-notes.md)."""
    g = layout(config)
    if config.variant == "chamber2d":
        return (g.inlet_x - 0.5 * INLET_D, g.y_top)
    if config.dim == 2:
        return (g.length, 0.0)
    return (g.length, 0.0, 0.5 * g.depth)


def tip_top_point(config: Config) -> tuple[float, ...] | None:
    """The other reading of the 'right-most tip': the top corner of the last chamber's
    free end (mid-depth in 3D); None for chamber2d."""
    g = layout(config)
    if config.variant == "chamber2d":
        return None
    if config.dim == 2:
        return (g.length, g.y_top)
    return (g.length, g.y_top, 0.5 * g.depth)


# ---------------------------------------------------------------------- run
HEADLINE = ("tip_dx", "tip_dy", "dP_ave_max", "dP_first_max", "dP_last_max")


def headline(config: Config) -> tuple[str, ...]:
    return HEADLINE


class _Probes:
    """Means of the air pressure on wall sets, inflow and air speed, in the current state."""

    def __init__(self, config: Config, problem):
        from ngsolve import CF, InnerProduct, Integrate, sqrt, x, y, z

        from workbench.kinematics import MeshMap, area_vector, outward_normal

        self.problem, self.mesh = problem, problem.mesh
        self.fsi = config.model == "fsi"
        dim = config.dim
        d, v, p = (problem.component(k) for k in ("d", "v", "p"))
        walls = self.mesh.Boundaries(CAVITY_WALLS)
        # out of the cavity = into the silicone
        N = outward_normal(self.mesh, CAVITY_WALLS, "silicone")  # into the cavity
        self._outward = -InnerProduct(d, N)
        self._wall_area = Integrate(1.0, self.mesh, definedon=walls)
        self._integrate = Integrate
        # each chamber's volume (area in 2D) now: -1/dim of the flux of x through its walls
        # (n da = cof(F) N dA out of the cavity), x from a point on the symmetry plane at
        # the chamber's centre, so that neither the plane nor the channel's openings in
        # its side walls add a term of the actuator's motion
        g = layout(config)
        self._chambers = {}
        for i in range(1, config.n_chambers + 1):
            x0, x1, y0, y1 = g.cavity(i - 1)
            centre = [0.5 * (x0 + x1), 0.5 * (y0 + y1)] + ([0.5 * g.depth] if dim == 3 else [])
            X = CF(tuple(c - c0 for c, c0 in zip((x, y, z)[:dim], centre, strict=True)))
            flux = -InnerProduct(X + d, area_vector(d, dim, N)) / dim
            self._chambers[i] = (self.mesh.Boundaries(f"chamber{i}"), flux)
        if not self.fsi:
            return
        da = sqrt(InnerProduct(area_vector(d, dim), area_vector(d, dim)))  # current dA / dA0
        last = f"chamber{config.n_chambers}"
        self._walls = {"ave": AIR_WALLS, "first": "chamber1", "last": last}
        self._p, self._da = p, da
        self._inflow = -InnerProduct(v, area_vector(d, dim))
        self._inlet_area = Integrate(1.0, self.mesh, definedon=self.mesh.Boundaries("inlet"))
        J = MeshMap(d, dim).J
        self._speed = sqrt(InnerProduct(v, v)) * J
        self._J = J

    def __call__(self, P: float) -> dict[str, float]:
        integ, mesh = self._integrate, self.mesh
        out = {"wall_outward": integ(self._outward, mesh,
                                     definedon=mesh.Boundaries(CAVITY_WALLS)) / self._wall_area}
        for i, (walls, flux) in self._chambers.items():  # how far each chamber has inflated
            out[f"volume_{i:02d}"] = integ(flux, mesh, definedon=walls)
        if not self.fsi:
            out.update(dP_ave=0.0, dP_first=0.0, dP_last=0.0, inlet_velocity=0.0,
                       air_velocity=0.0)
            return out
        for key, regex in self._walls.items():
            region = mesh.Boundaries(regex)
            area = integ(self._da, mesh, definedon=region)
            # the air pressure is P + p_dyn: P - mean pressure = -mean p_dyn
            out[f"dP_{key}"] = -integ(self._p * self._da, mesh, definedon=region) / area
        inlet = mesh.Boundaries("inlet")
        out["inlet_velocity"] = integ(self._inflow, mesh, definedon=inlet) / self._inlet_area
        air = mesh.Materials("air")
        out["air_velocity"] = integ(self._speed, mesh, definedon=air) / integ(self._J, mesh,
                                                                        definedon=air)
        return out


def _copy_state(src, dst) -> None:
    """Copy the fields the two problems share (same mesh, same spaces)."""
    for name in dst.fields:
        a, b = src.component(name), dst.component(name)
        if a is None:
            continue
        if len(a.vec) == len(b.vec):
            b.vec.data = a.vec
        else:  # element fields of the Hu-Washizu form on fewer regions (no ersatz air)
            b.Set(a)


def run(config: Config, progress=None, out_dir=None, context=None):
    """Gravity step, then the pressurisation (in the :class:`~workbench.runner.RunContext`
    ``context``); returns a :class:`workbench.result.Result`."""
    from workbench.contact import GapMonitor
    from workbench.runner import SceneRun
    from workbench.timestepping import solve_steady

    mesh, problem = build(config)
    job = SceneRun("pneunet", config, problem, out_dir=out_dir, progress=progress,
                   context=context)
    rec = job.rec
    tip = rec.point(tip_point(config))
    top = tip_top_point(config)
    tip_top = rec.point(top) if top is not None else None
    probes = _Probes(config, problem)
    pairs = gap_pairs(config)
    gaps = GapMonitor(mesh, pairs, "silicone", min_gap=gap_limit(config)) if pairs else None

    def initial(log):
        static = build_problem(config, mesh, steady=True, air_as_solid=True)
        solve_steady(static, log, max_splits=GRAVITY_SPLITS, grow=True,
                     first_increment=GRAVITY_FIRST_INCREMENT,
                     increment_rtol=GRAVITY_INCREMENT_RTOL)
        _copy_state(static, problem)
        problem.relax_extension()
        d = problem.component("d")
        u = tip(d)
        rec.extra["tip_dx_gravity"] = float(u[0])
        rec.extra["tip_dy_gravity"] = float(u[1])
        if tip_top is not None:
            u = tip_top(d)
            rec.extra["tip_top_dx_gravity"] = float(u[0])
            rec.extra["tip_top_dy_gravity"] = float(u[1])

    def record(step: int, t: float) -> None:
        d = problem.component("d")
        row = {"time": t, "inlet_pressure": inlet_pressure(config, t)}
        if gaps is not None:
            row["gap"] = gaps.check(d, t, step).gap
        u = tip(d)
        row.update(tip_dx=u[0], tip_dy=u[1])
        row.update(probes(row["inlet_pressure"]))
        rec.add(step, row)

    def quantities(series):
        t = series["time"]
        k = int(np.argmin(np.abs(t - config.ramp_time)))
        out = {"tip_dx": float(series["tip_dx"][k]), "tip_dy": float(series["tip_dy"][k]),
               "tip_dy_gravity": rec.extra.get("tip_dy_gravity"),
               "tip_dx_gravity": rec.extra.get("tip_dx_gravity")}
        if tip_top is not None:
            out.update(tip_top_dx_gravity=rec.extra.get("tip_top_dx_gravity"),
                       tip_top_dy_gravity=rec.extra.get("tip_top_dy_gravity"))
        out["peak_pressure"] = float(series["inlet_pressure"][k])
        for key in ("dP_ave", "dP_first", "dP_last"):
            out[f"{key}_max"] = float(np.max(series[key]))
        out["wall_outward"] = float(series["wall_outward"][k])
        out["inlet_velocity_max"] = float(np.max(series["inlet_velocity"]))
        out["air_velocity_max"] = float(np.max(series["air_velocity"]))
        if "gap" in series:
            out["gap_min"] = float(np.min(series["gap"]))
        return out

    def check(step: int, t: float) -> None:  # walls that touch inside a halved step
        gaps.check(problem.component("d"), t, step)

    job.record, job.quantities, job.initial = record, quantities, initial
    job.check = check if gaps is not None else None
    return job.run()


#: Element sizes (m) of the accuracy ladder, each half the one before; k = 3 adds a finer
#: one, the reference.
LADDER_H = (1 * MM, 0.5 * MM, 0.25 * MM)
LADDER_H_REFERENCE = 0.125 * MM


def accuracy_ladder(base: dict):
    """The accuracy study's ladder: chamber2d, order 2 on 1, 0.5, 0.25 mm elements, order 3
    on those and 0.125 mm.

    The FEM baseline by default (``--set model=fsi`` for the coupled model; the air
    is meshed as finely as the silicone), the default 1 s ramp to 50 kPa; errors against
    the finest rung (k = 3 on 0.125 mm: there is no published value), the observed order
    along the k = 2 sequence.
    """
    from workbench.ladder import LadderSpec

    fixed = {"variant": "chamber2d", "model": "fem", **dict(base)}
    sizes = {2: LADDER_H, 3: (*LADDER_H, LADDER_H_REFERENCE)}
    rungs = tuple((f"k{k} h{h / MM:g}", {"order": k, "h": h, "h_air": h})
                  for k in (2, 3) for h in sizes[k])
    return LadderSpec(base=fixed, rungs=rungs, quantities=("tip_dy", "tip_dx", "wall_outward"),
                      sequence=tuple(f"k2 h{h / MM:g}" for h in LADDER_H))


SCENE = Scene(name="pneunet",
              summary="PneuNets soft pneumatic bending actuator with the air inside "
                      "(Maruthavanan et al. 2021)",
              config=Config, run=run, headline=headline,
              coarse={"variant": "chamber2d", "model": "fsi", "ramp_time": 0.1, "steps": 4,
                      "order": 2, "h": 0.001, "h_air": 0.002},
              ladder=accuracy_ladder)
