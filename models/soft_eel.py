"""Scene ``soft_eel``: the six-segment pneumatic soft eel of Sayahkarajy & Witte (2024), 2D.

The robot in the horizontal plane of a shallow water channel, in the robot's
frame: the water enters at the inlet in front of the head with the swimming
speed and leaves through the developed-flow outlet behind the tail.  Axes (SI
units): x along the channel (inlet at x = 0, tail downstream), y lateral.

Robot: one soft solid (plane strain), a backbone A1 ... A7 of six segments
and an inactive tail, connector bars at every Ai, held by the head connector's
clamped front face or, as the paper holds it, by its mean displacement and
rotation (``support``).  Muscles: on each side of each segment a McKibben muscle
(:class:`workbench.solid.PairForce` of ``muscle_force`` / ``body_height``),
switched by a square wave travelling head to tail, sides in antiphase.  The
elastic modulus (``youngs_modulus`` unset) is calibrated to the contraction
``contraction`` as the paper did (:func:`calibrate_modulus`, ``calibration``).
Fluid: water with the shallow-channel drag (``shallow_channel``), the
developed channel profile at the inlet, do-nothing outlet, no-slip walls.
Modes (``mode``): ``imposed`` swimming speed ``swim_speed``, or
``self_propelled`` (the speed that makes the mean axial force vanish, updated
every cycle, :class:`SpeedControl`).  Remeshing below ``remesh_below``
(:mod:`workbench.remesh`).

Quantities: ``swim_speed``, ``mean_axial_force`` (N) and
``mean_axial_force_per_depth`` (N/m), ``tail_amplitude`` (m),
``wavelength_ratio``, ``wavelength_ratio_with_tail``, ``wavelength_ratio_fluid``,
``wavelength_ratio_fluid_with_tail`` (:func:`wave_quantities`),
``youngs_modulus`` (Pa), ``swim_speed_change``, ``swim_speed_spread`` (m/s).
Series: ``time``, ``y_A1`` ... ``y_A7``, ``y_tail``, ``x_tail``, ``axial_force``,
``lateral_force``, ``swim_speed``, ``det_F_min``, ``act_L1`` ... ``act_R6``,
``vlat_00`` ... (:func:`midline_points`), ``vfld_0000`` ... (:func:`field_points`);
:func:`markers_at` resamples the markers.  The definitions in full, the
assumptions, the reasoning and the measurements: docs/model-notes.md and
docs/scenes/soft_eel.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from workbench import params as wp
from workbench.errors import InputError
from workbench.params import make_config, param
from workbench.scene import Scene

SEGMENTS = 6
RHO_WATER, MU_WATER = 1000.0, 1.0e-3
MODES = ("imposed", "self_propelled")
CALIBRATIONS = ("muscle_length", "stroke")
SUPPORTS = ("clamp", "rigid_motion")


@dataclass(frozen=True)
class Config:
    """Parameters of a soft-eel run (SI units)."""

    mode: str = param("imposed", "", "imposed swimming speed, or self-propelled (the speed "
                      "that makes the mean axial force vanish)", choices=MODES)
    swim_speed: float = param(0.028, "m/s", "swimming speed (imposed), start value of the "
                              "self-propelled iteration; positive = head first",
                              min=-0.5, max=0.5)
    frequency: float = param(0.9, "Hz", "activation frequency f = 1/T", min=0.05, max=10.0)
    segment_lag: float = param(1.0 / 6.0, "", "delay of segment i+1's activation behind segment "
                               "i's, in periods (docs/parameters.md)", min=0.0, max=1.0)
    rise_fraction: float = param(0.05, "", "fraction of the period a muscle switch is smoothed "
                                 "over; 0: square wave (docs/parameters.md)", min=0.0, max=0.25)
    cycles: float = param(11.0, "", "activation cycles simulated", min=0.1, max=100.0)
    discard_cycles: float = param(5.0, "", "first cycles left out of the modal decomposition "
                                  "(clipped to cycles - 1)", min=0.0, max=99.0)
    average_cycles: int = param(1, "", "last full cycles the mean axial force and tail amplitude "
                                "are taken over (docs/parameters.md)", min=1,
                                max=50)
    steps_per_cycle: int = param(240, "", "time steps per activation cycle "
                                 "(docs/parameters.md)", min=8, max=5000)
    max_halvings: int = wp.max_halvings_param(4)
    time_tolerance: float = wp.time_tolerance_param()
    ramp_cycles: float = param(0.5, "", "cycles over which inflow and muscle forces ramp in, "
                               "(1 - cos) / 2; 0: at once",
                               min=0.0, max=20.0)
    speed_step: float = param(0.02, "m/s", "self-propelled: the first speed change and the "
                              "largest change per cycle", min=1e-4, max=0.5)
    water_depth: float = param(0.06, "m", "water depth d of the shallow-channel term",
                               min=1e-3, max=10.0)
    shallow_channel: bool = param(True, "", "add the shallow-channel drag -12 mu u / d^2")
    fluid: bool = param(True, "", "false: the robot in vacuum (no fluid is assembled)")
    muscle_force: float = param(40.0, "N", "pull of an active muscle", min=0.0, max=1e4)
    body_height: float = param(0.06, "m", "height of the robot the 2D model stands for "
                               "(docs/parameters.md)", min=1e-3, max=1.0)
    contraction: float = param(0.1, "", "muscle contraction lambda the modulus is calibrated "
                               "to", min=1e-3, max=0.5)
    calibration: str = param("muscle_length", "", "what the contraction lambda fixes: the muscle's "
                             "length, or a stroke (docs/parameters.md)",
                             choices=CALIBRATIONS)
    support: str = param("clamp", "", "how the robot is held: clamp (the head's front face "
                         "fixed) or rigid_motion (the paper's, Sec. 2.4)", choices=SUPPORTS)
    nominal_contraction: float = param(0.2, "", "lambda_n of the actuator nominal length "
                                       "(1 + lambda_n / 2) |AiAi+1|", min=0.0, max=1.0)
    youngs_modulus: float | None = param(None, "Pa", "Young's modulus of the backbone and tail; "
                                         "none (or 0): calibrated to the contraction",
                                         min=0.0, max=1e10, resolve="modulus")
    poisson_ratio: float = param(0.45, "", "Poisson's ratio (plane strain)", min=0.0,
                                 max=0.499)
    connector_stiffness: float = param(10.0, "", "connector modulus over the backbone's "
                                       "(assumption: stands in for the rigid connectors)",
                                       min=1.0, max=1e4)
    segment_length: float = param(0.06, "m", "|AiAi+1| (assumption)", min=0.01, max=0.5)
    tail_length: float = param(0.10, "m", "tail behind A7 (assumption)", min=0.0, max=0.5)
    connector_half_width: float = param(0.015, "m", "lateral reach of the connectors, Ai to "
                                        "Li (assumption)", min=0.003, max=0.05)
    connector_width: float = param(0.006, "m", "connector bar length along the body "
                                   "(assumption)", min=0.001, max=0.03)
    attachment_length: float = param(0.003, "m", "outer part of each connector bar the "
                                     "muscle force is spread over", min=5e-4, max=0.02)
    backbone_thickness: float = param(0.01, "m", "backbone thickness (the FE model's 10 mm)",
                                      min=1e-3, max=0.03)
    tank_length: float = param(1.0, "m", "channel length", min=0.2, max=10.0)
    tank_width: float = param(0.2, "m", "channel width W", min=0.05, max=2.0)
    head_distance: float = param(0.25, "m", "inlet to head (assumption)", min=0.02, max=5.0)
    order: int = wp.order_param()
    level: int = param(0, "", "mesh refinement level: each level halves the element sizes",
                       min=0, max=3)
    body_h: float = param(0.003, "m", "element size in the robot at level 0", min=2e-4,
                          max=0.05)
    far_h: float = param(0.025, "m", "largest element size in the channel at level 0",
                         min=1e-3, max=0.2)
    sample_rate: float = param(200.0, "Hz", "marker sampling rate of the decomposition "
                               "(the motion capture's)", min=1.0, max=1e5)
    field_spacing: float = param(0.01, "m", "grid of the fluid's lateral velocity snapshots "
                                 "(the paper's decomposition); 0: none", min=0.0, max=0.1)
    time_scheme: str = wp.time_scheme_param()
    theta_shift: float = wp.theta_shift_param()
    newton_rtol: float = wp.newton_rtol_param("Newton tolerance of first steps: residual reduction")
    newton_step_rtol: float = wp.newton_step_rtol_param(1e-4, "Newton tolerance of later steps "
                                                        "(from the extrapolated start)")
    newton_max_iterations: int = wp.newton_max_iterations_param()
    newton_state_rtol: float = wp.newton_state_rtol_param()
    newton_secant_pairs: int = wp.secant_pairs_param()
    newton_krylov: int = wp.krylov_param()
    newton_step_reference: str = wp.newton_step_reference_param(
        "last_level", "what newton_step_rtol is relative to: last level or start "
        "(docs/parameters.md)")
    extension: str = wp.extension_param()
    smagorinsky: float = wp.smagorinsky_param()
    remesh_below: float = param(0.8, "", "remesh when the mesh map's det F in the water falls "
                                "below this; 0: never (docs/parameters.md)", min=0.0, max=1.0)
    vtk: bool = wp.vtk_param()
    vtk_every: int = wp.vtk_every_param()

    steady = False

    @property
    def period(self) -> float:
        return 1.0 / self.frequency

    @property
    def time_step(self) -> float:
        return self.period / self.steps_per_cycle

    @property
    def t_end(self) -> float:
        return self.cycles * self.period

    @property
    def time_events(self) -> tuple[float, ...]:
        """The drive's events a controlled step meets exactly: the ramp's end, the
        muscles' switches (every sixth of a period, :func:`activation`) and the ends of
        their rises and falls (``rise_fraction`` of a period after and before them)."""
        T, r = self.period, self.rise_fraction
        out = [self.ramp_cycles * T]
        for m in range(int(math.floor(6 * self.cycles)) + 2):
            out += [m * T / 6, m * T / 6 + r * T, m * T / 6 - r * T]
        return tuple(sorted({e for e in out if 0.0 < e < self.t_end}))

    @property
    def nominal_length(self) -> float:
        """The muscle actuator's nominal length L_n = (1 + lambda_n / 2) |AiAi+1| (m)."""
        return (1 + 0.5 * self.nominal_contraction) * self.segment_length

    @property
    def discarded_cycles(self) -> float:
        """``discard_cycles`` clipped to ``cycles - 1``: at least the last cycle is kept."""
        return min(self.discard_cycles, max(self.cycles - 1.0, 0.0))

    @property
    def body_length(self) -> float:
        """|A1 A7| (m)."""
        return SEGMENTS * self.segment_length

    @property
    def modulus(self) -> float:
        """The backbone's Young's modulus of a run (Pa): given, or calibrated."""
        return modulus(self)

    def check(self) -> None:
        """Cross-parameter checks."""
        rest = 1.0 - self.segment_length / self.nominal_length
        if self.calibration == "muscle_length" and not self.youngs_modulus \
                and self.contraction <= rest:
            raise InputError("contraction", self.contraction,
                             f"above the muscle's contraction at rest, {rest:.6g} = 1 - "
                             "|AiAi+1| / L_n (calibration=muscle_length: the active muscle "
                             "must be shorter than the segment)")
        if self.mode == "self_propelled" and not self.fluid:
            raise InputError("mode", self.mode, "imposed when fluid is false")
        if not (self.cycles * self.steps_per_cycle) == int(self.cycles * self.steps_per_cycle):
            raise InputError("cycles", self.cycles, "a whole number of time steps "
                             "(cycles * steps_per_cycle an integer)")
        if self.attachment_length >= self.connector_half_width - self.backbone_thickness / 2:
            raise InputError("attachment_length", self.attachment_length,
                             "shorter than the connector's reach beyond the backbone, "
                             f"{self.connector_half_width - self.backbone_thickness / 2}")
        if self.connector_width >= self.segment_length / 2:
            raise InputError("connector_width", self.connector_width,
                             f"below half the segment length, {self.segment_length / 2}")
        if self.fluid:
            if 2 * self.connector_half_width > 0.6 * self.tank_width:
                raise InputError("tank_width", self.tank_width,
                                 "wider than the robot with room to bend, "
                                 f"{2 * self.connector_half_width / 0.6:.4g}")
            tail_end = self.head_distance + self.body_length + self.tail_length
            if tail_end > self.tank_length - 0.05:
                raise InputError("tank_length", self.tank_length,
                                 f"longer than the robot's tail end + 0.05 m, {tail_end + 0.05}")


