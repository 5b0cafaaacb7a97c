"""Validation against the three source papers: each paper's own cases, like for like.

    python -m studies.validation                       # every paper's cases (long)
    python -m studies.validation pneunet --cases pneunet_gravity_3d
    python -m studies.validation robotic_fish soft_eel --list
    python -m studies.validation --quick               # coarse versions of every case
    python -m studies.validation --report              # the report from the stored runs

Each case is a named entry of :data:`CASES`: a scene and the ``--set``
overrides that put it under the paper's conditions, so that every case is
also one command line (``--list`` prints them).  Each number a paper states
is a :class:`Row` of :data:`ROWS`: the case it is measured on, how it is
measured from the run, the paper's values with section or figure, and the
goal it is judged against.  A run writes ``docs/validation.md`` and
``docs/figures/validation_<scene>.json``; ``--quick`` writes both under
``--out`` instead (the coarse runs are no validation).

Runs resume: a case whose stored entry has the same overrides is not run
again (its measures are taken again from its ``result.h5`` where that is
kept), and an interrupted case goes on from its checkpoint; ``--rerun``
names cases to run again from the start after a change to the model (the
old run directory is kept as ``<case>.previous``).  Exit status 0
when every case run succeeded, 2 on bad input, 3 when a case failed.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from models.pneunet import H_CHANNEL_3_CELLS
from workbench.jsontext import dumps

from . import common

SCENES = ("robotic_fish", "soft_eel", "pneunet")

PAPERS = {
    "robotic_fish": "Zhao, Ming, Shimojo, Inoue, Maekawa (2014), J. Robotics and "
                    "Mechatronics 26(5): the MFC-driven soft robotic fish",
    "soft_eel": "Sayahkarajy, Witte (2024), Actuators 13, 406: the six-segment soft eel",
    "pneunet": "Maruthavanan, Seibel, Schlattmann (2021), Actuators 10, 163: the PneuNets "
               "actuator with the air inside",
}


@dataclass(frozen=True)
class Case:
    """One run under a paper's conditions.

    ``sets`` are the scene parameters that differ from its defaults (what
    ``--set`` would say), ``quick`` the overrides on top of them that make
    the coarse version run by ``--quick``; ``about`` says which of the
    paper's conditions the case stands for.  ``stored``, a JSON file under
    the docs with the ``quantities`` (and ``ndof``) of a kept run of the
    same command, stands for the case's run where the store has none: the
    full run takes the case from it instead of running it (``--quick`` runs
    it).
    """

    name: str
    scene: str
    sets: dict[str, Any]
    quick: dict[str, Any]
    about: str
    stored: str = ""

    def params(self, quick: bool = False) -> dict[str, Any]:
        return {**self.sets, **self.quick} if quick else dict(self.sets)

    def command(self) -> str:
        sets = " ".join(f"--set {k}={_word(v)}" for k, v in self.sets.items())
        return f"python -m workbench run {self.scene} {sets}".rstrip()


def _word(v: Any) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


# ------------------------------------------------------------------ measures
#: ``measure(result, case_params) -> value or None`` (SI units)
Measure = Callable[[Any, dict], "float | None"]


def quantity(name: str) -> Measure:
    """The run's quantity ``name``."""
    def measure(res, params):
        v = res.quantities.get(name)
        return None if v is None else float(v)
    return measure


def over_run(name: str, how: str) -> Measure:
    """``min``, ``max`` or ``median`` of series ``name`` over the steps after the initial
    state."""
    fn = {"min": np.min, "max": np.max, "median": np.median}[how]

    def measure(res, params):
        s = res.series.get(name)
        return None if s is None or len(s) < 2 else float(fn(np.asarray(s)[1:]))
    return measure


def largest(name: str) -> Measure:
    """The largest magnitude series ``name`` reached (also in a failed run's part)."""
    def measure(res, params):
        s = res.series.get(name)
        return None if s is None or len(s) == 0 else float(np.max(np.abs(s)))
    return measure


def time_of_max(name: str) -> Measure:
    """Time at which series ``name`` is largest (after the initial state)."""
    def measure(res, params):
        s, t = res.series.get(name), res.series.get("time")
        if s is None or len(s) < 2:
            return None
        return float(np.asarray(t)[1:][int(np.argmax(np.asarray(s)[1:]))])
    return measure


def over_body_and_tail(name: str) -> Measure:
    """Quantity ``name`` (a wavelength over the body length) over body plus tail instead:
    the same wavelength divided by the longer length, as the eel paper states its 0.49
    (Sec. 3.2)."""
    def measure(res, params):
        v = res.quantities.get(name)
        c = _eel_config(res)
        return None if v is None else float(v) * c.body_length / (c.body_length + c.tail_length)
    return measure


def _eel_config(res):
    """The soft-eel configuration the result ``res`` was run with."""
    from models import soft_eel as se
    from workbench.params import make_config

    return make_config(se.Config, res.params)


def drive_wavelength_ratio(res, params) -> float:
    """The excitation's own wavelength over the body length A1-A7, from the run's
    activation phases (:func:`models.soft_eel.drive_wavelength`)."""
    from models import soft_eel as se

    c = _eel_config(res)
    return se.drive_wavelength(c) / c.body_length


def kinematic_wavelength_ratio(hold: str) -> Measure:
    """The wave over the body length A1-A7 that the run's drive gives a body whose
    segments bend as their activations do, held ``hold``
    (:func:`models.soft_eel.kinematic_wavelength`): what the body's wave is compared
    with to see whether the body follows its drive."""
    def measure(res, params):
        from models import soft_eel as se

        c = _eel_config(res)
        return se.kinematic_wavelength(c, hold) / c.body_length
    return measure


def slip_ratio(res, params) -> float | None:
    """The run's swimming speed over its body wave's speed, U / (lambda f), lambda from
    ``wavelength_ratio`` times the body length A1-A7."""
    u, r = res.quantities.get("swim_speed"), res.quantities.get("wavelength_ratio")
    if u is None or not r:
        return None
    c = _eel_config(res)
    return float(u) / (float(r) * c.body_length * c.frequency)


def experiment_slip_ratio(res, params) -> float:
    """The experiment's slip ratio on the run's body length and frequency: 28 mm/s over
    0.63 body lengths A1-A7 per period (Sec. 3.1, 3.2)."""
    c = _eel_config(res)
    return 0.028 / (0.63 * c.body_length * c.frequency)


def speed_at_wavelength(ratio: float) -> Measure:
    """The speed (m/s) of the run's slip ratio (:func:`slip_ratio`) with a body wave of
    ``ratio`` body lengths instead of its own."""
    def measure(res, params):
        s = slip_ratio(res, params)
        if s is None:
            return None
        c = _eel_config(res)
        return s * ratio * c.body_length * c.frequency
    return measure


def _last_cycle_config(res):
    """The eel run's configuration with the cycles discarded that leave the last full
    drive cycle its series reach (and one sample interval more); None before one cycle."""
    import dataclasses

    c = _eel_config(res)
    t = np.asarray(res.series.get("time", []))
    if len(t) < 2 or t[-1] * c.frequency < 1.0:
        return None
    return dataclasses.replace(c, discard_cycles=max(
        float(t[-1] * c.frequency) - 1.0 - c.frequency / c.sample_rate, 0.0))


def last_cycle_wavelength(res, params) -> float | None:
    """Wavelength over the body length A1-A7 (midline modes 2-3) from the last full
    drive cycle the run's series reach (:func:`_last_cycle_config`): also for a run
    that failed."""
    from models import soft_eel as se

    c = _last_cycle_config(res)
    return None if c is None else se.wave_quantities(res.series, c).get("wavelength_ratio")


def marker_phase_wavelength(res, params) -> float | None:
    """Wavelength over the body length A1-A7 from the markers' own lateral displacements,
    without modes: their first harmonics' phases fitted along A1-A7
    (:func:`workbench.modes.travelling_wavelength`) over the last full drive cycle
    (:func:`_last_cycle_config`)."""
    from models import soft_eel as se
    from workbench.modes import travelling_wavelength

    c = _last_cycle_config(res)
    if c is None:
        return None
    ts, Y, _ = se.markers_at(res.series, c, c.discarded_cycles * c.period)
    pos = se.marker_arclength(c)
    body = travelling_wavelength(pos[:-1], Y[:-1], ts, c.frequency) / c.body_length
    return body if np.isfinite(body) else None


def inflation_lead(res, params) -> float | None:
    """How much earlier the last chamber reaches half its final volume increase than the
    first (s; positive: the last chamber inflates first)."""
    keys = sorted(k for k in res.series if k.startswith("volume_"))
    t = np.asarray(res.series.get("time", []))
    if len(keys) < 2 or len(t) < 3:
        return None

    def half_time(key):
        v = np.asarray(res.series[key])
        rise = v - v[0]
        if not rise[-1] > 0:
            return None
        k = int(np.argmax(rise >= 0.5 * rise[-1]))
        a, b = rise[k - 1], rise[k]  # linear between the two samples around it
        return float(t[k - 1] + (0.5 * rise[-1] - a) / (b - a) * (t[k] - t[k - 1]))

    first, last = half_time(keys[0]), half_time(keys[-1])
    return None if first is None or last is None else first - last


def _full_cycles(t, T: float) -> int:
    """How many full drive cycles of period ``T`` the times ``t`` reach."""
    return int(np.floor(t[-1] / T + 1e-9))


def _cycle_window(t, T: float, k: int):
    """The samples of ``t`` in drive cycle ``k`` (period ``T``), both ends included."""
    return (t >= k * T - 1e-9 * T) & (t <= (k + 1) * T + 1e-9 * T)


def cycle_amplitudes(res, frequency: float, name: str = "tail_z") -> list[float]:
    """Half the peak-to-peak of series ``name`` in every full drive cycle of the run."""
    t, z = np.asarray(res.series.get("time", [])), np.asarray(res.series.get(name, []))
    if len(t) < 2:
        return []
    T = 1.0 / frequency
    out = []
    for k in range(_full_cycles(t, T)):
        win = _cycle_window(t, T, k)
        if win.sum() >= 2:
            out.append(float(0.5 * (z[win].max() - z[win].min())))
    return out


def last_cycle_change(frequency_key: str = "frequency") -> Measure:
    """Relative change of the tail amplitude from the last-but-one full cycle to the last."""
    def measure(res, params):
        f = float(res.params.get(frequency_key, params.get(frequency_key)))
        a = cycle_amplitudes(res, f)
        return abs(a[-1] - a[-2]) / abs(a[-1]) if len(a) >= 2 and a[-1] else None
    return measure


class _DriveCycle(NamedTuple):
    """The last full drive cycle of a run: the whole series' ``time``, ``tail_z`` turned
    to the side the drive's positive half-wave bends it (``q``) and the drive
    ``voltage_a - voltage_b``; the ``period``, the cycle's ``start`` and its samples
    (``window``); ``peak``, the index of the cycle's largest ``q``."""

    t: np.ndarray
    q: np.ndarray
    drive: np.ndarray
    period: float
    start: float
    window: np.ndarray
    peak: int


def _last_drive_cycle(res) -> _DriveCycle | None:
    """The run's last full drive cycle, or None where it has none."""
    from models.robotic_fish import POSITIVE_DRIVE_SIDE

    f = float(res.params.get("frequency"))
    t, z = np.asarray(res.series.get("time", [])), np.asarray(res.series.get("tail_z", []))
    if len(t) < 3:
        return None
    T = 1.0 / f
    k = _full_cycles(t, T) - 1
    win = _cycle_window(t, T, k)
    if k < 0 or win.sum() < 3:
        return None
    drive = (np.asarray(res.series.get("voltage_a", np.zeros_like(t)))
             - np.asarray(res.series.get("voltage_b", np.zeros_like(t))))
    q = POSITIVE_DRIVE_SIDE * z
    peak = int(np.flatnonzero(win)[np.argmax(q[win])])
    return _DriveCycle(t, q, drive, T, k * T, win, peak)


