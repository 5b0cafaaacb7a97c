"""Scene ``turek_hron``: the Turek-Hron (2006) FSI benchmark, all nine cases.

A channel 2.5 x 0.41 m with a rigid cylinder (centre (0.2, 0.2), radius 0.05)
and an elastic St. Venant-Kirchhoff flag 0.35 x 0.02 m attached behind it.
Point A = (0.6, 0.2) is the flag tip in the reference configuration.

* CSM1-3: the flag alone under gravity (2 m/s^2 down); CSM1/2 steady, CSM3
  dynamic.  No fluid, no pressure, no mesh extension is assembled.
* CFD1-3: the flow around cylinder and rigid flag; CFD1/2 steady, CFD3
  periodic.  No displacement field.
* FSI1-3: the coupled problem; FSI1 steady, FSI2/3 periodic.

Quantities: ``ux_A``, ``uy_A`` (m), ``drag``, ``lift`` (N per unit depth, the
fluid force on cylinder plus flag) for steady cases; for periodic cases
``<q>_mean``, ``<q>_amplitude``, ``<q>_frequency`` over the last full period
(mean = (max+min)/2, amplitude = (max-min)/2).  The published values
(``../shared/reference/turek_hron.json``) are carried in :data:`REFERENCE`.
"""


import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench import params as wp
from workbench.errors import InputError
from workbench.params import as_dict, make_config, param, resolved
from workbench.scene import Scene

CASE_NAMES = ("CSM1", "CSM2", "CSM3", "CFD1", "CFD2", "CFD3", "FSI1", "FSI2", "FSI3")


@dataclass(frozen=True)
class CaseData:
    """Physical data of one benchmark case (SI units)."""

    physics: str  # "solid", "fluid" or "fsi"
    steady: bool
    rho_s: float = 0.0
    nu_s: float = 0.0
    mu_s: float = 0.0
    rho_f: float = 0.0
    nu_f: float = 0.0
    U: float = 0.0
    gravity: float = 0.0
    dt: float | None = None  # default time step of the unsteady cases (none: steady)
    end_time: float | None = None  # default end time of the unsteady cases (none: steady)
    order: int = 3  # default polynomial order
    extension: str = "harmonic_meshdep"  # default mesh extension


CASES: dict[str, CaseData] = {
    "CSM1": CaseData("solid", True, 1e3, 0.4, 0.5e6, gravity=2.0),
    "CSM2": CaseData("solid", True, 1e3, 0.4, 2.0e6, gravity=2.0),
    "CSM3": CaseData("solid", False, 1e3, 0.4, 0.5e6, gravity=2.0, dt=0.01, end_time=6.0),
    "CFD1": CaseData("fluid", True, rho_f=1e3, nu_f=1e-3, U=0.2),
    "CFD2": CaseData("fluid", True, rho_f=1e3, nu_f=1e-3, U=1.0),
    "CFD3": CaseData("fluid", False, rho_f=1e3, nu_f=1e-3, U=2.0, dt=0.005, end_time=8.0),
    "FSI1": CaseData("fsi", True, 1e3, 0.4, 0.5e6, 1e3, 1e-3, 0.2),
    # FSI2: the flag tip swings 8 cm; under the 1/h extension the cells at its corners
    # collapse (det F = 0.044 at t = 9.24 s), the h_min/h^2 stiffening keeps them sound.
    "FSI2": CaseData("fsi", False, 1e4, 0.4, 0.5e6, 1e3, 1e-3, 1.0, dt=0.004, end_time=12.0,
                     order=2, extension="harmonic_meshdep2"),
    # FSI3 from rest: the oscillation grows out of round-off. At k = 2 (dt 2 ms) it saturated
    # from 8.5 s on a limit cycle 37 % too small (21.97 mm); at k = 3 it grows from t = 3 s and
    # is periodic from 5 s on (uy_A amplitude 34.97 mm, 0.07 %), so 6.5 s suffice. The 1/h
    # extension lets the flag's trailing corner cells collapse there (det F 0.035 at 4.03 s).
    # dt 4 ms (45 steps per flag period) gives the same four values as 2 ms to 0.06 % (0.3 %
    # for the lift amplitude) in half the steps.
    "FSI3": CaseData("fsi", False, 1e3, 0.4, 2.0e6, 1e3, 1e-3, 2.0, dt=0.004, end_time=6.5,
                     extension="harmonic_meshdep2"),
}


def _load_reference() -> dict:
    """Published values, from the JSON shipped beside this module."""
    return json.loads((Path(__file__).with_name("turek_hron_reference.json")).read_text())


REFERENCE: dict = _load_reference()


