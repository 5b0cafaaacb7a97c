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


import json
from dataclasses import dataclass
from pathlib import Path

from workbench.errors import InputError
from workbench.params import param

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
    dt: float = 0.0  # default time step of the unsteady cases
    end_time: float = 0.0  # default end time of the unsteady cases


CASES: dict[str, CaseData] = {
    "CSM1": CaseData("solid", True, 1e3, 0.4, 0.5e6, gravity=2.0),
    "CSM2": CaseData("solid", True, 1e3, 0.4, 2.0e6, gravity=2.0),
    "CSM3": CaseData("solid", False, 1e3, 0.4, 0.5e6, gravity=2.0, dt=0.01, end_time=6.0),
    "CFD1": CaseData("fluid", True, rho_f=1e3, nu_f=1e-3, U=0.2),
    "CFD2": CaseData("fluid", True, rho_f=1e3, nu_f=1e-3, U=1.0),
    "CFD3": CaseData("fluid", False, rho_f=1e3, nu_f=1e-3, U=2.0, dt=0.005, end_time=8.0),
    "FSI1": CaseData("fsi", True, 1e3, 0.4, 0.5e6, 1e3, 1e-3, 0.2),
    "FSI2": CaseData("fsi", False, 1e4, 0.4, 0.5e6, 1e3, 1e-3, 1.0, dt=0.004, end_time=12.0),
    "FSI3": CaseData("fsi", False, 1e3, 0.4, 2.0e6, 1e3, 1e-3, 2.0, dt=0.002, end_time=7.0),
}


def _load_reference() -> dict:
    """Published values, from the JSON shipped beside this module."""
    return json.loads((Path(__file__).with_name("turek_hron_reference.json")).read_text())


REFERENCE: dict = _load_reference()


@dataclass(frozen=True)
class Config:
    """Parameters of a Turek-Hron run."""

    case: str = param("FSI1", "", "benchmark case", choices=CASE_NAMES)
    order: int = param(3, "", "velocity/displacement polynomial order k (pressure k-1); "
                       "the geometry is curved to the same order", min=2, max=6)
    level: int = param(0, "", "mesh refinement level (0 is the default mesh, each level "
                       "halves the element size)", min=0, max=4)
    dt: float = param(0.0, "s", "time step; 0 selects the case default", min=0.0)
    end_time: float = param(0.0, "s", "end of the simulated interval; 0 selects the case "
                            "default", min=0.0)
    time_scheme: str = param("shifted_crank_nicolson", "", "time discretisation",
                             choices=("implicit_euler", "crank_nicolson",
                                      "shifted_crank_nicolson"))
    theta_shift: float = param(1.0, "1/s", "c of the shifted Crank-Nicolson scheme, "
                               "theta = 1/2 + c dt", min=0.0)
    extension: str = param("harmonic_meshdep", "", "mesh extension operator in the fluid",
                           choices=("harmonic_meshdep", "harmonic"))
    vtk: bool = param(False, "", "write fields to VTK (.vtu + .pvd) in the output directory")
    vtk_every: int = param(10, "", "write VTK every n-th time step", min=1)

    @property
    def data(self) -> CaseData:
        return CASES[self.case]

    @property
    def steady(self) -> bool:
        return self.data.steady

    @property
    def time_step(self) -> float:
        return self.dt if self.dt > 0 else self.data.dt

    @property
    def t_end(self) -> float:
        return self.end_time if self.end_time > 0 else self.data.end_time

    def check(self) -> None:
        """Cross-parameter checks (after each value passed its own range)."""
        if not self.steady and self.time_step > self.t_end:
            raise InputError("dt", self.dt, f"a time step no larger than end_time = {self.t_end}")