def _peak(t, q, i: int) -> tuple[float, float]:
    """Time and value of the parabola through the samples i-1, i, i+1 at its vertex
    (the sample itself at either end of the series)."""
    if i <= 0 or i >= len(t) - 1:
        return float(t[i]), float(q[i])
    (t0, t1, t2), (q0, q1, q2) = t[i - 1:i + 2], q[i - 1:i + 2]
    # Lagrange parabola's derivative set to zero (unequal steps allowed)
    d01, d12 = (q1 - q0) / (t1 - t0), (q2 - q1) / (t2 - t1)
    curv = (d12 - d01) / (t2 - t0)
    if curv >= 0:
        return float(t1), float(q1)
    tv = 0.5 * (t0 + t1) - d01 / (2 * curv)
    tv = min(max(tv, t0), t2)
    return float(tv), float(q0 + d01 * (tv - t0) + curv * (tv - t0) * (tv - t1))


def peak_phase_time(res, params) -> float | None:
    """Time after the start of the last full drive cycle at which the tail is furthest
    toward the side the drive's positive half-wave bends it (reading 'times from the
    drive's cycle start' of the paper's 'time of maximum deformation'); the vertex of the
    parabola through the largest sample and its neighbours."""
    c = _last_drive_cycle(res)
    return None if c is None else _peak(c.t, c.q, c.peak)[0] - c.start


def rise_time(res, params) -> float | None:
    """Time the tail takes in the last full drive cycle from its rest position (z = 0,
    crossed toward the drive's positive side) to its largest excursion on that side
    (reading 'times from the tail's rest position' of the paper's quarter cycle)."""
    c = _last_drive_cycle(res)
    if c is None:
        return None
    t, q = c.t, c.q
    j = c.peak
    while j > 0 and q[j - 1] > 0:
        j -= 1
    if j == 0:
        return None  # the tail never crossed its rest position before the excursion
    crossing = t[j - 1] + (0 - q[j - 1]) / (q[j] - q[j - 1]) * (t[j] - t[j - 1])
    return _peak(t, q, c.peak)[0] - float(crossing)


def drive_lag(res, params) -> float | None:
    """Phase (degrees, 0-360) by which the fundamental of the tail's excursion toward the
    drive's positive side lags the drive's fundamental over the last full cycle: 0 for a
    tail that follows the drive quasi-statically."""
    c = _last_drive_cycle(res)
    if c is None:
        return None
    t, win, w = c.t[c.window], c.window, 2 * np.pi / c.period

    def phase(y):
        return np.arctan2(np.trapezoid(y[win] * np.cos(w * t), t),
                          np.trapezoid(y[win] * np.sin(w * t), t))

    return float(np.degrees(phase(c.drive) - phase(c.q)) % 360.0)


# ------------------------------------------------------------------ rows
@dataclass(frozen=True)
class Row:
    """One number a paper states, and how the project's like-for-like value is found.

    ``paper`` maps a source (``experiment``, ``simulation``) to its value in
    ``unit``; ``scale`` converts the SI measure to ``unit``.  ``goal(value)``
    (in ``unit``) says whether the project's value meets ``goal_text``; rows
    without a goal only report.  ``evidence`` names further measures of the
    same case that show whether the value is converged (e.g. the change over
    the last cycle) and ``rungs`` the cases that repeat it with a finer mesh
    or time step.
    """

    key: str
    label: str
    case: str
    measure: Measure
    unit: str
    scale: float
    paper: dict[str, float | str]
    where: str
    conditions: str
    goal_text: str = ""
    goal: Callable[[float], bool] | None = None
    compare: str = "experiment"  # which paper value the difference is taken against
    evidence: dict[str, Measure] = field(default_factory=dict)
    rungs: tuple[str, ...] = ()


def within(ref: float, rel: float) -> Callable[[float], bool]:
    return lambda v: abs(v - ref) <= rel * abs(ref)


def between(lo: float, hi: float) -> Callable[[float], bool]:
    return lambda v: lo <= v <= hi


# -- Zhao et al. 2014 --------------------------------------------------------
# Drive -500..+1500 V on the two MFCs in antiphase (Sec. 2.2, 2.3); head clamped
# (Sec. 2.3); FC-3283 tank 590 x 133 x 440 mm, open top (Sec. 2.4, Fig. 8).  The
# waveform of the displacement sweep (Fig. 15) is not stated: the force sweep
# (Fig. 12) is square, the drive example (Fig. 5) a sine, so both are run.  W:
# the paper's Table 1 value (0.0533 mm) and the scene's default (0.5 mm, the
# data sheet's free strain; docs/scenes/robotic_fish.md) are both run.
_FISH_QUICK = {"dim": 2, "fluid": False, "cycles": 1.5, "ramp_cycles": 0.5, "body_h": 0.004,
               "steps_per_cycle": 24, "max_dt": 0.05}
# the square wave's switching in vacuum needs the finer step
_FISH_QUICK_SQUARE = {**_FISH_QUICK, "steps_per_cycle": 48}
# the ideal square jump (2000 V within a step) stops Newton at the first switch at 40 and
# 200 steps per cycle: the switch swings over 5 ms (a regularisation; the paper's
# amplifier slews faster), and the steps around it are halved
_SQUARE = {"waveform": "square", "switch_time": 0.005, "max_halvings": 4}
_FISH_3D = {"dim": 3, "cycles": 6, "ramp_cycles": 1, "steps_per_cycle": 40, "max_dt": 0.025}
_FISH_2D = {"dim": 2, "cycles": 6, "ramp_cycles": 1, "steps_per_cycle": 40, "max_dt": 0.025}
# the 2D cases were run with the displacement form, the scene's default until the
# Hu-Washizu form measured faster (docs/scenes/robotic_fish.md); they keep it
_FISH_2D_DISPLACEMENT = {**_FISH_2D, "solid_form": "displacement"}
#: the force sweep's frequencies run beside 1 Hz (Fig. 12 spans 1-25 Hz; the paper's
#: text singles out 10-18 Hz, where its simulation and experiment differ most)
FISH_THRUST_FREQUENCIES = (5.0, 10.0, 15.0, 20.0, 25.0)
#: the force sweep's runs repeated over 24 cycles (their six-cycle runs' tails still
#: changed by more than 1 % over the last cycle)
FISH_THRUST_RUNGS = (15.0, 20.0)

FISH_CASES = (
    Case("fish_1hz_sine_3d", "robotic_fish", {**_FISH_3D, "frequency": 1.0, "waveform": "sine"},
         _FISH_QUICK, "3D, 1 Hz, sine drive, W = 0.5 mm"),
    Case("fish_1hz_square_3d", "robotic_fish",
         {**_FISH_3D, "frequency": 1.0, **_SQUARE}, _FISH_QUICK_SQUARE,
         "3D, 1 Hz, square drive (the force sweep's waveform) swinging over 5 ms, W = 0.5 mm"),
    Case("fish_1hz_sine_3d_paper_W", "robotic_fish",
         {**_FISH_3D, "frequency": 1.0, "waveform": "sine", "electrode_distance": 5.33e-5},
         _FISH_QUICK, "3D, 1 Hz, sine drive, the paper's W = 0.0533 mm (Table 1, Eq. 5)"),
    Case("fish_3hz_sine_3d", "robotic_fish", {**_FISH_3D, "frequency": 3.0, "waveform": "sine"},
         {**_FISH_QUICK, "frequency": 3.0}, "3D, 3 Hz, sine drive (Fig. 5, Fig. 14)"),
    Case("fish_1hz_sine_3d_dt80", "robotic_fish",
         {**_FISH_3D, "frequency": 1.0, "waveform": "sine", "steps_per_cycle": 80},
         {**_FISH_QUICK, "steps_per_cycle": 48},
         "the time-step rung of fish_1hz_sine_3d: 80 steps per cycle"),
    Case("fish_1hz_sine_2d", "robotic_fish",
         {**_FISH_2D_DISPLACEMENT, "frequency": 1.0, "waveform": "sine"}, _FISH_QUICK,
         "2D section, 1 Hz, sine drive, W = 0.5 mm"),
    Case("fish_1hz_sine_2d_paper_W", "robotic_fish",
         {**_FISH_2D_DISPLACEMENT, "frequency": 1.0, "waveform": "sine",
          "electrode_distance": 5.33e-5}, _FISH_QUICK,
         "2D section, 1 Hz, sine drive, the paper's W = 0.0533 mm"),
    Case("fish_1hz_square_2d", "robotic_fish",
         {**_FISH_2D_DISPLACEMENT, "frequency": 1.0, **_SQUARE}, _FISH_QUICK_SQUARE,
         "2D section, 1 Hz, square drive swinging over 5 ms, W = 0.5 mm"),
    Case("fish_1hz_sine_2d_hu_washizu", "robotic_fish",
         {**_FISH_2D, "frequency": 1.0, "waveform": "sine"}, _FISH_QUICK,
         "2D section, 1 Hz, sine drive, W = 0.5 mm, the Hu-Washizu form (the default)"),
    Case("fish_1hz_sine_2d_hu_washizu_dt80", "robotic_fish",
         {**_FISH_2D, "frequency": 1.0, "waveform": "sine", "steps_per_cycle": 80},
         {**_FISH_QUICK, "steps_per_cycle": 48},
         "the time-step rung of fish_1hz_sine_2d_hu_washizu: 80 steps per cycle"),
    Case("fish_1hz_sine_2d_hu_washizu_level1", "robotic_fish",
         {**_FISH_2D, "frequency": 1.0, "waveform": "sine", "level": 1}, _FISH_QUICK,
         "the mesh rung of fish_1hz_sine_2d_hu_washizu: every element size halved"),
    Case("fish_1hz_sine_3d_low_field", "robotic_fish",
         {**_FISH_3D, "frequency": 1.0, "waveform": "sine", "field_regime": "low"},
         _FISH_QUICK, "3D, 1 Hz, sine drive, Table 1's low-field piezo coefficients"),
    Case("fish_1hz_sine_2d_low_field", "robotic_fish",
         {**_FISH_2D, "frequency": 1.0, "waveform": "sine", "field_regime": "low"},
         _FISH_QUICK, "2D section, 1 Hz, sine drive, Table 1's low-field piezo "
         "coefficients (the paper lists a low- and a high-field pair and does not say which "
         "it drove with; the default is the high-field pair)"),
    Case("fish_1hz_square_2d_hu_washizu", "robotic_fish",
         {**_FISH_2D, "frequency": 1.0, **_SQUARE}, _FISH_QUICK_SQUARE,
         "2D section, 1 Hz, square drive swinging over 5 ms, the Hu-Washizu form (the default)"),
    # the force sweep's square drive (Fig. 12) over its range; the quick versions are all
    # the 1 Hz case's quick run (a test of the study, shared: see the store's same_run_as)
    *(Case(f"fish_thrust_square_{f:g}hz_2d", "robotic_fish",
           {**_FISH_2D, "frequency": f, **_SQUARE}, {**_FISH_QUICK_SQUARE, "frequency": 1.0},
           f"2D section, {f:g} Hz, square drive swinging over 5 ms (the force sweep's, "
           "Fig. 12), the Hu-Washizu form")
      for f in FISH_THRUST_FREQUENCIES),
    *(Case(f"fish_thrust_square_{f:g}hz_2d_cycles24", "robotic_fish",
           {**_FISH_2D, "frequency": f, **_SQUARE, "cycles": 24},
           {**_FISH_QUICK_SQUARE, "frequency": 1.0},
           f"the cycles rung of fish_thrust_square_{f:g}hz_2d: 24 cycles instead of 6 (over "
           "its last cycle the tail still changed by more than 1 %)")
      for f in FISH_THRUST_RUNGS),
)