@dataclass(frozen=True)
class Config:
    """Parameters of a Turek-Hron run."""

    case: str = param("FSI1", "", "benchmark case", choices=CASE_NAMES)
    order: int | None = wp.order_param(None, "velocity/displacement order k >= 2 (pressure k-1); "
                                       "none (or 0): the case's (docs/parameters.md)", min=0, max=6,
                                       resolve="k")
    level: int = param(0, "", "mesh refinement level (0 is the default mesh, each level "
                       "halves the element size)", min=0, max=4)
    dt: float | None = param(None, "s", "time step; none (or 0): the case's", min=0.0,
                             resolve="time_step")
    end_time: float | None = param(None, "s", "end of the simulated interval; none (or 0): the "
                                   "case's", min=0.0, resolve="t_end")
    time_scheme: str = wp.time_scheme_param()
    theta_shift: float = wp.theta_shift_param()
    extension: str = wp.extension_param("auto", "mesh extension operator in the fluid; auto: the "
                                        "case default (docs/parameters.md)", auto=True)
    newton_rtol: float = wp.newton_rtol_param("Newton tolerance of steady solves and first steps: "
                                              "residual reduction")
    newton_step_rtol: float = wp.newton_step_rtol_param(1e-4, "Newton tolerance of later time "
                                                        "steps: residual reduction from the "
                                                        "extrapolated start")
    newton_max_iterations: int = wp.newton_max_iterations_param()
    newton_state_rtol: float = wp.newton_state_rtol_param()
    newton_secant_pairs: int = wp.secant_pairs_param()
    newton_krylov: int = wp.krylov_param()
    rho_s: float | None = param(None, "kg/m^3", "solid density; none (or 0): the case's",
                                min=0.0, resolve="data.rho_s")
    mu_s: float | None = param(None, "Pa", "solid shear modulus; none (or 0): the case's",
                               min=0.0, resolve="data.mu_s")
    nu_s: float | None = param(None, "", "solid Poisson ratio; none: the case's", min=0.0,
                               max=0.49999, resolve="data.nu_s")
    U: float | None = param(None, "m/s", "mean inflow velocity; none (or 0): the case's",
                            min=0.0, resolve="data.U")
    ramp_time: float = param(2.0, "s", "the inflow of unsteady cases rises as "
                             "(1 - cos(pi t / ramp_time)) / 2 up to ramp_time (0: at once)",
                             min=0.0)
    time_tolerance: float = wp.time_tolerance_param()
    vtk: bool = wp.vtk_param()
    vtk_every: int = wp.vtk_every_param()

    @property
    def data(self) -> CaseData:
        """The case's physical data with the overrides given (rho_s, mu_s, nu_s, U; 0 is
        none, except for nu_s)."""
        c = CASES[self.case]
        over = {k: v for k in ("rho_s", "mu_s", "nu_s", "U")
                if (v := getattr(self, k)) is not None and (v > 0 or k == "nu_s")}
        return dataclasses.replace(c, **over) if over else c

    @property
    def steady(self) -> bool:
        return self.data.steady

    @property
    def time_step(self) -> float:
        """The time step in use (``dt``, or the case default)."""
        return self.dt or self.data.dt

    @property
    def t_end(self) -> float:
        """The end time in use (``end_time``, or the case default)."""
        return self.end_time or self.data.end_time

    @property
    def time_events(self) -> tuple[float, ...]:
        """The drive's events a controlled step meets exactly: the inflow ramp's end."""
        if self.steady or not 0.0 < self.ramp_time < self.t_end:
            return ()
        return (self.ramp_time,)

    @property
    def k(self) -> int:
        """The polynomial order in use (``order``, or the case default)."""
        return self.order or self.data.order

    @property
    def mesh_extension(self) -> str:
        """The mesh extension in use (``extension``, or the case default)."""
        return self.extension if self.extension != "auto" else self.data.extension

    def check(self) -> None:
        """Cross-parameter checks (after each value passed its own range)."""
        if self.order == 1:
            raise InputError("order", self.order, "none (the case default) or 2 to 6")
        if not self.steady and self.time_step > self.t_end:
            raise InputError("dt", self.dt, f"a time step no larger than end_time = {self.t_end}")


# ----------------------------------------------------------------- geometry
L_CHANNEL, H_CHANNEL = 2.5, 0.41
CYL_CENTER, CYL_RADIUS = (0.2, 0.2), 0.05
FLAG_X0, FLAG_X1, FLAG_Y0, FLAG_Y1 = 0.2489897948556636, 0.6, 0.19, 0.21
POINT_A = (0.6, 0.2)

#: Element sizes of level 0 (m): far field, cylinder, flag, and at the flag's corners.
H_FAR, H_NEAR, H_FLAG, H_CORNER = 0.04, 0.012, 0.008, 0.001