# ----------------------------------------------------------------- geometry
def connector_x(c: Config) -> np.ndarray:
    """x of A1 ... A7."""
    x_head = c.head_distance if c.fluid else 0.0
    return x_head + c.segment_length * np.arange(SEGMENTS + 1)


def marker_points(c: Config) -> dict[str, tuple[float, float]]:
    """Reference positions of the markers A1 ... A7 and the tail tip (midline, y = 0)."""
    xs = connector_x(c)
    out = {f"A{i + 1}": (float(xi), 0.0) for i, xi in enumerate(xs)}
    out["tail"] = (float(xs[-1] + c.tail_length) - 1e-4, 0.0)  # 0.1 mm inside the round end
    return out


def marker_arclength(c: Config) -> np.ndarray:
    """The markers' reference distances from A1 along the midline (``MARKERS`` order, m)."""
    x = np.array([marker_points(c)[m][0] for m in MARKERS])
    return x - x[0]


def midline_points(c: Config, spacing: float = 0.01) -> np.ndarray:
    """Sample points of the lateral velocity field along the midline, head to tail tip."""
    x0 = connector_x(c)[0]
    x1 = x0 + c.body_length + c.tail_length
    n = max(2, int(round((x1 - x0) / spacing)) + 1)
    return np.linspace(x0, x1 - 1e-4, n)  # the last 0.1 mm inside the round end