_TAIL_1HZ = {"experiment": 24.7, "simulation": 34.0}
_TAIL_WHERE = "Sec. 3.2, text on Fig. 15 (the largest of the 1-25 Hz sweep)"
_TAIL_COND = "head fixed, FC-3283, -500..+1500 V at 1 Hz; 3D prototype (float on top)"
_STEADY = {"last_cycle_change": last_cycle_change()}
_THRUST_WHERE = ("Sec. 3.1, Fig. 12 (curves only; the text: no proportion to the frequency, "
                 "simulation and experiment far apart at 10-18 Hz)")
_THRUST_COND = ("head fixed, FC-3283, square -500..+1500 V at {f:g} Hz, the mean of the last "
                "cycle (Eq. 13); here the 2D section")
_WITH_LARGEST = {"last_cycle_change": last_cycle_change(), "largest_tail_m": largest("tail_z")}

FISH_ROWS = (
    Row("tail_1hz_sine_3d", "tail-end amplitude at 1 Hz, sine", "fish_1hz_sine_3d",
        quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ, _TAIL_WHERE, _TAIL_COND,
        "within 20 % of the experiment", within(24.7, 0.2), evidence=_STEADY,
        rungs=("fish_1hz_sine_3d_dt80",)),
    Row("tail_1hz_square_3d", "tail-end amplitude at 1 Hz, square", "fish_1hz_square_3d",
        quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ, _TAIL_WHERE, _TAIL_COND,
        "within 20 % of the experiment", within(24.7, 0.2), evidence=_WITH_LARGEST),
    Row("tail_1hz_sine_3d_paper_W", "tail-end amplitude at 1 Hz, sine, W = 0.0533 mm",
        "fish_1hz_sine_3d_paper_W", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ,
        _TAIL_WHERE, _TAIL_COND, "within 20 % of the experiment", within(24.7, 0.2),
        evidence=_WITH_LARGEST),
    Row("tail_3hz_sine_3d", "tail-end amplitude at 3 Hz, sine", "fish_3hz_sine_3d",
        quantity("tail_amplitude"), "mm", 1e3, {},
        "Sec. 3.2, Fig. 14 (no value in the text: reported beside 1 Hz)",
        "head fixed, FC-3283, -500..+1500 V at 3 Hz", evidence=_STEADY),
    Row("peak_time_3hz_sine_3d", "time of the largest deformation in a cycle, 3 Hz",
        "fish_3hz_sine_3d", peak_phase_time, "s", 1.0, {"simulation": 0.0845},
        "Sec. 3.2, text on Fig. 14", "3 Hz; reading: times from the start of the drive "
        "cycle, the deformation the drive's positive half-wave makes",
        compare="simulation", evidence={"drive_lag_deg": drive_lag}),
    Row("rise_time_3hz_sine_3d", "time of the largest deformation in a cycle, 3 Hz, "
        "from the tail's rest position", "fish_3hz_sine_3d", rise_time, "s", 1.0,
        {"simulation": 0.0845}, "Sec. 3.2, text on Fig. 14 ('a quarter of one cycle')",
        "3 Hz; reading: times from the tail's passage through its rest position",
        compare="simulation", evidence={"drive_lag_deg": drive_lag}),
    Row("tail_1hz_sine_2d", "tail-end amplitude at 1 Hz, sine (2D section)",
        "fish_1hz_sine_2d", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ, _TAIL_WHERE,
        _TAIL_COND + "; here the 2D section", evidence=_STEADY),
    Row("tail_1hz_sine_2d_paper_W", "tail-end amplitude at 1 Hz, sine, W = 0.0533 mm (2D)",
        "fish_1hz_sine_2d_paper_W", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ,
        _TAIL_WHERE, _TAIL_COND + "; here the 2D section", evidence=_WITH_LARGEST),
    Row("tail_1hz_square_2d", "tail-end amplitude at 1 Hz, square (2D section)",
        "fish_1hz_square_2d", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ, _TAIL_WHERE,
        _TAIL_COND + "; here the 2D section", evidence=_WITH_LARGEST),
    Row("tail_1hz_sine_2d_hu_washizu", "tail-end amplitude at 1 Hz, sine (2D, Hu-Washizu)",
        "fish_1hz_sine_2d_hu_washizu", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ,
        _TAIL_WHERE, _TAIL_COND + "; here the 2D section", evidence=_STEADY,
        rungs=("fish_1hz_sine_2d_hu_washizu_dt80", "fish_1hz_sine_2d_hu_washizu_level1")),
    Row("tail_1hz_sine_3d_low_field", "tail-end amplitude at 1 Hz, sine, low-field "
        "coefficients", "fish_1hz_sine_3d_low_field", quantity("tail_amplitude"), "mm", 1e3,
        _TAIL_1HZ, _TAIL_WHERE, _TAIL_COND + "; d33 / d31 = 400 / -170 pm/V (Table 1)",
        "within 20 % of the experiment", within(24.7, 0.2), evidence=_STEADY),
    Row("tail_1hz_sine_2d_low_field", "tail-end amplitude at 1 Hz, sine (2D, low-field "
        "coefficients)", "fish_1hz_sine_2d_low_field", quantity("tail_amplitude"), "mm", 1e3,
        _TAIL_1HZ, _TAIL_WHERE, _TAIL_COND + "; here the 2D section, d33 / d31 = 400 / -170 "
        "pm/V", evidence=_STEADY),
    Row("tail_1hz_square_2d_hu_washizu", "tail-end amplitude at 1 Hz, square (2D, Hu-Washizu)",
        "fish_1hz_square_2d_hu_washizu", quantity("tail_amplitude"), "mm", 1e3, _TAIL_1HZ,
        _TAIL_WHERE, _TAIL_COND + "; here the 2D section", evidence=_WITH_LARGEST),
    *(Row(f"thrust_square_{f:g}hz_2d", f"mean propulsive force at {f:g} Hz, square (2D)", case,
          quantity("thrust_mean"), "mN", 1e3, {}, _THRUST_WHERE, _THRUST_COND.format(f=f),
          evidence={**_STEADY, "tail_amplitude_m": quantity("tail_amplitude")},
          rungs=(f"{case}_cycles24",) if f in FISH_THRUST_RUNGS else ())
      for f, case in ((1.0, "fish_1hz_square_2d_hu_washizu"),
                      *((f, f"fish_thrust_square_{f:g}hz_2d") for f in FISH_THRUST_FREQUENCIES))),
)

# -- Sayahkarajy & Witte 2024 -----------------------------------------------------
# Drive 0.9 Hz (Sec. 3.1); steady swimming 28 mm/s between t = 15 and 25 s (Sec.
# 3.1, Fig. 9); the simulation imposes the measured speed as inflow, runs 11 cycles
# and discards 5 (Sec. 2.5, 3.2); shallow channel 200 mm wide, 60 mm deep (Sec. 2.2).
_EEL_QUICK = {"cycles": 0.25, "steps_per_cycle": 48, "body_h": 0.005, "far_h": 0.04,
              "tank_length": 0.7, "head_distance": 0.1, "ramp_cycles": 1.0,
              "rise_fraction": 0.25}

# the coarse mesh the eel's sweeps screen on (docs/scenes/soft_eel.md), imposed 28 mm/s,
# enough cycles for a decomposition over the last two
_EEL_SCREEN = {"mode": "imposed", "swim_speed": 0.028, "frequency": 0.9, "cycles": 4,
               "discard_cycles": 2, "body_h": 0.005, "far_h": 0.04, "tank_length": 0.7,
               "head_distance": 0.1, "steps_per_cycle": 40}

#: the steps per cycle of the self-propelled case's time-step rungs (the default: 240)
EEL_STEP_RUNGS = (60, 120)


def _step_rung(n: int) -> str:
    return f"eel_self_propelled_09hz_spc{n}"


_EEL_STEP_RUNGS = tuple(_step_rung(n) for n in EEL_STEP_RUNGS)

#: the muscle forces (N) of the sensitivity study of the body wave to the fluid's share
#: of the load (Sec. 2.3: in the robot the backbone's springiness is negligible)
EEL_FORCE_LADDER = (10.0, 2.5)


def _force_name(f: float) -> str:
    return f"{f:g}".replace(".", "_")


# the screening cases' coarse versions: those of the paper's cases where the reading is
# the same (one run shared by --quick), the reading's own run where it differs
_EEL_SCREEN_QUICK = {**_EEL_QUICK, "discard_cycles": 5}
_EEL_READING_QUICK = {**_EEL_SCREEN_QUICK, "cycles": 0.125}

_EEL_IMPOSED = {"mode": "imposed", "swim_speed": 0.028, "frequency": 0.9, "cycles": 11,
                "discard_cycles": 5}

EEL_CASES = (
    Case("eel_self_propelled_09hz", "soft_eel", {"mode": "self_propelled", "frequency": 0.9},
         _EEL_QUICK, "self-propelled, 0.9 Hz, 11 cycles, muscle-length calibration; the "
         "default run (240 steps per cycle, 39 min on one thread), from its stored "
         "decomposition", stored="figures/eel_modes/modes.json"),
    Case("eel_imposed_paper", "soft_eel", _EEL_IMPOSED, _EEL_QUICK,
         "the paper's simulation: inflow 28 mm/s imposed, 11 cycles, 5 discarded"),
    # its stored run took 60 steps per cycle (18.5 ms), the default until the self-propelled
    # run's time-step ladder 60-120-240 (docs/scenes/soft_eel.md, 'The time step')
    Case("eel_imposed_paper_stroke", "soft_eel",
         {**_EEL_IMPOSED, "calibration": "stroke", "steps_per_cycle": 60},
         _EEL_QUICK, "as eel_imposed_paper, the other reading of the calibration (Sec. 2.3): "
         "the stroke lambda L_n from rest; 60 steps per cycle"),
    *(Case(_step_rung(n), "soft_eel",
           {"mode": "self_propelled", "frequency": 0.9, "steps_per_cycle": n}, _EEL_QUICK,
           f"as eel_self_propelled_09hz at {n} steps per cycle ({1e3 / (0.9 * n):.1f} ms): "
           "a time-step rung, from its stored decomposition",
           stored=f"figures/eel_modes_spc{n}/modes.json") for n in EEL_STEP_RUNGS),
    Case("eel_screen_coarse", "soft_eel", _EEL_SCREEN, _EEL_SCREEN_QUICK,
         "screening the body wave: imposed 28 mm/s on the coarse mesh (5 mm / 40 mm, "
         "40 steps per cycle), 4 cycles, 2 discarded; the scene's defaults otherwise"),
    Case("eel_screen_coarse_stroke", "soft_eel", {**_EEL_SCREEN, "calibration": "stroke"},
         _EEL_SCREEN_QUICK, "as eel_screen_coarse, the stroke reading of the calibration "
         "(Sec. 2.3; 11 times softer)"),
    Case("eel_screen_coarse_lag3", "soft_eel", {**_EEL_SCREEN, "segment_lag": 1 / 3},
         _EEL_READING_QUICK, "as eel_screen_coarse, the other reading of Fig. 5 that switches only "
         "at T/6 instants: segment i+1 follows segment i by T/3 (an excitation wave of "
         "half the body)"),
    *(Case(f"eel_screen_coarse_force{_force_name(f)}", "soft_eel",
           {**_EEL_SCREEN, "muscle_force": f}, _EEL_READING_QUICK,
           f"as eel_screen_coarse, muscles of {f:g} N (E follows through the calibration, "
           "the same static shape, Sec. 2.3): the fluid's share of the load grows")
      for f in EEL_FORCE_LADDER),
    Case("eel_screen_coarse_rigid_motion", "soft_eel",
         {**_EEL_SCREEN, "support": "rigid_motion", "remesh_below": 0.5}, _EEL_READING_QUICK,
         "as eel_screen_coarse, held as the paper holds it (Sec. 2.4, rigid motion "
         "suppression: the robot's mean displacement and mean rotation about its centroid "
         "are zero) instead of by the head connector's clamped front face; remeshing below "
         "det F 0.5 (the free head shears the water's cells at its front face to 0.65-0.8, "
         "and at the default 0.8 the run remeshed every second step from t = 1.1 s)"),
    Case("eel_screen_coarse_rigid_motion_08hz", "soft_eel",
         {**_EEL_SCREEN, "support": "rigid_motion", "remesh_below": 0.5, "frequency": 0.8},
         {**_EEL_READING_QUICK, "frequency": 0.9},  # quick: the 0.9 Hz case's run, shared
         "as eel_screen_coarse_rigid_motion at 0.8 Hz: a diagnosis (the "
         "free body's run at 0.9 Hz resonates at the square drive's fifth harmonic, 4.5 Hz; "
         "here that harmonic is at 4.0 Hz)"),
)