def make_mesh(physics: str, order: int, level: int = 0):
    """The benchmark mesh for ``physics`` ("fsi", "fluid" or "solid"), curved to ``order``.

    Regions ``fluid`` and ``solid``; boundaries ``inlet``, ``outlet``,
    ``wall``, ``cylinder`` (fluid on the cylinder), ``interface`` (fluid on
    the flag; a rigid wall in the fluid-only cases) and ``clamp`` (flag on
    the cylinder).  Each level halves every element size.
    """
    from netgen.occ import Circle, Glue, MoveTo, OCCGeometry, Rectangle, X
    from ngsolve import Mesh

    s = 0.5**level
    channel = Rectangle(L_CHANNEL, H_CHANNEL).Face()
    channel.edges.name = "wall"
    channel.edges.Min(X).name = "inlet"
    channel.edges.Max(X).name = "outlet"
    cyl = Circle(CYL_CENTER, CYL_RADIUS).Face()
    cyl.edges.name = "cylinder"
    cyl.edges.maxh = H_NEAR * s
    # the flag rectangle starts inside the circle; cutting it gives the exact clamp arc
    flag = MoveTo(0.24, FLAG_Y0).Rectangle(FLAG_X1 - 0.24, FLAG_Y1 - FLAG_Y0).Face()
    flag.edges.name = "interface"
    flag = flag - cyl
    for e in flag.edges:  # the arc pieces (the circle's seam lies on it) keep the circle's name
        if e.name == "cylinder":
            e.name = "clamp"
    flag.edges.maxh = H_FLAG * s
    flag.faces.name = "solid"
    flag.faces.maxh = H_FLAG * s
    fluid = channel - cyl - flag
    fluid.faces.name = "fluid"
    shape = {"fsi": lambda: Glue([fluid, flag]), "fluid": lambda: fluid,
             "solid": lambda: flag}[physics]()
    from netgen.meshing import MeshingParameters

    mp = MeshingParameters(maxh=H_FAR * s, grading=0.25)
    for cx, cy in ((FLAG_X0, FLAG_Y0), (FLAG_X0, FLAG_Y1), (FLAG_X1, FLAG_Y0), (FLAG_X1, FLAG_Y1)):
        mp.RestrictH(x=cx, y=cy, z=0.0, h=H_CORNER * s)  # the flag's corners are singular
    mesh = Mesh(OCCGeometry(shape, dim=2).GenerateMesh(mp))
    mesh.Curve(order)
    return mesh


# -------------------------------------------------------------------- build
def _inflow(U: float, steady: bool, ramp_time: float = 2.0):
    """Parabolic inflow of mean velocity U, ramped by (1 - cos(pi t / T)) / 2 for t < T."""
    from ngsolve import CoefficientFunction, IfPos, cos, y

    H = H_CHANNEL
    profile = 1.5 * U * y * (H - y) / (H / 2) ** 2

    def bc(t):
        if steady or ramp_time <= 0:
            return CoefficientFunction((profile, 0.0))
        ramp = IfPos(ramp_time - t, 0.5 * (1 - cos(np.pi * t / ramp_time)), 1.0)
        return CoefficientFunction((profile * ramp, 0.0))

    return bc


def build(config: Config):
    """The mesh and the :class:`~workbench.problem.MonolithicProblem` of a case."""
    from workbench.fluid import FluidModel
    from workbench.materials import StVenantKirchhoff
    from workbench.newton import NewtonSettings
    from workbench.problem import BoundaryConditions, MonolithicProblem
    from workbench.solid import SolidModel

    c = config.data
    mesh = make_mesh(c.physics, config.k, config.level)
    fluid = solid = None
    if c.physics in ("fluid", "fsi"):
        fluid = FluidModel(rho=c.rho_f, nu=c.nu_f)
    if c.physics in ("solid", "fsi"):
        mat = StVenantKirchhoff.from_shear(c.mu_s, c.nu_s, c.rho_s)
        solid = SolidModel({"solid": mat}, body_force=(0.0, -c.gravity) if c.gravity else None)
    if c.physics == "solid":
        bcs = BoundaryConditions(velocity_dirichlet="clamp", displacement_dirichlet="clamp")
    else:
        walls = "inlet|wall|cylinder" + ("|interface" if c.physics == "fluid" else "|clamp")
        bcs = BoundaryConditions(
            velocity_dirichlet=walls,
            displacement_dirichlet="inlet|wall|outlet|cylinder|clamp" if solid else "",
            velocity={"inlet": _inflow(c.U, c.steady, config.ramp_time)},
            forces={"body": "cylinder|interface"})
    newton = NewtonSettings.from_config(config)
    # Newton iterations expected: a steady solve about ten, a time step about two
    solves = 10 if c.steady else 2 * round(config.t_end / config.time_step)
    problem = MonolithicProblem(mesh, order=config.k, fluid=fluid, solid=solid, bcs=bcs,
                                steady=c.steady, extension=config.mesh_extension,
                                newton=newton, expected_solves=solves)
    return mesh, problem