def attachment(side: str, i: int) -> str:
    """Material name of the attachment region of connector Ai (i = 1..7), side 'L' or 'R'."""
    return f"attach_{side}{i}"


def make_mesh(c: Config):
    """Regions ``fluid`` (unless in vacuum), ``backbone`` (with the tail), ``connector``,
    ``attach_L1`` ... ``attach_R7``; boundaries ``inlet``, ``outlet``, ``wall``,
    ``interface`` (robot in the water) and ``clamp`` (the head connector's front face)."""
    from netgen.meshing import MeshingParameters
    from netgen.occ import Circle, Glue, MoveTo, OCCGeometry, X
    from ngsolve import Mesh

    s = 0.5**c.level
    xs = connector_x(c)
    wc, hc, a, tb = c.connector_width, c.connector_half_width, c.attachment_length, \
        c.backbone_thickness
    x_front = xs[0] - wc / 2  # the head connector's front, flat: the clamp

    def rect(x0, y0, lx, ly):
        return MoveTo(x0, y0).Rectangle(lx, ly).Face()

    r = wc / 2  # the bars and the tail end in half circles: no sharp corner moves in the fluid

    def stadium(xc):
        bar = rect(xc - r, -hc + r, wc, 2 * (hc - r))
        return bar + Circle((xc, hc - r), r).Face() + Circle((xc, -hc + r), r).Face()

    # the head connector stays a rectangle: its flat front is the clamp
    bars = [rect(xs[0] - r, -hc, wc, 2 * hc)] + [stadium(xi) for xi in xs[1:]]
    parts = []
    for i, (xi, bar) in enumerate(zip(xs, bars, strict=True), start=1):
        tips = []
        for side, y0 in (("L", hc - a), ("R", -hc - 1e-3)):
            tip = bar * rect(xi - wc, y0, 2 * wc, a + 1e-3)
            tip.faces.name = attachment(side, i)
            tips.append(tip)
        core = bar - tips[0] - tips[1]
        core.faces.name = "connector"
        parts += [core] + tips
    x_tip = xs[-1] + c.tail_length
    spine = rect(x_front, -tb / 2, x_tip - tb / 2 - x_front, tb) \
        + Circle((x_tip - tb / 2, 0.0), tb / 2).Face()
    for bar in bars:
        spine = spine - bar
    spine.faces.name = "backbone"
    parts.append(spine)
    robot = Glue(parts)
    robot.edges.name = "interface"
    for e in robot.edges:
        if abs(e.center.x - x_front) < 1e-9:
            e.name = "clamp"
    for f in robot.faces:
        f.maxh = c.body_h * s
    shape = robot
    if c.fluid:
        W = c.tank_width
        tank = MoveTo(0.0, -W / 2).Rectangle(c.tank_length, W).Face()
        tank.edges.name = "wall"
        tank.edges.Min(X).name = "inlet"
        tank.edges.Max(X).name = "outlet"
        water = tank - robot
        water.faces.name = "fluid"
        shape = Glue([water, robot])
    mp = MeshingParameters(maxh=c.far_h * s, grading=0.3)
    mesh = Mesh(OCCGeometry(shape, dim=2).GenerateMesh(mp))
    mesh.Curve(c.order)
    return mesh


# ------------------------------------------------------------------ actuation
def activation(segment: int, side: str, t, frequency: float, rise_fraction: float = 0.0,
               lag: float = 1.0 / SEGMENTS):
    """Activation in [0, 1] of a muscle at time(s) ``t``: segment 1..6 (head first), side L/R.

    With s = sin(2 pi (f t - (i - 1) lag)) (``lag`` in periods, the scene's
    ``segment_lag``, 1/6 by default) the left muscle is on while s > 0,
    the right one while s < 0 (the square wave).  ``rise_fraction`` r > 0
    smooths each switch: the muscle rises over the first r of its half
    period and falls over the last r, as (1 - cos(pi x)) / 2 of
    x = min(1, |s| / sin(2 pi r)).  Sharp switches (r = 0) are off exactly at
    a switching instant, so a time level on it is unambiguous.
    """
    s = np.sin(2 * np.pi * (frequency * np.asarray(t, dtype=float) - (segment - 1) * lag))
    s = s if side == "L" else -s
    if rise_fraction <= 0:
        return np.where(s > _SWITCH_TOL, 1.0, 0.0)
    x = np.clip(s / math.sin(2 * math.pi * rise_fraction), 0.0, 1.0)
    return 0.5 * (1 - np.cos(np.pi * x))