_EEL_SCREENS = [c for c in EEL_CASES if c.name.startswith("eel_screen")]
_WAVE_WHERE = "Sec. 3.2, text on Fig. 16 (markers A1-A7 from modes 2-3)"
#: the excitation's own wavelength beside the body's
_DRIVE = {"drive": drive_wavelength_ratio,
          "kinematic_free": kinematic_wavelength_ratio("free"),
          "kinematic_clamped": kinematic_wavelength_ratio("clamped")}
_SCREEN = {"fluid_modes": quantity("wavelength_ratio_fluid"), **_DRIVE,
           "tail_amplitude_m": quantity("tail_amplitude"),
           "forward_force_N": quantity("mean_axial_force"), "largest_tail_m": largest("y_tail"),
           "last_cycle": last_cycle_wavelength, "marker_phase": marker_phase_wavelength,
           "youngs_modulus_Pa": quantity("youngs_modulus")}
EEL_ROWS = (
    Row("swim_speed_09hz", "swimming speed at 0.9 Hz", "eel_self_propelled_09hz",
        quantity("swim_speed"), "mm/s", 1e3, {"experiment": 28.0},
        "Sec. 3.1, text on Fig. 9", "steady phase t = 15-25 s, 0.9 Hz",
        "within 25 % of the experiment", within(28.0, 0.25),
        evidence={"last_change": quantity("swim_speed_change"),
                  "spread": quantity("swim_speed_spread"),
                  "slip_ratio": slip_ratio, "experiment_slip_ratio": experiment_slip_ratio,
                  "speed_at_0.63_m_s": speed_at_wavelength(0.63)},
        rungs=_EEL_STEP_RUNGS),
    Row("wavelength_imposed", "wavelength / body length, midline modes", "eel_imposed_paper",
        quantity("wavelength_ratio"), "", 1.0, {"experiment": 0.63}, _WAVE_WHERE,
        "imposed 28 mm/s, cycles 6-11, modes 2-3", "within 0.5-0.8 (anguilliform band)",
        between(0.5, 0.8), evidence=_DRIVE),
    Row("wavelength_fluid_imposed", "wavelength / body length, fluid-field modes (the paper's)",
        "eel_imposed_paper", quantity("wavelength_ratio_fluid"), "", 1.0, {"experiment": 0.63},
        _WAVE_WHERE + "; SVD of the fluid's lateral velocity (Sec. 2.5)",
        "imposed 28 mm/s, cycles 6-11, modes 2-3", "within 0.5-0.8 (anguilliform band)",
        between(0.5, 0.8), evidence=_DRIVE),
    Row("wavelength_with_tail_imposed", "the same wavelength / (body + tail)",
        "eel_imposed_paper", over_body_and_tail("wavelength_ratio_fluid"), "", 1.0,
        {"experiment": 0.49}, _WAVE_WHERE + "; the body's wavelength over the longer length",
        "imposed 28 mm/s, cycles 6-11, modes 2-3, fluid-field modes",
        evidence={"midline_modes": over_body_and_tail("wavelength_ratio"),
                  "fit_with_tail_marker": quantity("wavelength_ratio_with_tail")}),
    Row("wavelength_imposed_stroke", "wavelength / body length, stroke calibration",
        "eel_imposed_paper_stroke", quantity("wavelength_ratio"), "", 1.0,
        {"experiment": 0.63}, _WAVE_WHERE, "as above, the stroke reading of Sec. 2.3",
        "within 0.5-0.8 (anguilliform band)", between(0.5, 0.8), evidence=_DRIVE),
    Row("wavelength_self_propelled", "wavelength / body length, self-propelled",
        "eel_self_propelled_09hz", quantity("wavelength_ratio"), "", 1.0,
        {"experiment": 0.63}, _WAVE_WHERE, "self-propelled at 0.9 Hz",
        "within 0.5-0.8 (anguilliform band)", between(0.5, 0.8), evidence=_DRIVE,
        rungs=_EEL_STEP_RUNGS),
    *(Row(f"wavelength_{c.name.removeprefix('eel_')}",
          f"wavelength / body length, coarse screen, {label}", c.name,
          quantity("wavelength_ratio"), "", 1.0, {"experiment": 0.63}, _WAVE_WHERE,
          "imposed 28 mm/s, coarse mesh, cycles 3-4, modes 2-3", evidence=_SCREEN)
      for c, label in zip(_EEL_SCREENS, ("defaults", "stroke calibration", "lag T/3",
                                         *(f"{f:g} N muscles" for f in EEL_FORCE_LADDER),
                                         "rigid motion suppression",
                                         "rigid motion suppression, 0.8 Hz"),
                          strict=True)),
)

# -- Maruthavanan et al. 2021 ---------------------------------------------------------
# 3D, fixed at the first chamber's left and top faces (Sec. 2.5, App. A); a stationary
# gravity step, then 0 -> 50 kPa at the inlet over the ramp (App. A); the slow ramp
# with gravity (Sec. 3, App. B, Fig. A1), the fast one without (App. B, Fig. A2).
_PN_QUICK = {"variant": "chamber2d", "h": 0.001, "h_air": 0.002, "steps": 4}

_GRAVITY_3D = {"variant": "full3d", "model": "fem", "peak_pressure": 0.0, "ramp_time": 0.01,
               "steps": 1}
_GRAVITY_2D = {**_GRAVITY_3D, "variant": "section2d"}
# the ramps' air pressures are the flow's: at least three air cells across the 2 mm channel
# and the inlet tube (one or less at h_air = 3 mm); the silicone at 3 mm, the coarsest its
# 1 mm walls allow (its gravity sag 0.4 % from the 2 mm default's)
_RAMP_3D = {"variant": "full3d", "model": "fsi", "h": 0.003, "h_channel": H_CHANNEL_3_CELLS}
_RAMP_MESH = "; 3 air cells across the channel and the tube (h_channel), silicone at 3 mm"
_FAST_RAMP_3D = {**_RAMP_3D, "ramp_time": 0.1, "steps": 100, "gravity": False}
_FAST_RAMP_2D = {"variant": "section2d", "model": "fsi", "ramp_time": 0.1, "steps": 100,
                 "gravity": False}
_FAST_RAMP_QUICK = {**_PN_QUICK, "h_channel": None, "ramp_time": 0.01}
_CLAMP_ABOUT = {"left_top": "the left face over the whole height and the top face",
                "chamber_left_top": "the first chamber's left face above the base and its top",
                "left": "the left face over the whole height only",
                "chamber_left": "the first chamber's left face above the base only",
                "chamber_sides_top": "the first chamber's left and right walls and its top "
                                     "(App. A: 'the side and top walls')"}

PNEUNET_CASES = (
    Case("pneunet_gravity_3d", "pneunet", _GRAVITY_3D, {**_PN_QUICK, "steps": 1},
         "3D, the stationary gravity step at 0 kPa (FEM: the air carries no load at rest)"),
    Case("pneunet_gravity_3d_sides_top", "pneunet",
         {**_GRAVITY_3D, "clamp": "chamber_sides_top"}, {**_PN_QUICK, "steps": 1},
         "as pneunet_gravity_3d, clamp: " + _CLAMP_ABOUT["chamber_sides_top"]),
    Case("pneunet_gravity_3d_depth10", "pneunet", {**_GRAVITY_3D, "depth": 0.01},
         {**_PN_QUICK, "steps": 1}, "as pneunet_gravity_3d, 10 mm deep (the paper gives no "
         "depth; 15 mm is the Soft Robotics Toolkit's chamber width)"),
    Case("pneunet_gravity_3d_link_full", "pneunet", {**_GRAVITY_3D, "channel_link": "full"},
         {**_PN_QUICK, "steps": 1}, "as pneunet_gravity_3d, the chambers joined across their "
         "gaps by a strip over the whole depth up to the channel roof (the paper and the "
         "Toolkit's text do not say what joins them; the scene's default is the channel tube)"),
    Case("pneunet_gravity_2d_link_full", "pneunet", {**_GRAVITY_2D, "channel_link": "full"},
         {**_PN_QUICK, "steps": 1}, "screening in the 2D section, the chambers joined across "
         "their gaps over the whole depth (bridges as wide as the side walls')"),
    *(Case(f"pneunet_gravity_2d_{k}", "pneunet", {**_GRAVITY_2D, "clamp": k},
           {**_PN_QUICK, "steps": 1}, f"screening in the 2D section, clamp: {about}")
      for k, about in _CLAMP_ABOUT.items()),
    Case("pneunet_ramp1s_3d", "pneunet",
         {**_RAMP_3D, "ramp_time": 1.0, "steps": 100, "solid_form": "hu_washizu",
          "convection_velocity": "extrapolated"},
         {**_PN_QUICK, "h_channel": None, "ramp_time": 0.1, "solid_form": "hu_washizu"},
         "3D FSI, gravity, 0 -> 50 kPa over 1 s in 0.01 s steps" + _RAMP_MESH + "; the "
         "Hu-Washizu solid form, its paper layer's stress a field too (in the displacement "
         "form the gravity step took 26 min for 7 % of the weight, most increments of "
         "1/256 failing), and the momentum convected by the extrapolated velocity (with the "
         "implicit convection the first step was still in sub-steps of 1/8 after 45 min: "
         "docs/scenes/pneunet.md, 'The mixed form in 3D')"),
    Case("pneunet_ramp1s_3d_laminar", "pneunet",
         {**_RAMP_3D, "ramp_time": 1.0, "steps": 100, "solid_form": "hu_washizu",
          "convection_velocity": "extrapolated", "smagorinsky": 0.0},
         {**_PN_QUICK, "h_channel": None, "ramp_time": 0.1, "smagorinsky": 0.0},
         "as pneunet_ramp1s_3d, laminar as the paper's air (App. A): no eddy viscosity "
         "(the scene's default, Smagorinsky C_s = 0.1, dissipates in the unresolved jets): "
         "the rung of the slow ramp's pressure differences"),
    Case("pneunet_ramp01s_3d", "pneunet", _FAST_RAMP_3D, _FAST_RAMP_QUICK,
         "3D FSI, no gravity, 0 -> 50 kPa over 0.1 s" + _RAMP_MESH),
    Case("pneunet_ramp01s_3d_extrapolated", "pneunet",
         {**_FAST_RAMP_3D, "convection_velocity": "extrapolated"}, _FAST_RAMP_QUICK,
         "as pneunet_ramp01s_3d with the momentum convected by the velocity extrapolated "
         "from the last two levels (an Oseen step, linear in the velocity): the time "
         "linearisation's rung, which takes the jets in whole 1 ms steps"),
    Case("pneunet_ramp01s_3d_coarse_air", "pneunet",
         {k: v for k, v in _FAST_RAMP_3D.items() if k != "h_channel"},
         _FAST_RAMP_QUICK, "as pneunet_ramp01s_3d on the coarser air mesh (h_air = h, one "
         "air cell or less across the channel and the tube): the mesh rung of its pressures"),
    Case("pneunet_ramp01s_2d", "pneunet", _FAST_RAMP_2D, _FAST_RAMP_QUICK,
         "screening in the 2D section: FSI, no gravity, 0 -> 50 kPa over 0.1 s, recorded "
         "every 1 ms as in 3D"),
    Case("pneunet_ramp01s_2d_laminar", "pneunet", {**_FAST_RAMP_2D, "smagorinsky": 0.0},
         {**_FAST_RAMP_QUICK, "smagorinsky": 0.0},
         "as pneunet_ramp01s_2d, laminar as the paper's air (App. A: 'incompressible and "
         "laminar flow'): no eddy viscosity (the scene's default, Smagorinsky C_s = 0.1, is "
         "for the channel's jets the mesh does not resolve)"),
    Case("pneunet_ramp01s_2d_laminar_extrapolated", "pneunet",
         {**_FAST_RAMP_2D, "smagorinsky": 0.0, "convection_velocity": "extrapolated"},
         {**_FAST_RAMP_QUICK, "smagorinsky": 0.0, "convection_velocity": "extrapolated"},
         "as pneunet_ramp01s_2d_laminar with the momentum convected by the extrapolated "
         "velocity (an Oseen step): whether the laminar section's failure is the implicit "
         "convection's"),
)