# ---------------------------------------------------------------------- run
def quantity_names(config: Config) -> tuple[str, ...]:
    """The headline quantity keys of a case."""
    physics = config.data.physics
    base = (("ux_A", "uy_A") if physics != "fluid" else ()) + \
        (("drag", "lift") if physics != "solid" else ())
    if config.steady:
        return base
    return tuple(f"{q}_{s}" for q in base for s in ("mean", "amplitude", "frequency"))


def reference_values(case: str, source: str = "featflow_fine") -> dict[str, float]:
    """Published values of a case flattened to quantity keys (``uy_A_amplitude``, ...).

    ``source`` is ``"featflow_fine"`` (falls back to ``"turek_hron_2006"``
    where no finer values exist) or ``"turek_hron_2006"``.
    """
    ref = REFERENCE["cases"][case]
    vals = ref.get(source) or ref["turek_hron_2006"]
    out = {}
    for q, v in vals.items():
        if isinstance(v, dict):
            out.update({f"{q}_{k}": float(x) for k, x in v.items()})
        else:
            out[q] = float(v)
    return out


def run_params(config: Config) -> dict:
    """The parameters a run stores (in its result and checkpoints): the case defaults
    the config selects (order, dt, end_time, rho_s, mu_s, nu_s, U, extension) filled in."""
    return {**as_dict(config), **resolved(config), "extension": config.mesh_extension}


def recording(config: Config, rec):
    """What a run records after each step: ``record(step, t)`` adds point A's
    displacement, drag and lift on cylinder and flag, and (unsteady) the kinetic
    energy to the :class:`~workbench.runner.Recorder` ``rec``."""
    problem = rec.problem
    pointA = rec.point(POINT_A) if problem.has_d else None

    def record(step: int, t: float) -> None:
        row = {"time": t}
        if pointA is not None:
            ux, uy = pointA(problem.component("d"))
            row.update(ux_A=ux, uy_A=uy)
        forces = problem.forces()
        if "body" in forces:
            row.update(drag=forces["body"][0], lift=forces["body"][1])
        if not config.steady:
            row["kinetic_energy"] = problem.kinetic_energy()
        rec.add(step, row)

    return record


def run(config: Config, progress=None, out_dir=None, context=None):
    """Run a case (in the :class:`~workbench.runner.RunContext` ``context``); returns a
    :class:`workbench.result.Result`.

    Raises :class:`workbench.errors.NumericalError` with the partial result
    attached (``err.result``) when the solve fails.
    """
    from workbench.runner import SceneRun

    mesh, problem = build(config)
    job = SceneRun("turek_hron", config, problem, params=run_params(config), out_dir=out_dir,
                   progress=progress, context=context, reference=reference_values(config.case))
    job.record = recording(config, job.rec)

    def quantities(series):
        if config.steady:
            return {q: float(series[q][-1]) for q in quantity_names(config)}
        return job.rec.periodic(series, [q for q in ("ux_A", "uy_A", "drag", "lift")
                                         if q in series])

    job.quantities = quantities
    return job.run()


def accuracy_ladder(base: dict):
    """The accuracy study's ladder: polynomial order k = 2, 3, 4 and mesh levels 0-2.

    Steady cases only (the unsteady ladders over dt belong to the long
    benchmarks); errors against the fine Featflow values.
    """
    from workbench.ladder import LadderSpec

    cfg = make_config(Config, dict(base))
    if not cfg.steady:
        raise InputError("case", cfg.case, "a steady case (CSM1, CSM2, CFD1, CFD2, FSI1) for "
                         "the accuracy ladder")
    rungs = (("k2 L0", {"order": 2, "level": 0}), ("k3 L0", {"order": 3, "level": 0}),
             ("k4 L0", {"order": 4, "level": 0}), ("k2 L1", {"order": 2, "level": 1}),
             ("k3 L1", {"order": 3, "level": 1}), ("k2 L2", {"order": 2, "level": 2}))
    return LadderSpec(base={"case": cfg.case}, rungs=rungs, quantities=quantity_names(cfg),
                      reference=reference_values(cfg.case),
                      sequence=("k2 L0", "k2 L1", "k2 L2"))


SCENE = Scene(name="turek_hron",
              summary="Turek-Hron FSI benchmark: CSM1-3, CFD1-3, FSI1-3 (verification)",
              config=Config, run=run, headline=quantity_names,
              coarse={"case": "FSI1", "order": 2}, ladder=accuracy_ladder)