_SWITCH_TOL = 1e-9


def _activation_cf(segment: int, side: str, frequency: float, rise_fraction: float = 0.0,
                   lag: float = 1.0 / SEGMENTS):
    from ngsolve import IfPos, cos, sin

    sign = 1.0 if side == "L" else -1.0

    def cf(t):
        s = sign * sin(2 * math.pi * (frequency * t - (segment - 1) * lag))
        if rise_fraction <= 0:
            return IfPos(s - _SWITCH_TOL, 1.0, 0.0)
        q = s / math.sin(2 * math.pi * rise_fraction)
        x = IfPos(q - 1.0, 1.0, IfPos(q, q, 0.0))
        return 0.5 * (1 - cos(math.pi * x))

    return cf


def muscles(c: Config, force_per_depth: float):
    """The twelve muscles as :class:`~workbench.solid.PairForce` (segment i, side L/R)."""
    from ngsolve import IfPos, cos

    from workbench.solid import PairForce

    ramp_t = c.ramp_cycles * c.period

    def ramp(t):
        if ramp_t <= 0:
            return 1.0
        return IfPos(ramp_t - t, 0.5 * (1 - cos(math.pi * t / ramp_t)), 1.0)

    out = []
    for i in range(1, SEGMENTS + 1):
        for side in ("L", "R"):
            act = _activation_cf(i, side, c.frequency, c.rise_fraction, c.segment_lag)
            out.append(PairForce(attachment(side, i), attachment(side, i + 1),
                                 lambda t, act=act: force_per_depth * ramp(t) * act(t)))
    return out


def _segment_drive(c: Config, t) -> np.ndarray:
    """Each segment's left minus right activation at the times ``t`` (segments x times)."""
    return np.array([activation(i, "L", t, c.frequency, c.rise_fraction, c.segment_lag)
                     - activation(i, "R", t, c.frequency, c.rise_fraction, c.segment_lag)
                     for i in range(1, SEGMENTS + 1)])


def drive_wavelength(c: Config, samples: int = 1200) -> float:
    """Wavelength (m) of the excitation itself: the phase at the drive frequency of each
    segment's activation, left minus right, over one period, fitted linearly along the
    segments' midpoints (:func:`workbench.modes.travelling_wavelength`, as the body's
    wave is measured); positive head to tail, infinite for no lag."""
    from workbench.modes import travelling_wavelength

    t = np.arange(samples) * c.period / samples
    return travelling_wavelength(c.segment_length * (np.arange(SEGMENTS) + 0.5),
                                 _segment_drive(c, t), t, c.frequency)


HOLDS = ("free", "clamped")