_GRAVITY = "3D, 0 kPa after the stationary gravity step, right-most tip; FSI and FEM alike"


def _gravity_rows(case: str, label: str, conditions: str, judged: bool) -> tuple[Row, ...]:
    """The tip's x and y under gravity on ``case`` (the goal only where ``judged``)."""
    rows = []
    for axis, ref in (("x", -46.0), ("y", -80.0)):
        rows.append(Row(f"tip_d{axis}_{case.removeprefix('pneunet_')}", f"tip {axis} {label}",
                        case, quantity(f"tip_d{axis}_gravity"), "mm", 1e3,
                        {"simulation": ref}, "Sec. 3.1, text on Fig. 5", conditions,
                        "within 10 %" if judged else "", within(ref, 0.1) if judged else None,
                        compare="simulation",
                        evidence={"top_corner": quantity(f"tip_top_d{axis}_gravity")}))
    return tuple(rows)


def _fast_ramp_rows(case: str, suffix: str, label: str, conditions: str, judged: bool,
                    rungs: tuple[str, ...] = ()) -> tuple[Row, ...]:
    """The fast ramp's three numbers (App. B, Fig. A2, A3) on ``case``: the dP_ave maximum
    (with the mesh ``rungs``), the last chamber's lead in inflating, the dP_first
    minimum's sign; keys ``..._ramp01s`` + ``suffix``, the goals only where ``judged``."""
    def goal(text, test):
        return (text, test) if judged else ("", None)

    return (
        Row(f"dP_ave_max_ramp01s{suffix}", "dP_ave maximum" + label, case,
            over_run("dP_ave", "max"), "Pa", 1.0, {"simulation": 1500.0},
            "App. B, text on Fig. A2 (at the start)", conditions,
            *goal("within 30 %", within(1500.0, 0.3)), compare="simulation",
            evidence={"at_time_s": time_of_max("dP_ave"),
                      "median": over_run("dP_ave", "median")}, rungs=rungs),
        Row(f"inflation_lead_ramp01s{suffix}", "last chamber's lead in inflating over the "
            "first" + label, case, inflation_lead, "s", 1.0,
            {"simulation": "> 0 (the last chambers inflate first)"}, "App. B, text on Fig. A3",
            conditions + "; the time to half the final volume increase",
            *goal("positive", lambda v: v > 0), compare=""),
        Row(f"dP_first_min_ramp01s{suffix}", "dP_first minimum (sign)" + label, case,
            over_run("dP_first", "min"), "Pa", 1.0, {"simulation": "< 0"},
            "App. B, text on Fig. A2", conditions, *goal("negative", lambda v: v < 0),
            compare=""),
    )


PNEUNET_ROWS = (
    *_gravity_rows("pneunet_gravity_3d", "under gravity", _GRAVITY, True),
    *_gravity_rows("pneunet_gravity_3d_sides_top", "under gravity, side-and-top clamp",
                   _GRAVITY + "; App. A's clamp", True),
    *_gravity_rows("pneunet_gravity_3d_depth10", "under gravity, 10 mm deep",
                   _GRAVITY + "; 10 mm deep", True),
    *_gravity_rows("pneunet_gravity_3d_link_full", "under gravity, chambers joined over the "
                   "whole depth", _GRAVITY + "; full-depth link between chambers", True),
    *_gravity_rows("pneunet_gravity_2d_link_full", "under gravity, 2D section, full-depth link",
                   "the 2D section (screening the link between chambers), 0 kPa", False),
    *(r for k in _CLAMP_ABOUT for r in _gravity_rows(
        f"pneunet_gravity_2d_{k}", f"under gravity, 2D section, clamp {k}",
        "the 2D section (screening the clamp readings), 0 kPa", False)),
    Row("dP_ave_ramp1s", "dP_ave over the ramp (median)", "pneunet_ramp1s_3d",
        over_run("dP_ave", "median"), "Pa", 1.0, {"simulation": "10-20"},
        "App. B, text on Fig. A1", "1 s ramp, gravity", "within 10-50 Pa", between(10, 50),
        compare="", evidence={"max": over_run("dP_ave", "max")},
        rungs=("pneunet_ramp1s_3d_laminar",)),
    Row("dP_last_max_ramp1s", "dP_last maximum", "pneunet_ramp1s_3d",
        over_run("dP_last", "max"), "Pa", 1.0, {"simulation": 50.0},
        "App. B, text on Fig. A1 (at the first steps)", "1 s ramp, gravity",
        compare="simulation", evidence={"at_time_s": time_of_max("dP_last")},
        rungs=("pneunet_ramp1s_3d_laminar",)),
    *_fast_ramp_rows("pneunet_ramp01s_3d", "", "", "0.1 s ramp, no gravity", True,
                     rungs=("pneunet_ramp01s_3d_coarse_air",
                            "pneunet_ramp01s_3d_extrapolated")),
    *_fast_ramp_rows("pneunet_ramp01s_3d_extrapolated", "_3d_extrapolated",
                     ", convection by the extrapolated velocity",
                     "0.1 s ramp, no gravity; convection_velocity=extrapolated", False),
    Row("inflation_lead_ramp1s", "last chamber's lead in inflating over the first",
        "pneunet_ramp1s_3d", inflation_lead, "s", 1.0, {"simulation": "about 0 (uniform)"},
        "Sec. 3 and App. B: 'inflate uniformly'", "1 s ramp, gravity", compare=""),
    *_fast_ramp_rows("pneunet_ramp01s_2d", "_2d", ", 2D section",
                     "0.1 s ramp, no gravity; the 2D section (screening)", False),
    *_fast_ramp_rows("pneunet_ramp01s_2d_laminar", "_2d_laminar", ", 2D section, laminar",
                     "0.1 s ramp, no gravity; the 2D section, no eddy viscosity (screening)",
                     False),
    *_fast_ramp_rows("pneunet_ramp01s_2d_laminar_extrapolated", "_2d_laminar_extrapolated",
                     ", 2D section, laminar, convection by the extrapolated velocity",
                     "0.1 s ramp, no gravity; the 2D section, no eddy viscosity, "
                     "convection_velocity=extrapolated (screening)", False),
)

#: What has been measured about a row's gap, with where the measurements are.
FINDINGS = {
    **dict.fromkeys(
        [r.key for r in PNEUNET_ROWS if r.key.startswith("tip_d")],
        "the measured cause is what joins the chambers across their 2 mm gaps, which the "
        "paper does not give: the default channel tube (4 of the 15 mm depth) leaves the "
        "3D actuator half as stiff per unit weight as a strip over the whole depth "
        "(four-chamber 3D runs), and with that strip (channel_link=full) the 3D tip is at "
        "(-47.8, -78.1) mm; the 2D section, whose roof spans its whole depth, cannot show "
        "it. No reading of the tip point, the clamp, the mesh, the order, the bulk modulus, "
        "the depth, the paper layer or the end walls closes the gap (the best, the "
        "side-and-top clamp, about 15 % of it) (docs/scenes/pneunet.md, 'Validation: the "
        "sag under gravity')"),
    **dict.fromkeys(
        [r.key for r in PNEUNET_ROWS if r.key.startswith("tip_d")
         and r.key.endswith("3d_link_full")],
        "the chambers joined over the whole depth, a reading: neither the paper nor the "
        "Soft Robotics Toolkit's text says what joins them; the default stays the channel "
        "tube until the Toolkit's geometry (its .STEP files) settles it "
        "(docs/scenes/pneunet.md, 'Validation: the sag under gravity')"),
    **dict.fromkeys(
        ["wavelength_imposed", "wavelength_fluid_imposed", "wavelength_with_tail_imposed"],
        "at 240 steps per cycle (60 before) the midline's modes 2-3 give 0.87 (1.10 at "
        "60): modes 2 and 3 carry nearly equal energy (16.0 and 14.3 %; modes 1-5: 64.1, "
        "16.0, 14.3, 3.0, 2.6 %), as on the self-propelled run, and their pair is no single "
        "travelling wave (with the tail marker its fit gives 1.58); modes 1-3 give 1.06, "
        "the fluid-field decomposition (the paper's) 1.11 (1.06 at 60). Also "
        "measured: the modelled body swings at its drive's kinematic wave. A body whose "
        "segments bend exactly as their activations, held free (the paper's rigid motion "
        "suppression; kinematic_free), has a wave of 1.00 body lengths A1-A7 at the T/6 lag "
        "of Fig. 5 and 1.64 at a T/3 lag; the FSI bodies' are 1.06-1.12 (self-propelled: "
        "the wavelength_self_propelled row) and, on the coarse screen, 1.01 and 1.39. "
        "Clamped at the head and "
        "quasi-static the same kinematics would stand (kinematic_clamped 5.9): at 0.9 Hz "
        "the body's and the water's inertia, not the clamp, hold its rigid motion. Neither "
        "Fig. 5 reading has a kinematic wave near 0.63, and the readings screened move the "
        "body away from it (10 N muscles 1.10, 2.5 N 1.31 against 1.01; the stroke "
        "calibration reaches the wall in the ramp; the eel_screen rows). The 0.63 is the "
        "experiment's markers on the simulation's temporal modes (Sec. 2.5, 3.2), and the "
        "paper says its robot's waves do not follow the excitation (Sec. 5): the model's "
        "do (docs/scenes/soft_eel.md, 'Validation: the body wave and the speed')"),
    "swim_speed_09hz": (
        "converging in the time step: 46.4, 37.4 and 36.5 mm/s at 60, 120 and 240 steps "
        "per cycle (the default; the rungs). At 240 the speed holds 35.9-36.5 mm/s at the "
        "ends of cycles 5-11 (spread 0.12 mm/s over cycles 6-11; 0.7 mm/s at 120); at 60 "
        "each cycle's mean force scattered by +-0.03 N and three runs ended at 46-61 mm/s. "
        "The gap follows the wavelength gap: on the body's wave of about 1.06 body lengths "
        "(the wavelength_self_propelled row) the run's slip ratio U / (lambda f) is 0.106, "
        "the experiment's 0.137 on 0.63, and at the run's slip a 0.63 wave would swim "
        "about 22 mm/s (slip_ratio and speed_at_0.63 here take the midline modes 2-3's "
        "0.88, which the time step does not settle). Arithmetic at a constant slip, not a "
        "run: over 0.5-2 Hz the project's slip ranges 0.04-0.54 at nearly the same wave, "
        "and no run with a shorter body wave has been self-propelled; no reading tried "
        "shortens the wave (the wavelength rows)"),
    "wavelength_self_propelled": (
        "the midline's modes 2-3 are not settled by the time step: 1.093, 1.051 and 0.885 "
        "at 60, 120 and 240 steps per cycle (the rungs), as the modes' energies reorder "
        "(modes 1-4: 85.6, 12.8, 0.9, 0.6 % at 60; 74.5, 23.6, 1.7, 0.1 % at 120; 65.4, "
        "16.3, 14.4, 2.8 % at 240, where modes 2 and 3 are nearly equal and their pair is "
        "no single travelling wave: with the tail marker its fit gives 1.62 over body and "
        "tail). Modes 1-3 give 1.07 and 1.06 at 120 and 240, the fluid-field decomposition "
        "(the paper's) 1.108 and 1.116: the body's wave is 1.06-1.12 body lengths, its "
        "drive's kinematic wave (1.00) as on the imposed case (the wavelength_imposed "
        "row's finding; docs/scenes/soft_eel.md, 'The time step')"),
    "wavelength_imposed_stroke": (
        "no full cycle, no wavelength, as on its coarse screen (eel_screen_coarse_stroke, "
        "t = 0.58 s): with the muscles still ramping in, A5 and A6 swing 65 and 85 mm off "
        "the centreline, A6's connector tips reach the channel wall (100 mm), the water's "
        "smallest det F falls to 0.11 between them, and Newton fails at t = 0.617 s"),
    "wavelength_screen_coarse_stroke": (
        "11 times softer (E = 9.8 MPa): at t = 0.556 s, the muscles still ramping in, A5 "
        "and A6 are 65 and 79 mm off the centreline (the coarse default's 6 mm), A6's "
        "connector tips come within about 6 mm of the channel wall and the water's mesh "
        "folds in the gap (degenerate_mesh, t = 0.583 s): no full cycle, no wavelength"),
    "wavelength_screen_coarse_force10": (
        "the water's share of the load four times the default's (E through the calibration, "
        "the same static shape, Sec. 2.3): the wave does not shorten, 1.10 against the coarse "
        "default's 1.01 at nearly the same tail amplitude; a sensitivity study, not a fit: "
        "the default stays 40 N; at 2.5 N (sixteen times the share) the wave grows longer "
        "still, 1.31 (wavelength_screen_coarse_force2_5)"),
    "wavelength_screen_coarse_force2_5": (
        "the water's share sixteen times the default's (E = 6.7 MPa through the "
        "calibration): the wave lengthens again, 1.31 (cycle 4: 1.26, fluid field 1.69) "
        "against 1.10 at 10 N and 1.01 at 40 N, and the tail swings 36 mm against 22-23 mm: "
        "a softer body in more water moves away from 0.63, not toward it. Its wall time "
        "includes 30 min with the run paused for another"),
    "wavelength_screen_coarse_rigid_motion": (
        "the hold is not the cause of the long wave: over the two cycles this run completes, "
        "the markers' own first harmonics (marker_phase) give 1.07 and 0.98 body lengths, "
        "the clamped screen's 1.11 and 1.08 over the same windows (1.04 over its last). The "
        "run fails at t = 2.67 s, before cycles 3-4, because the free body resonates at the "
        "square drive's fifth harmonic (4.5 Hz) in a free-free bending shape: the tail's "
        "4.5 Hz amplitude grows from 5.0 to 33.4 mm from cycle 1 to 2 (the fundamental's "
        "3-5 mm; the clamped tail's 2-4 mm at 4.5 Hz) and the water's lateral force to 1-4 kN "
        "(docs/scenes/soft_eel.md, 'The hold')"),
    "wavelength_screen_coarse_rigid_motion_08hz": (
        "the diagnosis of the 0.9 Hz run's failure: at 0.8 Hz the free body rings at 4.0 "
        "and 4.8 Hz (the fifth and sixth harmonics, tail 18.5 mm each over its last cycle "
        "against 4.6 mm at the drive's frequency) and fails at t = 2.27 s, 1.8 cycles in: "
        "moving the drive's harmonics off 4.5 Hz does not avoid the free-free mode between "
        "them. Over its last cycle the markers' own phases give 0.93 body lengths "
        "(marker_phase)"),
    "wavelength_screen_coarse_lag3": (
        "the other reading of Fig. 5 (drive 0.50): the markers do not show the half-body "
        "wave, 1.39 over cycles 3-4 (1.06 from cycle 4, 1.59 fluid field) against the "
        "default's 1.01; nor would a body bending exactly as driven (kinematic_free 1.64: "
        "three segments per wave, seven markers)"),
    "wavelength_screen_coarse": (
        "8 % below the default mesh's eleven-cycle 1.10: the screen compares readings, not "
        "the paper; its fluid-field modes 2-3 are not the travelling pair on this mesh "
        "and two cycles (fluid_modes < 0: tail to head), so it is read on the midline"),
    "tail_1hz_sine_2d": "2D section: a plate in cylindrical bending of the planform's mean "
                        "height; the 3D cases carry the comparison",
    **dict.fromkeys(
        [r.key for r in FISH_ROWS if r.key.startswith("thrust_square_")],
        "Fig. 12 gives curves only; its text says the force is not proportional to the "
        "frequency. Here it peaks at 5 Hz (609 mN) and is not monotonic above (160, 221, 62 "
        "and 117 mN at 10-25 Hz); six cycles leave the tail's last cycle changing by 3-15 % "
        "above 1 Hz (last_cycle_change). At 20 Hz, 24 cycles (the rung) give 64.9 mN, "
        "+4.3 % from six cycles' 62.2 mN, and a tail of 2.23 mm against 2.84 mm (last "
        "cycle's change 1.1 %): the force settles sooner than the tail. At 15 Hz, 24 cycles "
        "give 214.6 mN, -2.9 % from six cycles' 221.1 mN (cycle means 205-222 mN from the "
        "second cycle on), and a tail of 7.49 mm against 7.77 mm "
        "(docs/scenes/robotic_fish.md, 'The force sweep's square drive')"),
    **dict.fromkeys(
        ["dP_ave_ramp1s", "dP_last_max_ramp1s", "inflation_lead_ramp1s"],
        "in progress, from the run's checkpoint at t = 0.23 s (23 of its 100 steps, every "
        "one whole: 5.5 Newton iterations and 1.09 factorisations per step after the "
        "gravity step's 40 and 3, no failed attempt, 2 265 s on one and two threads; the "
        "Hu-Washizu form with the paper's stress a field, the momentum convected by the "
        "extrapolated velocity: docs/scenes/pneunet.md, 'The mixed form in 3D'): dP_ave "
        "peaks at 162 Pa at 30 ms (P = 1.5 kPa) and falls to 60-90 Pa (median 83 Pa so "
        "far), dP_last peaks at 204 Pa at 30 ms, 4-8 times the paper's 10-20 and 50 Pa; "
        "the inflow 4.5-6.3 m/s. At these speeds the air in the 2 mm tube is laminar "
        "(Re about 800), as the paper models it, where the scene adds the Smagorinsky eddy "
        "viscosity: the candidate cause, to be measured by the laminar rung "
        "(pneunet_ramp1s_3d_laminar, not run). The last chamber's volume has grown "
        "+37.5 % at 0.2 s, the clamped first chamber's +15.3 %"),
    "dP_ave_max_ramp01s": (
        "in progress, from the run's checkpoint at t = 27 ms (27 of its 100 steps, halved "
        "down to 1/16 from the walls' contact at 13.5 ms on): dP_ave rose with the inlet "
        "pressure to 3 816 Pa at 18 ms (P = 9 kPa; 0.24-0.84 P from 1 ms on) and fell to "
        "3 208 Pa at 27 ms, 2.5 times the paper's 1 500 Pa. Its rung with the momentum "
        "convected by the extrapolated velocity (pneunet_ramp01s_3d_extrapolated), which "
        "takes every 1 ms step whole, agrees to 1-2 % up to the contact and is 25 % higher at "
        "27 ms; over the whole ramp it rises again with P to 8 575 Pa (0.17 P) at the ramp's "
        "end (dP_ave_max_ramp01s_3d_extrapolated). The 2D section under the same ramp peaks at "
        "the start as the paper's does, 655 Pa at 4 ms (dP_ave_max_ramp01s_2d): the 3D half's "
        "chambers are fed through the 2 mm inlet tube at 35-40 m/s, the section's through a "
        "slot over its whole depth at 20 m/s at most; what else sets the 3D deficit (the "
        "channel between the chambers, the contact from 13.5 ms) is not separated. The air "
        "mesh matters: one cell across the channel (the rung, pneunet_ramp01s_3d_coarse_air, "
        "the whole ramp) gives +8 % at 8 ms and +31 % at 18 ms (4 990 against 3 820 Pa); "
        "its dP_ave stays at 5.2-5.7 kPa from 20 to 50 ms and rises with the inlet pressure "
        "to its maximum, 9 100 Pa (0.18 P), at the ramp's end, where the paper's has "
        "fallen from its early peak; three cells are not shown to be converged "
        "(docs/scenes/pneunet.md, 'Validation: the fast ramp', 'The convecting velocity')"),
    "dP_first_min_ramp01s": (
        "in progress, from the run's checkpoint at t = 27 ms: dP_first has stayed positive "
        "(186-1 736 Pa), the first chamber's walls below the inlet's pressure, the paper's "
        "above it; so on the extrapolated-convection rung over the whole ramp "
        "(184-4 355 Pa), in the "
        "2D section over the whole ramp (min 17 Pa, dP_first_min_ramp01s_2d), and on the "
        "coarse air mesh over the whole ramp (160-4 660 Pa, rising with P): in "
        "an incompressible air the walls rise above a static "
        "inlet pressure only where a jet's dynamic pressure is recovered, and neither model "
        "shows it"),
    "inflation_lead_ramp01s": (
        "in progress, from the run's checkpoint at t = 27 ms: the first chamber leads for "
        "the first 10 ms (volume +3.9 % against the last's +2.0 % at 5 ms), the two are "
        "level at 11 ms and the last leads from 12 ms on (+31.3 % against +17.7 % at "
        "27 ms), as in the paper; on the extrapolated-convection rung the last leads from "
        "12 ms to the ramp's end (+172 % against +66 % at 100 ms); on the coarse air mesh, "
        "over the whole "
        "ramp, the last leads from 23 ms to the end (+164 % against +61 % at 100 ms)"),
    "dP_ave_max_ramp01s_3d_extrapolated": (
        "the whole ramp, every 1 ms step whole (100 steps, 11.0 Newton iterations and 1.01 "
        "factorisations per step, no failed attempt; 9 561 s over three sessions, one or two "
        "threads): dP_ave rose to 4 118 Pa at 22 ms, held 3 900-4 120 Pa to 39 ms and rose "
        "with the inlet pressure to its maximum at the ramp's end, 8 575 Pa (0.17 P; median "
        "4 615 Pa), the inflow with it to 76 m/s: no early peak, as on the coarse air mesh "
        "(9 100 Pa at the end, +6 %). Against the implicit convection (pneunet_ramp01s_3d, "
        "its first 27 ms): 1-2 % apart up to the walls' contact at 13.5 ms, +25 % at 27 ms, "
        "+7.9 % in the maximum over the 27 ms (4 118 against 3 816 Pa): in the contact phase "
        "its pressures are not converged in time at 1 ms (docs/scenes/pneunet.md, 'The "
        "convecting velocity')"),
    "dP_first_min_ramp01s_3d_extrapolated": (
        "positive throughout the ramp (184 Pa at 1 ms, 4 355 Pa at the most), as with the "
        "implicit convection"),
    "inflation_lead_ramp01s_3d_extrapolated": (
        "the last chamber leads from 12 ms to the ramp's end (+172 % against the first's "
        "+66 % at 100 ms; its half-rise 4.3 ms earlier), as with the implicit convection and "
        "in the paper"),
    "dP_ave_max_ramp01s_2d": (
        "the section peaks at the start, as the paper's does (655 Pa at 4 ms, P = 2 kPa), "
        "falls to 63 Pa at 10 ms and stays at 60-440 Pa, 0.4-1.8 % of the inlet pressure, "
        "for the rest of the ramp (median 265 Pa; the paper: mostly above 350 Pa): 44 % of "
        "the paper's maximum, where the 3D half has 2.5 times it (dP_ave_max_ramp01s)"),
    "dP_first_min_ramp01s_2d": (
        "positive throughout, 17 Pa at the least (9 ms): the first chamber's walls stay "
        "below the inlet's pressure, as in the 3D half so far"),
    "inflation_lead_ramp01s_2d": (
        "the last chamber leads from the start (+42 % against the first's +11 % at 10 ms); "
        "the section's volumes are not monotonic (the last +239 % at 60 ms, -16 % at 90 ms "
        "as the section curls), so the half-rise lead says the order and little more"),
    **dict.fromkeys(
        ["dP_ave_max_ramp01s_2d_laminar", "dP_first_min_ramp01s_2d_laminar",
         "inflation_lead_ramp01s_2d_laminar"],
        "the paper's laminar air (no eddy viscosity) fails at t = 2.75 ms: Newton out of "
        "damping at the sixth halving of the sub-step, the channel's jets unresolved on the "
        "1 mm air mesh. Up to then dP_ave is within 7 % of the eddy viscosity's (262 against "
        "262 Pa at 1 ms, 458 against 494 Pa at 2 ms), dP_first positive (55 Pa at the "
        "least): at the start the eddy viscosity is not what separates the section from the "
        "paper"),
    **dict.fromkeys(
        ["dP_ave_max_ramp01s_2d_laminar_extrapolated",
         "dP_first_min_ramp01s_2d_laminar_extrapolated",
         "inflation_lead_ramp01s_2d_laminar_extrapolated"],
        "with the momentum convected by the extrapolated velocity the laminar section gets "
        "further and fails too, at t = 5.08 ms (Newton out of damping, residuals 805 to "
        "658; 7 failed attempts, 17 Newton iterations per step): its failure is not the "
        "implicit convection's alone. Up to 3 ms dP_ave is within 9 % of the implicit "
        "laminar run's (259 against 262 Pa at 1 ms, 418 against 458 Pa at 2 ms). At 4 ms "
        "dP_first dips to -28 Pa, then the inflow falls from 17.7 to 6.6 m/s within 1 ms "
        "and dP_ave jumps to 726 Pa before the failure: a sign on the way to a failure, not "
        "a result"),
    "tail_1hz_square_2d": (
        "39.21 mm in the displacement form against 39.05 mm in the Hu-Washizu one "
        "(tail_1hz_square_2d_hu_washizu, +0.4 %): the form is not the gap. With the "
        "opening's backflow term this run reaches its sixth cycle; without it, it failed in "
        "the fifth (t = 5.19 s), water drawn in through the do-nothing opening. 129 of its "
        "240 steps are halved at the switches (failed_steps), 46 Newton iterations per step"),
    "tail_1hz_square_2d_hu_washizu": (
        "39.05 mm, 1.31 times the sine's 29.87 mm (the square's fundamental is 4/pi of "
        "the sine), last cycle's change 0.36 %; 2D, like the sine's +20.9 %. Without the "
        "opening's backflow term the same run failed at 5.278 s: its kinetic energy grew "
        "e-fold every 0.1 s from 4.5 s (0.05 to 358 J/m) while the tail swung 40 mm, "
        "with 20 m/s of water flowing in through the lower part of the do-nothing opening "
        "(the energy it carried in, 7.7e5 W/m, is what the directional term takes out); "
        "with the term the kinetic energy stays below 0.055 J/m. 98 of the 240 steps are "
        "halved at the switches (failed_steps)"),
    "tail_1hz_square_3d": (
        "36.87 mm, 1.20 times the 3D sine's 30.69 mm (the 2D section's ratio 1.31; the "
        "square's fundamental is 4/pi = 1.27 times the sine's at the same swing), last "
        "cycle's change 0.45 %: with the square drive the gap to the experiment grows from "
        "+24 % to +49 %, so the waveform does not close it. 14 of the 240 steps are halved "
        "at the switches, 4.79 Newton iterations and 0.51 factorisations per step"),
    "tail_1hz_sine_2d_hu_washizu": "the same run in the displacement form gives 29.88 mm "
                                   "(tail_1hz_sine_2d): the form is not the gap",
    "tail_1hz_sine_3d": (
        "3D and the 2D section agree to 2.7 % (30.69 and 29.87 mm): the section is not the "
        "gap. Table 1 lists a low- and a high-field piezo pair and does not say which drove "
        "the paper's simulation (the default is the high-field pair): with the low-field "
        "pair the 3D amplitude is 27.51 mm, +11.4 %, inside the goal "
        "(tail_1hz_sine_3d_low_field; 0.896 of this row's, the 2D section's ratio 0.919). "
        "The paper names the float on the prototype's top (Sec. 2.3, 3.2; not dimensioned, "
        "not modelled) as a key cause of its own simulation's +38 %"),
    **dict.fromkeys(
        ["peak_time_3hz_sine_3d", "rise_time_3hz_sine_3d"],
        "the paper's times (0.005 to 0.0845 s over 'a quarter of one cycle') do not say "
        "from what they count, so both readings are reported. From the tail's rest "
        "position the quarter cycle takes 0.080 s here (a sinusoid's is 0.0833 s). From "
        "the drive's cycle start, the paper's value would mean its tail followed the "
        "drive in phase; here it lags the drive by 151 degrees at 3 Hz and 71 at 1 Hz "
        "(drive_lag_deg: past 90 degrees, 3 Hz lies above the tail's first resonance in the "
        "dense FC-3283), so its peak comes 0.22 s into the cycle"),
    "tail_1hz_sine_3d_low_field": (
        "the other reading of Table 1's piezo pairs, run in full: the goal is met with the "
        "low-field pair (+11.4 %) and not with the high-field one (tail_1hz_sine_3d, "
        "+24.3 %); the paper does not say which its simulation used"),
    "tail_1hz_sine_2d_low_field": (
        "the other reading of Table 1: 27.46 mm against 29.87 mm with the high-field pair "
        "(ratio 0.919; d33 alone would give 0.870, d31 falls more)"),
    **dict.fromkeys(
        ["tail_1hz_sine_3d_paper_W", "tail_1hz_sine_2d_paper_W"],
        "Table 1's W = 0.0533 mm in Eq. 5 gives ten times the data sheet's free strain: the "
        "tail passes the 0.5 mm run's amplitude within the ramp (largest_tail_m) and the "
        "laminate curls until Newton fails; the scene's default W = 0.5 mm is the data "
        "sheet's strain (docs/scenes/robotic_fish.md)"),
}