def kinematic_wavelength(c: Config, hold: str = "free", samples: int = 1200,
                         per_segment: int = 40) -> float:
    """Wavelength (m, A1-A7) of the midline a body would swing at if each segment's
    curvature followed its drive, left minus right activation, and nothing else bent it.

    The small-angle midline y(s, t) is the curvature integrated twice from A1, the
    tail behind A7 straight.  ``hold="clamped"``: A1's position and slope are held
    (the quasi-static response of a cantilever to the muscles' couples).
    ``hold="free"``: the rigid motion is removed as the paper's rigid motion
    suppression does (Sec. 2.4): the solid's mean lateral displacement and its first
    moment vanish, the backbone's area spread along it and each connector's lumped at
    its Ai; this is also how an inertia-held free body moves.  The markers A1-A7 are
    then fitted as the body's wave is (:func:`workbench.modes.travelling_wavelength`);
    the result does not depend on the curvature's amplitude.
    """
    from workbench.modes import travelling_wavelength

    if hold not in HOLDS:
        raise InputError("hold", hold, f"one of {', '.join(HOLDS)}")
    t = np.arange(samples) * c.period / samples
    L = c.segment_length
    kappa = _segment_drive(c, t)
    n_body = SEGMENTS * per_segment
    n_tail = max(1, int(round(per_segment * c.tail_length / L)))
    s = np.concatenate([np.linspace(0.0, SEGMENTS * L, n_body + 1),
                        SEGMENTS * L + np.linspace(0.0, c.tail_length, n_tail + 1)[1:]])
    mid = 0.5 * (s[1:] + s[:-1])
    k = np.where((mid < SEGMENTS * L)[:, None],
                 kappa[np.minimum((mid // L).astype(int), SEGMENTS - 1)], 0.0)
    ds = np.diff(s)[:, None]
    slope = np.vstack([np.zeros((1, samples)), np.cumsum(k * ds, axis=0)])
    y = np.vstack([np.zeros((1, samples)),
                   np.cumsum(0.5 * (slope[1:] + slope[:-1]) * ds, axis=0)])
    if hold == "free":
        w = c.backbone_thickness * np.gradient(s)
        for xi in L * np.arange(SEGMENTS + 1):
            w[np.argmin(abs(s - xi))] += 2 * c.connector_half_width * c.connector_width
        M = np.array([[w.sum(), w @ s], [w @ s, w @ s**2]])
        y0, theta0 = np.linalg.solve(M, np.array([w @ y, (w * s) @ y]))
        y = y - y0 - np.outer(s, theta0)
    pos = marker_arclength(c)[:-1]
    j = np.clip(np.searchsorted(s, pos), 1, len(s) - 1)
    a = ((pos - s[j - 1]) / (s[j] - s[j - 1]))[:, None]
    Y = (1 - a) * y[j - 1] + a * y[j]
    return travelling_wavelength(pos, Y, t, c.frequency)


def _materials(c: Config, E: float, F_ref=None) -> dict:
    """Region to material; ``F_ref`` the stress-free state's deformation gradient onto a
    remeshed robot (:class:`~workbench.materials.Predeformed`)."""
    from workbench.materials import Predeformed, StVenantKirchhoff

    back = StVenantKirchhoff.from_young(E, c.poisson_ratio, RHO_WATER)
    bar = StVenantKirchhoff.from_young(E * c.connector_stiffness, c.poisson_ratio, RHO_WATER)
    out = {"backbone": back, "connector": bar}
    for i in range(1, SEGMENTS + 2):
        for side in ("L", "R"):
            out[attachment(side, i)] = bar
    if F_ref is not None:
        wrapped = {id(m): Predeformed(m, F_ref) for m in (back, bar)}  # one per material:
        out = {region: wrapped[id(mat)] for region, mat in out.items()}  # one integrand
    return out


def element_sizes(c: Config) -> dict[str, float]:
    """Element size by region: ``body_h`` in the robot, ``far_h`` in the water (at the level)."""
    s = 0.5**c.level
    sizes = {region: c.body_h * s for region in _materials(c, 1.0)}
    if c.fluid:
        sizes["fluid"] = c.far_h * s
    return sizes


_GEOMETRY = ("segment_length", "tail_length", "connector_half_width", "connector_width",
             "attachment_length", "backbone_thickness", "poisson_ratio", "connector_stiffness",
             "muscle_force", "body_height", "contraction", "nominal_contraction",
             "calibration", "order",
             "level", "body_h")


def calibrate_modulus(c: Config) -> float:
    """Young's modulus (Pa) at which one active muscle stops at the contraction lambda.

    A static, linear-elastic solve of the robot alone (head clamped) under
    the force pair of segment 1's left muscle, with E = 1 Pa, gives the
    shortening of the line between the two attachment centroids; linear
    elasticity scales it by 1/E, so E = shortening_1Pa / target, the target
    shortening of :func:`target_shortening` (``calibration``).  Every
    segment gives the same value: the force pair is self-equilibrated, so
    it strains only its own segment.
    """
    key = tuple(getattr(c, k) for k in _GEOMETRY)
    return _calibrate(key)


@functools.lru_cache(maxsize=32)
def _calibrate(key) -> float:
    import dataclasses

    from ngsolve import BilinearForm, GridFunction, LinearForm, Parameter, VectorH1, dx

    from workbench.linalg import direct_solver, factorize
    from workbench.problem import integration_rules, quadrature_order
    from workbench.solid import PairForceLoads, stress_power

    c = dataclasses.replace(Config(), **dict(zip(_GEOMETRY, key, strict=True)), fluid=False)
    mesh = make_mesh(c)
    V = VectorH1(mesh, order=c.order, dirichlet="clamp")
    u, w = V.TnT()
    k = BilinearForm(V)
    rules = integration_rules(2, quadrature_order(c.order))  # as the run integrates
    for region, mat in _materials(c, 1.0).items():
        k += stress_power(mat, u, w) * dx(definedon=mesh.Materials(region), intrules=rules)
    gf = GridFunction(V)
    k.AssembleLinearization(gf.vec)  # the tangent at d = 0: linear elasticity
    pair = muscles(dataclasses.replace(c, ramp_cycles=0.0),
                   c.muscle_force / c.body_height)[0]  # segment 1, left
    loads = PairForceLoads(mesh, [pair], 2)
    f = LinearForm(V)
    t = Parameter(0.25 / c.frequency)  # a quarter period: segment 1's left muscle is on
    for region, term in loads.loads(t, w).items():
        f += term * dx(definedon=mesh.Materials(region), intrules=rules)
    f.Assemble()
    gf.vec.data = factorize(k.mat, V.FreeDofs(), direct_solver()) * f.vec
    c0 = loads.centroids(None)
    c1 = loads.centroids(gf)
    idx = {n: i for i, n in enumerate(mesh.GetMaterials())}
    a, b = idx[pair.first], idx[pair.second]
    e = (c0[b] - c0[a]) / np.linalg.norm(c0[b] - c0[a])
    shortening = -float(np.dot((c1[b] - c0[b]) - (c1[a] - c0[a]), e))  # linear: along e
    return float(shortening / target_shortening(c, float(np.linalg.norm(c0[b] - c0[a]))))


def target_shortening(c: Config, rest: float) -> float:
    """The shortening (m) of a muscle's attachment line, rest length ``rest``, that
    the calibration asks of the active muscle.

    ``muscle_length``: down to (1 - lambda) L_n; ``stroke``: by lambda L_n.
    """
    if c.calibration == "stroke":
        return c.contraction * c.nominal_length
    return rest - (1 - c.contraction) * c.nominal_length


def modulus(c: Config) -> float:
    """The backbone's Young's modulus of a run: given, or calibrated."""
    return c.youngs_modulus or calibrate_modulus(c)


# -------------------------------------------------------------------- build
def inflow_profile(c: Config):
    """Developed profile of the gap-averaged channel, 1 on the centreline, 0 at the walls."""
    from ngsolve import cosh, y

    delta = c.water_depth / math.sqrt(12.0)
    half = c.tank_width / (2 * delta)
    ch = math.cosh(min(half, 700.0))
    return (1 - cosh(y / delta) / ch) / (1 - 1 / ch)


#: Newton iterations per time step the compilation decision counts on (measured 3-19 on
#: the coarse mesh in water, about 6 on average)
ITERATIONS_PER_STEP = 6


def build(c: Config, speed=None, mesh=None, F_ref=None, iterations: float | None = None):
    """Mesh and :class:`~workbench.problem.MonolithicProblem`; ``speed`` an NGSolve
    Parameter holding the inflow's centreline speed (set by the run; by default a
    constant ``swim_speed``).  ``mesh`` and ``F_ref``: a remeshed configuration and
    the robot's deformation gradient from its stress-free state onto it.
    ``iterations``: the Newton iterations the problem is expected to take (default:
    ``ITERATIONS_PER_STEP`` for every step of the run), from which it decides whether
    to compile its integrands."""
    from ngsolve import CoefficientFunction

    from workbench.fluid import FluidModel, shallow_channel_friction
    from workbench.newton import NewtonSettings
    from workbench.problem import BoundaryConditions, MonolithicProblem
    from workbench.solid import SolidModel

    E = modulus(c)
    if mesh is None:
        mesh = make_mesh(c)
    solid = SolidModel(_materials(c, E, F_ref), pair_forces=tuple(muscles(c, c.muscle_force
                                                                    / c.body_height)))
    clamped = c.support == "clamp"  # else the paper's free body (rigid motion suppression)
    clamp = "clamp" if clamped else ""
    held = "|" + clamp if clamp else ""
    free_body = "" if clamped else "|".join(solid.materials)
    fluid = None
    if c.fluid:
        alpha = shallow_channel_friction(MU_WATER, c.water_depth) if c.shallow_channel else 0.0
        fluid = FluidModel(rho=RHO_WATER, nu=MU_WATER / RHO_WATER, friction=alpha,
                           smagorinsky=c.smagorinsky)
        profile = inflow_profile(c)
        if speed is None:
            speed = c.swim_speed
        bcs = BoundaryConditions(
            velocity_dirichlet="inlet|wall" + held,
            displacement_dirichlet="inlet|wall|outlet" + held,
            velocity={"inlet": lambda t: CoefficientFunction((speed * profile, 0.0))},
            forces={"robot": "interface|clamp"}, rigid_motion=free_body)
    else:
        bcs = BoundaryConditions(velocity_dirichlet=clamp, displacement_dirichlet=clamp,
                                 rigid_motion=free_body)
    newton = NewtonSettings.from_config(c)
    if iterations is None:
        iterations = ITERATIONS_PER_STEP * round(c.t_end / c.time_step)
    problem = MonolithicProblem(mesh, order=c.order, fluid=fluid, solid=solid, bcs=bcs,
                                extension=c.extension, newton=newton,
                                expected_solves=iterations)
    return mesh, problem, E


# ---------------------------------------------------------- swimming speed
class SpeedControl:
    """The inflow speed over time: imposed with a ramp, or the self-propelled secant.

    ``at(t)`` is the speed at time t; ``end_cycle(t, mean_forward_force)`` is
    told, at the end t of a cycle, the cycle-mean axial force (+ forward) of
    that cycle and sets the next cycle's speed; ``follow`` tells it the
    cycles of a recorded force series.
    """

    def __init__(self, c: Config):
        self.c = c
        self.history: list[tuple[float, float]] = []  # (speed, mean forward force) per cycle
        self.start = self.target = c.swim_speed
        self.t_cycle = 0.0
        self.last_change = 0.0
        self.slope: float | None = None  # d(forward force)/d(speed) of the last secant, < 0

    def at(self, t: float) -> float:
        c = self.c
        T = c.period
        if c.mode == "imposed" or t < T:
            ramp_t = c.ramp_cycles * T
            r = 1.0 if ramp_t <= 0 or t >= ramp_t else 0.5 * (1 - math.cos(math.pi * t / ramp_t))
            return c.swim_speed * r
        s = min(1.0, (t - self.t_cycle) / (0.25 * T))  # blend into the new speed
        blend = 0.5 * (1 - math.cos(math.pi * s))
        return self.start + (self.target - self.start) * blend

    def follow(self, times, forces, step: int, n_cycle: int) -> None:
        """Tell :meth:`end_cycle` every cycle of ``n_cycle`` steps completed by ``step``
        that it has not been told, from the recorded series (``times[k]`` and the
        axial force ``forces[k]`` (+ downstream) after step k): one cycle now and
        then in a run, all of them after a resume from a checkpoint."""
        for k in range(len(self.history) + 1, step // n_cycle + 1):
            end = k * n_cycle
            f = np.asarray(forces[end - n_cycle:end + 1])
            self.end_cycle(times[end], -float(np.trapezoid(f) / n_cycle))  # forward = -x

    def end_cycle(self, t: float, mean_forward_force: float) -> None:
        c = self.c
        self.history.append((self.target, mean_forward_force))
        if c.mode != "self_propelled":  # imposed: the record only
            return
        U, F = self.history[-1]
        if len(self.history) > 1:
            U0, F0 = self.history[-2]
            if (F - F0) * (U - U0) < 0:  # the drag grows with the speed: the secant's slope
                self.slope = (F - F0) / (U - U0)
            # otherwise the two cycles' difference is the transient or the cycle-to-cycle
            # scatter (or the speed did not change), not the drag: the slope is kept
        if self.slope is None:
            new = U + math.copysign(c.speed_step, F)  # net thrust: faster
        else:
            new = U - F / self.slope
        new = U + max(-c.speed_step, min(c.speed_step, new - U))
        self.start, self.target, self.t_cycle = U, new, t
        self.last_change = new - U

    def spread(self, discard: int) -> float | None:
        """Standard deviation of the cycles' speeds after the first ``discard`` cycles
        (self-propelled, at least two cycles left; None otherwise): the speed's
        wandering under the cycle-to-cycle scatter of the force, which its last
        change does not show."""
        speeds = [U for U, _ in self.history[int(discard):]]
        if self.c.mode != "self_propelled" or len(speeds) < 2:
            return None
        return float(np.std(speeds))


# ---------------------------------------------------------------------- run
def headline(c: Config) -> tuple[str, ...]:
    """The headline quantity keys."""
    return ("swim_speed", "mean_axial_force", "tail_amplitude", "wavelength_ratio",
            "wavelength_ratio_with_tail")


MARKERS = tuple(f"A{i}" for i in range(1, SEGMENTS + 2)) + ("tail",)


def markers_at(series: dict, c: Config, t_from: float = 0.0, snapshots: str = "vlat_"):
    """(times, Y, V): the markers' lateral displacements Y (markers x samples) and the
    snapshots V (points x samples: ``vlat_`` the midline's lateral velocity, ``vfld_`` the
    fluid's on the grid of :func:`field_points`) resampled at ``c.sample_rate`` from
    ``t_from``."""
    t = np.asarray(series["time"])
    ts = np.arange(t_from, t[-1] + 1e-12, 1.0 / c.sample_rate)
    Y = np.array([np.interp(ts, t, series[f"y_{m}"]) for m in MARKERS])
    keys = sorted(k for k in series if k.startswith(snapshots))
    V = np.array([np.interp(ts, t, series[k]) for k in keys]).reshape(len(keys), len(ts))
    return ts, Y, V


def field_points(c: Config) -> np.ndarray:
    """The grid of the fluid snapshots: cell centres of a ``field_spacing`` grid over the
    channel (spatial points, fixed while the robot moves through them)."""
    h = c.field_spacing
    if h <= 0 or not c.fluid:
        return np.zeros((0, 2))
    nx, ny = max(1, int(round(c.tank_length / h))), max(1, int(round(c.tank_width / h)))
    xs = (np.arange(nx) + 0.5) * c.tank_length / nx
    ys = -0.5 * c.tank_width + (np.arange(ny) + 0.5) * c.tank_width / ny
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def fill_solid(V: np.ndarray) -> np.ndarray:
    """Snapshots with the points inside the robot (NaN) set below the smallest fluid value,
    as the paper fills them (Sec. 2.5): min - 1 % of the range."""
    if not np.isnan(V).any():
        return V
    finite = V[np.isfinite(V)]
    if finite.size == 0:
        return np.zeros_like(V)
    low = finite.min() - 0.01 * max(float(np.ptp(finite)), 1e-12)
    return np.where(np.isfinite(V), V, low)


def wave_quantities(series: dict, c: Config, wave_modes=(2, 3)) -> dict[str, float]:
    """The travelling wave's wavelength ratios, from the modal decomposition.

    Snapshots after ``discard_cycles`` (clipped to ``cycles - 1``) give the
    temporal modes; the markers are projected on them and reconstructed from
    ``wave_modes`` (1-based, the paper's 2-3); the phase of each reconstructed
    marker at the activation frequency, fitted linearly along the body, gives
    the wavelength.  ``wavelength_ratio`` takes the midline's lateral velocity
    as the snapshots, ``wavelength_ratio_fluid`` the fluid's lateral velocity
    on the fixed grid of :func:`field_points` with the robot's points filled
    as in the paper (Sec. 2.5, :func:`fill_solid`).
    """
    from workbench.modes import decompose, travelling_wavelength

    pos = marker_arclength(c)
    out = {}
    for suffix, prefix in (("", "vlat_"), ("_fluid", "vfld_")):
        keys = (f"wavelength_ratio{suffix}", f"wavelength_ratio{suffix}_with_tail")
        ts, Y, V = markers_at(series, c, c.discarded_cycles * c.period, prefix)
        if Y.shape[1] < 8 or V.shape[0] < 2 or (ts[-1] - ts[0]) * c.frequency < 1.0 - 1e-9:
            # less than one full cycle after the discarded ones: no phase to fit
            out.update(dict.fromkeys(keys))
            continue
        Yw = decompose(fill_solid(V)).reconstruct_markers(Y, wave_modes)
        body = travelling_wavelength(pos[:-1], Yw[:-1], ts, c.frequency)
        whole = travelling_wavelength(pos, Yw, ts, c.frequency)
        out[keys[0]] = body / c.body_length
        out[keys[1]] = whole / (c.body_length + c.tail_length)
    return {k: (v if v is not None and math.isfinite(v) else None) for k, v in out.items()}


def run(config: Config, progress=None, out_dir=None, context=None):
    """Run the eel (in the :class:`~workbench.runner.RunContext` ``context``); returns a
    :class:`workbench.result.Result`.

    Raises :class:`workbench.errors.NumericalError` with the partial result
    attached when the solve fails.
    """
    from ngsolve import Parameter

    from workbench import remesh as rm
    from workbench.quantities import SpatialPoints
    from workbench.remesh import MaterialPoints
    from workbench.runner import SceneRun

    c = config
    control = SpeedControl(c)
    speed = Parameter(0.0)
    mesh, problem, E = build(c, speed)
    job = SceneRun("soft_eel", c, problem, out_dir=out_dir, progress=progress, context=context)
    rec = job.rec
    markers = MaterialPoints(mesh, [marker_points(c)[m] for m in MARKERS])
    midline = MaterialPoints(mesh, [(float(xm), 0.0) for xm in midline_points(c)])
    grid = field_points(c)
    field = SpatialPoints(mesh, grid) if len(grid) else None
    # the robot's stress-free state on a remeshed mesh; the step of the last remeshing
    state = {"F_ref": None, "meshed_at": 0}
    n_cycle = c.steps_per_cycle
    body_height = c.body_height

    def record(step: int, t: float) -> None:
        problem = rec.problem
        d, v = problem.component("d"), problem.component("v")
        row = {"time": t, "swim_speed": speed.Get() if c.fluid else 0.0}
        u = markers.displacement(d)
        for m, uy in zip(MARKERS, u[:, 1], strict=True):
            row[f"y_{m}"] = uy
        row["x_tail"] = u[-1, 0]
        fx, fy = problem.forces().get("robot", (0.0, 0.0))
        row.update(axial_force=fx, lateral_force=fy, det_F_min=problem.mesh_jacobian_min()[0])
        for i in range(1, SEGMENTS + 1):
            for side in ("L", "R"):
                row[f"act_{side}{i}"] = float(activation(i, side, t, c.frequency,
                                                             c.rise_fraction, c.segment_lag))
        vy = midline.values(v)[:, 1] if v is not None else np.zeros(len(midline.Y))
        for j, vj in enumerate(vy):
            row[f"vlat_{j:02d}"] = vj
        if field is not None:
            for j, vj in enumerate(field.values(d, v)[:, 1]):
                row[f"vfld_{j:04d}"] = vj
        rec.add(step, row)
        follow_speed(step)

    def follow_speed(step: int) -> None:
        """The speed control told the cycles up to recorded step ``step`` (replayed from
        the series after a resume), and the speed of the next step set."""
        if c.fluid:
            control.follow(rec.rows["time"], rec.rows["axial_force"], step, n_cycle)
        speed.Set(control.at(rec.rows["time"][step] + c.time_step))

    def remesh(problem, step: int, t: float):
        """A new mesh of the current configuration once the water's mesh map degrades."""
        jmin = problem.last_mesh_jacobian[0]
        if not c.fluid or c.remesh_below <= 0 or (jmin >= c.remesh_below and c.remesh_below < 1):
            return None
        d = problem.component("d")
        new_mesh = rm.remesh(problem.mesh, d, c.order, element_sizes(c))
        transfer = rm.StateTransfer(problem.mesh, d, new_mesh, 2 * c.order)
        F_ref = transfer.reference_gradient_field(problem.solid.region, c.order,
                                                  state["F_ref"])
        # the new mesh is expected to take the Newton iterations the last one took
        # (whether its integrands are worth compiling): remeshing every step compiles
        # nothing, a mesh that lasted compiles
        its = rec.solver.get("newton_iterations_total", [0])
        lasted = max(step - state["meshed_at"], 1)
        remaining = round((c.t_end - t) / c.time_step)
        took = its[-1] - its[min(state["meshed_at"], len(its) - 1)]
        _, new, _ = build(c, speed, mesh=new_mesh, F_ref=F_ref,
                          iterations=took * min(1.0, remaining / lasted))
        state["meshed_at"] = step
        transfer.carry_over(problem, new)
        markers.move(d, new_mesh)
        midline.move(d, new_mesh)
        if field is not None:
            field.bind(new_mesh)
        state["F_ref"] = F_ref
        return new

    def quantities(series):
        t = series["time"]
        n = min(c.average_cycles * n_cycle, len(t) - 1)  # a run shorter than that: all of it
        last = slice(len(t) - n - 1, len(t))
        fx = series["axial_force"][last]
        mean_fx = float(np.trapezoid(fx) / n) if len(fx) > 1 else float(fx[-1])
        y_tail = series["y_tail"][last]
        out = {"swim_speed": float(series["swim_speed"][-1]),
               "mean_axial_force": -mean_fx * body_height,
               "mean_axial_force_per_depth": -mean_fx,
               "tail_amplitude": 0.5 * float(y_tail.max() - y_tail.min()),
               "a4_amplitude": 0.5 * float(np.ptp(series["y_A4"][last])),
               "youngs_modulus": E,
               "swim_speed_change": control.last_change,
               "swim_speed_spread": control.spread(c.discarded_cycles)}
        out.update(wave_quantities(series, c))
        return out

    meshes_afresh = c.fluid and c.remesh_below > 0  # otherwise one mesh (checkpointable)
    job.record, job.quantities, job.resumed = record, quantities, follow_speed
    job.remesh = remesh if meshes_afresh else None
    return job.run()


def accuracy_ladder(base: dict):
    """The accuracy study's ladder: in vacuum (the default), or in water with
    ``fluid=true`` (:func:`water_ladder`).

    The vacuum ladder: the eel over one activation cycle.

    In water no run with the stroke-calibrated muscles got through the first
    cycle on the meshes this machine affords (docs/scenes/soft_eel.md), so the ladder
    measures the robot's own discretisation: the body and tail driven over
    one cycle with smooth switching (``rise_fraction`` 0.25) and the muscles
    ramped in over it, order 2 and 3, body elements of 6, 3 and 1.5 mm, 80,
    160, 320 and 640 steps per cycle.  Quantities: the tail's and the mid-body
    marker A4's lateral amplitude over the cycle; errors against the finest
    rung, the observed order along the body element size at k = 2.  The
    muscles keep the ``stroke`` calibration the documented ladder was
    measured with (docs/scenes/soft_eel.md; the default one moves the body eleven
    times less).
    """
    from workbench.ladder import LadderSpec

    # the parameter's own conversion: the spellings `fluid` takes, its error for others
    if make_config(Config, {"fluid": base.get("fluid", False)}).fluid:
        return water_ladder(base)
    fixed = {"fluid": False, "cycles": 1.0, "ramp_cycles": 1.0, "rise_fraction": 0.25,
             "average_cycles": 1, "calibration": "stroke", **dict(base)}

    def rung(k, h_mm, steps):
        return (f"k{k} h{h_mm:g} s{steps}",
                {"order": k, "body_h": h_mm * 1e-3, "steps_per_cycle": steps})

    rungs = (rung(2, 6, 160), rung(2, 3, 160), rung(2, 1.5, 160), rung(3, 3, 160),
             rung(2, 3, 80), rung(2, 3, 320), rung(2, 3, 640))
    return LadderSpec(base=fixed, rungs=rungs, quantities=("tail_amplitude", "a4_amplitude"),
                      sequence=("k2 h6 s160", "k2 h3 s160", "k2 h1.5 s160"))


def water_ladder(base: dict):
    """The ladder in water: the time step and the mesh of the imposed-speed run.

    The eel at the specified drive (the ``muscle_length`` calibration) swimming
    at the imposed 28 mm/s for two cycles in the 0.7 m channel of the sweeps,
    on one mesh (no remeshing); the last cycle's tail and A4 amplitudes and
    mean axial force.  The coarse mesh of the sweeps (5 mm body, 40 mm far
    elements) at 40, 80 and 160 steps per cycle (the observed order along the
    time step), and the default element sizes (3 mm, 25 mm) at 80: the finest
    rung, so the errors of the coarse rungs hold both the time step's and the
    mesh's part, and the coarse rung at 80 steps the mesh's alone.
    """
    from workbench.ladder import LadderSpec

    fixed = {"mode": "imposed", "cycles": 2.0, "average_cycles": 1, "remesh_below": 0.0,
             "tank_length": 0.7, "head_distance": 0.1, **dict(base), "fluid": True}

    def rung(h_mm, far_mm, steps):
        return (f"h{h_mm:g} s{steps}",
                {"body_h": h_mm * 1e-3, "far_h": far_mm * 1e-3, "steps_per_cycle": steps})

    rungs = (rung(5, 40, 40), rung(5, 40, 80), rung(5, 40, 160), rung(3, 25, 80))
    return LadderSpec(base=fixed, rungs=rungs,
                      quantities=("tail_amplitude", "a4_amplitude", "mean_axial_force"),
                      sequence=("h5 s40", "h5 s80", "h5 s160"), variant="water")


SCENE = Scene(name="soft_eel",
              summary="six-segment pneumatic soft eel in a 2D shallow channel: imposed or "
                      "self-propelled swimming, body-wave modes",
              config=Config, run=run, headline=headline,
              # a quarter cycle with smooth switching and a slow ramp: the sharper default
              # activation stalls Newton within 3 steps on this mesh (docs/scenes/soft_eel.md)
              coarse={"order": 2, "cycles": 0.25, "steps_per_cycle": 48, "body_h": 0.005,
                      "far_h": 0.04, "tank_length": 0.7, "head_distance": 0.1,
                      "ramp_cycles": 1.0, "rise_fraction": 0.25},
              ladder=accuracy_ladder,
              units={"mean_axial_force": "N"})  # multiplied by the body's height