CASES = {c.name: c for c in FISH_CASES + EEL_CASES + PNEUNET_CASES}
ROWS = {"robotic_fish": FISH_ROWS, "soft_eel": EEL_ROWS, "pneunet": PNEUNET_ROWS}


# ------------------------------------------------------------------ running
def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _ran(cases: dict) -> dict:
    """The stored cases that were run (not the report's 'not run' places)."""
    return {n: e for n, e in cases.items() if e.get("sets") is not None}


def _finite(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def measures_of(res, case: Case, params: dict) -> dict[str, float | None]:
    """Every row's measure and evidence on ``case``'s result (SI units)."""
    out = {}
    for row in ROWS[case.scene]:
        if case.name in row.rungs:  # a rung: the row's own measure on the finer run
            measures = {row.key: row.measure}
        elif row.case == case.name:
            measures = {row.key: row.measure,
                        **{f"{row.key}.{k}": f for k, f in row.evidence.items()}}
        else:
            continue
        for key, fn in measures.items():
            try:
                out[key] = _finite(fn(res, params))
            except (KeyError, ValueError, IndexError, TypeError):
                out[key] = None
    return out


def run_case(case: Case, quick: bool, runs: Path, threads_n: int | None,
             progress: bool = True) -> dict:
    """Run one case (from its checkpoint where one is left) and return its stored entry."""
    from models import get_scene
    from workbench.errors import NumericalError
    from workbench.progress import TimeBar
    from workbench.runner import RunContext

    scene = get_scene(case.scene)
    params = case.params(quick)
    config = scene.make_config(params)
    out_dir = runs / case.name
    out_dir.mkdir(parents=True, exist_ok=True)
    ck = out_dir / "checkpoint.h5"
    bar = TimeBar(case.name, enabled=progress)
    t0 = time.perf_counter()
    error = None
    try:
        context = RunContext.checkpointed(ck, every_s=120.0, resume=ck if ck.exists() else None,
                                          strict=False, threads=threads_n)
        res = context.run(scene, config, progress=bar, out_dir=out_dir)
    except NumericalError as err:
        res, error = err.result, err.to_dict()
    finally:
        bar.close()
    entry = entry_of(res, case, params, error, time.perf_counter() - t0)
    if entry["status"] == "succeeded" and ck.exists():
        ck.unlink()
    return entry


def entry_of(res, case: Case, params: dict, error: dict | None = None,
             wall: float | None = None) -> dict:
    """The stored entry of ``case``'s run: its overrides, status, cost and measures."""
    if res is None:
        return {"sets": params, "status": "failed", "wall_time_s": wall, "ndof": None,
                "quantities": {}, "measures": {}, "error": error}
    meta = res.metadata
    return {"sets": params, "status": res.status, "wall_time_s": res.wall_time_s,
            "ndof": res.ndof,
            **{k: meta.get(k) for k in ("newton_iterations_per_step", "factorizations_per_step",
                                        "steps", "failed_steps")},
            "quantities": res.quantities, "measures": measures_of(res, case, params),
            "error": error if error is not None else res.error}


def refresh_measures(case: Case, entry: dict, h5: Path) -> dict:
    """``entry`` with ``case``'s measures taken again from the kept ``result.h5`` (a measure
    added or changed since the run); where the file is gone, the measures the entry lacks
    that its stored quantities and overrides give (:func:`stored_result`)."""
    from workbench.result import Result

    res = None
    if h5.exists():
        try:
            res = Result.from_hdf5(h5)
        except (OSError, ValueError, KeyError):
            pass
    if res is not None:
        return {**entry, "measures": measures_of(res, case, entry["sets"])}
    return with_stored_measures(case, entry)


def with_stored_measures(case: Case, entry: dict) -> dict:
    """``entry`` with the measures it lacks that its stored quantities and overrides give
    (:func:`stored_result`); those it has are kept."""
    kept = {k: v for k, v in entry.get("measures", {}).items() if v is not None}
    return {**entry, "measures": {**measures_of(stored_result(case, entry), case,
                                                entry["sets"]), **kept}}


def stored_result(case: Case, entry: dict):
    """A result without series standing for ``entry``: its quantities and overrides."""
    from workbench.result import Result

    return Result(case.scene, dict(entry.get("sets") or {}),
                  quantities=dict(entry.get("quantities") or {}),
                  status=entry.get("status", "succeeded"))


def entry_from_stored(case: Case, path: Path) -> dict | None:
    """The stored entry of ``case`` from its kept run's JSON ``path`` (:attr:`Case.stored`):
    its quantities and unknowns, the measures they give; None where the file is gone."""
    data = _load(path)
    if not data.get("quantities"):
        return None
    entry = {"sets": case.params(), "status": "succeeded", "wall_time_s": None,
             "ndof": data.get("ndof"), "quantities": data["quantities"], "measures": {},
             "error": None, "stored_from": str(path)}
    return with_stored_measures(case, entry)


# ------------------------------------------------------------------ reporting
def row_report(row: Row, entry: dict | None, rungs: dict[str, dict] | None = None) -> dict:
    """A row with the project's value, its difference from the paper and the verdict;
    ``rungs`` maps the row's rung cases to their stored entries (absent: not run), each
    reported with its value of the row's measure and its change against the row's value."""
    out = {"key": row.key, "label": row.label, "case": row.case, "unit": row.unit,
           "paper": row.paper, "where": row.where, "conditions": row.conditions,
           "goal": row.goal_text or None, "value": None, "difference": None, "meets_goal": None,
           "evidence": {}, "rungs": {}, "status": entry["status"] if entry else "not run",
           "finding": FINDINGS.get(row.key)}
    for name in row.rungs:
        rung = (rungs or {}).get(name)
        v = rung.get("measures", {}).get(row.key) if rung else None
        out["rungs"][name] = {"status": rung["status"] if rung else "not run",
                              "value": None if v is None else v * row.scale, "change": None}
    if not entry:
        return out
    m = entry.get("measures", {})
    # a failed run's series stop early: a maximum or a sign over them is not the run's
    v = m.get(row.key) if entry["status"] == "succeeded" else None
    if v is not None:
        v *= row.scale
        out["value"] = v
        ref = row.paper.get(row.compare) if row.compare else None
        if isinstance(ref, (int, float)) and ref:
            out["difference"] = (v - ref) / abs(ref)
        if row.goal is not None:
            out["meets_goal"] = bool(row.goal(v))
    out["evidence"] = {k: m.get(f"{row.key}.{k}") for k in row.evidence}
    for rung in out["rungs"].values():
        if rung["value"] is not None and out["value"]:
            rung["change"] = (rung["value"] - out["value"]) / abs(out["value"])
    out["wall_time_s"], out["ndof"] = entry.get("wall_time_s"), entry.get("ndof")
    return out


def _num(v, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return f"{v:.4g}" + (f" {unit}" if unit else "")


def _paper_cell(row: Row) -> str:
    return "; ".join(f"{k} {_num(v, row.unit)}" for k, v in row.paper.items()) or "-"


def _rung_cell(name: str, rung: dict, unit: str) -> str:
    """A rung in the evidence column: its value and its change against the row's."""
    if rung["value"] is None:
        return f"rung `{name}` {rung['status']}"
    change = f" ({100 * rung['change']:+.2f} %)" if rung["change"] is not None else ""
    return f"rung `{name}` {_num(rung['value'], unit)}{change}"


def markdown(reports: dict[str, dict], quick: bool) -> str:
    """``docs/validation.md`` from the scenes' reports (:func:`scene_report`)."""
    lines = ["# Validation against the source papers", ""]
    if quick:
        lines += ["**Coarse `--quick` runs: these numbers exercise the study, they validate "
                  "nothing.**", ""]
    lines += ["Written by `python -m studies.validation` from its runs "
              "(`docs/figures/validation_<scene>.json`); do not edit by hand. Each row is a "
              "number the paper states, under the paper's conditions; *difference* is "
              "against the value named first that has a number.", ""]
    for scene in SCENES:
        rep = reports.get(scene)
        if rep is None:
            continue
        lines += [f"## `{scene}`: {PAPERS[scene]}", "",
                  "| quantity | paper (where) | conditions | project | difference | goal "
                  "| evidence | case | measured about the gap |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in rep["rows"]:
            row = next(x for x in ROWS[scene] if x.key == r["key"])
            value = (_num(r["value"], r["unit"]) if r["value"] is not None else
                     "not measurable" if r["status"] == "succeeded" else r["status"])
            diff = f"{100 * r['difference']:+.1f} %" if r["difference"] is not None else "-"
            verdict = ("-" if r["goal"] is None else
                       f"{r['goal']}: " + {True: "met", False: "**not met**",
                                           None: "open"}[r["meets_goal"]])
            ev = ", ".join([f"{k} {_num(v)}" for k, v in r["evidence"].items()]
                           + [_rung_cell(n, g, r["unit"]) for n, g in r["rungs"].items()]) or "-"
            lines.append(f"| {r['label']} | {_paper_cell(row)} ({r['where']}) | "
                         f"{r['conditions']} | {value} | {diff} | {verdict} | {ev} | "
                         f"`{r['case']}` | {r.get('finding') or '-'} |")
        lines += ["", "| case | what | status | unknowns | wall | Newton / step | command |",
                  "|---|---|---|---|---|---|---|"]
        for name, c in rep["cases"].items():
            if name not in CASES:  # stored by another version of the study
                continue
            case = CASES[name]
            wall = f"{c['wall_time_s']:.0f} s" if c.get("wall_time_s") else "-"
            nps = _num(c.get("newton_iterations_per_step"))
            status = c.get("status", "not run")
            if c.get("error"):
                err = c["error"]
                status += f": {err.get('reason', '')} at t = {_num(err.get('time'))} s"
            lines.append(f"| `{name}` | {case.about} | {status} | {_num(c.get('ndof'))} | "
                         f"{wall} | {nps} | `{case.command()}` |")
        lines.append("")
    return "\n".join(lines) + "\n"


def scene_report(scene: str, store: dict) -> dict:
    """The stored report of ``scene``: its cases (those not run marked so), its rows; the run
    entries of cases this version does not name are kept as they are (stored by a newer
    version of the study running beside it)."""
    stored = store.get("cases", {})
    cases = {c.name: stored.get(c.name, {"status": "not run"})
             for c in CASES.values() if c.scene == scene}
    cases.update({n: e for n, e in _ran(stored).items() if n not in CASES})
    ran = {n: e for n, e in cases.items() if e.get("sets") is not None}
    rows = [row_report(r, ran.get(r.case), ran) for r in ROWS[scene]]
    return {"paper": PAPERS[scene], "cases": cases, "rows": rows}


def _set_aside(run_dir: Path) -> None:
    """Keep ``run_dir`` (a case's result and checkpoint) as ``<name>.previous``, replacing
    an older one, so that the case runs from the start."""
    import shutil

    if run_dir.exists():
        previous = run_dir.with_name(run_dir.name + ".previous")
        if previous.exists():
            shutil.rmtree(previous)
        run_dir.rename(previous)


def _reuse(case: Case, params: dict, store: dict, quick: bool, runs: Path,
           docs: Path | None) -> bool:
    """Take ``case``'s entry from what is stored (its own entry with the same overrides,
    the same run under another name, or a kept run of its command) into ``store``;
    False where nothing stored stands for it."""
    old = store["cases"].get(case.name)
    if old is not None and old.get("sets") == params:
        store["cases"][case.name] = refresh_measures(
            case, old, runs / old.get("same_run_as", case.name) / "result.h5")
        return True
    twin = next((n for n, e in store["cases"].items()
                 if e.get("sets") == params and n != case.name), None)
    if twin is not None:  # the same run under another name (e.g. quick versions)
        twin = store["cases"][twin].get("same_run_as", twin)
        store["cases"][case.name] = refresh_measures(
            case, {**store["cases"][twin], "same_run_as": twin}, runs / twin / "result.h5")
        return True
    stored = (entry_from_stored(case, docs / case.stored)
              if case.stored and docs is not None and not quick else None)
    if stored is not None:  # a kept run of the same command
        store["cases"][case.name] = stored
        return True
    return False


def validate(scenes, names, quick: bool, out: Path, docs: Path | None, threads_n=None,
             progress: bool = True, run: bool = True,
             rerun: frozenset = frozenset()) -> tuple[dict, bool]:
    """Run what is not done yet of ``names`` (cases of ``scenes``; nothing unless ``run``),
    and the cases of ``rerun`` again whatever is stored (after a change to the model: their
    stored run directory is kept as ``<case>.previous``), write the JSON and the markdown;
    returns the reports and whether every case run succeeded."""
    runs = out / "runs"
    if run:
        for name in rerun:
            _set_aside(runs / name)
    figures = (docs / "figures") if docs is not None else out
    figures.mkdir(parents=True, exist_ok=True)
    ok, reports = True, {}
    for scene in scenes:
        path = figures / f"validation_{scene}.json"
        store = _load(path)
        store.setdefault("cases", {})
        for case in (c for c in CASES.values() if c.scene == scene and c.name in names):
            params = case.params(quick)
            if not (run and case.name in rerun) and _reuse(case, params, store, quick,
                                                           runs, docs):
                continue
            if not run:
                continue
            if store["cases"].pop(case.name, None) is not None:  # rerun: an interrupted
                path.write_text(dumps(scene_report(scene, store), indent=1))  # one resumes
            print(f"{case.name}: {case.command()}" + (" (quick)" if quick else ""),
                  file=sys.stderr)
            entry = run_case(case, quick, runs, threads_n, progress)
            ok = ok and entry["status"] == "succeeded"
            # another process may have stored cases meanwhile: keep those it ran
            store = {**store, "cases": {**_ran(_load(path).get("cases", {})),
                                        **_ran(store["cases"]), case.name: entry}}
            path.write_text(dumps(scene_report(scene, store), indent=1))
        reports[scene] = scene_report(scene, store)
        path.write_text(dumps(reports[scene], indent=1))
    target = (docs / "validation.md") if docs is not None else out / "validation.md"
    everything = {s: reports.get(s) or scene_report(s, _load(figures / f"validation_{s}.json"))
                  for s in SCENES}
    target.write_text(markdown(everything, quick))
    return reports, ok


def main(argv=None, prog=None) -> int:
    p = common.parser(__file__, __doc__, prog)
    p.add_argument("scenes", nargs="*", metavar="SCENE",
                   help=f"papers to validate: {', '.join(SCENES)} (default: all)")
    p.add_argument("--cases", help="comma-separated case names (default: all of the scenes)")
    p.add_argument("--rerun", default=None,
                   help="comma-separated cases to run again from the start whatever is stored "
                        "(after a model change; the old run directory is kept as "
                        "<case>.previous)")
    p.add_argument("--quick", action="store_true",
                   help="coarse versions of every case (a test of the study, not a validation)")
    p.add_argument("--out", default=None,
                   help="runs, and with --quick the JSON and markdown (default results/validation"
                        " or results/validation_quick)")
    p.add_argument("--docs", default="docs", help="where validation.md and figures/ go")
    p.add_argument("--threads", type=int, default=None, help="threads per run")
    p.add_argument("--list", action="store_true", help="print the cases and their commands")
    p.add_argument("--report", action="store_true",
                   help="write the report from the stored runs only (run nothing)")
    args = p.parse_args(argv)
    return common.run(lambda: _main(args), args.log_level)


def _main(args) -> int:
    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        print(f"error: scene {bad[0]!r} is not validated here; one of {', '.join(SCENES)}",
              file=sys.stderr)
        return 2
    scenes = tuple(args.scenes) or SCENES
    names = [c.name for c in CASES.values() if c.scene in scenes]
    if args.cases:
        wanted = [n.strip() for n in args.cases.split(",") if n.strip()]
        unknown = [n for n in wanted if n not in names]
        if unknown:
            print(f"error: --cases: {unknown[0]!r} is not a case of {', '.join(scenes)}; "
                  f"known: {', '.join(names)}", file=sys.stderr)
            return 2
        names = wanted
    rerun = [n.strip() for n in (args.rerun or "").split(",") if n.strip()]
    unknown = [n for n in rerun if n not in names]
    if unknown:
        print(f"error: --rerun: {unknown[0]!r} is not a case chosen ({', '.join(names)})",
              file=sys.stderr)
        return 2
    if args.threads is not None and args.threads < 1:
        print(f"error: --threads: {args.threads} is not a whole number >= 1", file=sys.stderr)
        return 2
    if args.list:
        for n in names:
            print(f"{n}: {CASES[n].about}\n    {CASES[n].command()}")
        return 0
    out = Path(args.out or ("results/validation_quick" if args.quick else "results/validation"))
    docs = None if args.quick else Path(args.docs)
    t0 = time.perf_counter()
    _, ok = validate(scenes, set(names), args.quick, out, docs, args.threads,
                     run=not args.report, rerun=frozenset(rerun))
    where = out if args.quick else docs
    print(f"wall time {time.perf_counter() - t0:.1f} s; report in {where}/", file=sys.stderr)
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
