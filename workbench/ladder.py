"""Error against run time: a ladder of discretisations and its statistics.

A *ladder* is a list of rungs, each a set of parameter values (order, mesh
level, time step) for one scene.  :func:`run_ladder` runs every rung and
records its headline quantities, wall time and ndof; :func:`analyse` adds the
error of every quantity -- against a published reference where one is given,
against the finest rung otherwise -- the observed convergence order where
three rungs of one refinement sequence allow it, and the Pareto front of
error against wall time.  Every scene's accuracy study uses this code.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .quantities import relative_error


@dataclass(frozen=True)
class LadderSpec:
    """What a scene's accuracy study runs.

    Attributes
    ----------
    base:
        Parameter values shared by every rung.
    rungs:
        ``(label, values)`` per rung, coarse to fine.
    quantities:
        Quantity keys whose errors are reported.
    reference:
        Published values by quantity key, or None (then the finest rung).
    sequence:
        Labels of rungs refined by a constant ratio (for the observed order).
    ratio:
        The refinement ratio of ``sequence``.
    variant:
        Names a scene's second ladder (e.g. ``water``): the study's files are
        ``accuracy_<scene>_<variant>.*``, not the first ladder's.
    """

    base: Mapping[str, Any]
    rungs: tuple[tuple[str, Mapping[str, Any]], ...]
    quantities: tuple[str, ...]
    reference: Mapping[str, float] | None = None
    sequence: tuple[str, ...] = ()
    ratio: float = 2.0
    variant: str = ""


@dataclass
class Rung:
    """One discretisation and what it gave."""

    label: str
    params: dict[str, Any]
    quantities: dict[str, float | None] = field(default_factory=dict)
    wall_time_s: float = float("nan")
    ndof: int = 0
    status: str = "not run"
    errors: dict[str, float] = field(default_factory=dict)
    failure: str = ""  # a failed rung's typed reason, time and step

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "params": self.params, "quantities": self.quantities,
                "wall_time_s": self.wall_time_s, "ndof": self.ndof, "status": self.status,
                "errors": self.errors, "failure": self.failure}


def run_ladder(scene, base: Mapping[str, Any], rungs: Iterable[tuple[str, Mapping[str, Any]]],
               on_rung: Callable[[Rung], None] | None = None) -> list[Rung]:
    """Run ``scene`` at ``base`` updated by each rung's values (a failed rung is kept, marked)."""
    from .errors import NumericalError

    out = []
    for label, values in rungs:
        params = {**base, **values}
        rung = Rung(label, params)
        try:
            res = scene.run(scene.make_config(params))
        except NumericalError as err:
            res = err.result
            rung.failure = f"{err.reason} at t = {err.time:.6g} s, step {err.step}"
        if res is not None:
            rung.quantities = dict(res.quantities)
            rung.wall_time_s = res.wall_time_s
            rung.ndof = res.ndof
            rung.status = res.status
        out.append(rung)
        if on_rung is not None:
            on_rung(rung)
    return out


#: The label of a time-tolerance rung (:func:`tolerance_rungs`).
TOLERANCE_LABEL = "tol{:g}"


def tolerance_rungs(spec: LadderSpec, tolerances: Iterable[float],
                    on: str | None = None) -> tuple[tuple[str, dict[str, Any]], ...]:
    """Rungs ``tol<t>`` at each ``time_tolerance`` ``t`` on the values of the ladder's rung
    ``on`` (default: its first, the coarsest), loosest first.

    Raises :class:`~workbench.errors.InputError` for a rung ``on`` the ladder lacks or a
    tolerance that is not a number > 0.
    """
    from .errors import InputError

    by_label = dict(spec.rungs)
    label = spec.rungs[0][0] if on is None else on
    if label not in by_label:
        raise InputError("--tolerance-rung", on, "one of the ladder's rungs: "
                         + ", ".join(by_label))
    tols = list(tolerances)
    for t in tols:
        if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0):
            raise InputError("--tolerances", t, "time tolerances > 0")
    return tuple((TOLERANCE_LABEL.format(t), {**by_label[label], "time_tolerance": float(t)})
                 for t in sorted(set(tols), reverse=True))


def tolerance_changes(rungs: list[Rung], quantities: Iterable[str]) -> list[dict[str, Any]]:
    """Each time-tolerance rung (loosest first) with its wall time and, against the rung
    at the next tighter tolerance, that rung's wall time and the relative change of
    every quantity (None where either has none)."""
    quantities = list(quantities)
    tol = sorted((r for r in rungs if r.params.get("time_tolerance")),
                 key=lambda r: -r.params["time_tolerance"])
    out = []
    for r, tighter in zip(tol, [*tol[1:], None], strict=True):
        row = {"label": r.label, "time_tolerance": r.params["time_tolerance"],
               "status": r.status, "wall_time_s": r.wall_time_s,
               "quantities": {q: r.quantities.get(q) for q in quantities},
               "tighter": None, "tighter_wall_time_s": None, "change": {}}
        if tighter is not None:
            row.update(tighter=tighter.label, tighter_wall_time_s=tighter.wall_time_s)
            for q in quantities:
                change = relative_error(r.quantities.get(q), tighter.quantities.get(q))
                row["change"][q] = change if math.isfinite(change) else None
        out.append(row)
    return out


@dataclass
class Analysis:
    """Errors, observed orders and Pareto fronts of a ladder."""

    against: str  # "reference" or "finest rung"
    rungs: list[Rung]
    orders: dict[str, float | None]
    pareto: dict[str, list[str]]

    def to_dict(self) -> dict[str, Any]:
        return {"error_against": self.against, "rungs": [r.to_dict() for r in self.rungs],
                "observed_order": self.orders, "pareto": self.pareto}


def observed_order(values: list[float], ratio: float = 2.0) -> float | None:
    """Order p from three values on a sequence refined by ``ratio``: (q1-q2)/(q2-q3) = ratio^p."""
    if len(values) < 3 or any(v is None or not math.isfinite(v) for v in values[-3:]):
        return None
    q1, q2, q3 = values[-3:]
    num, den = q1 - q2, q2 - q3
    if den == 0 or num == 0 or num / den <= 0:
        return None
    return math.log(num / den) / math.log(ratio)


def pareto_front(points: list[tuple[str, float, float]]) -> list[str]:
    """Labels of the points (label, time, error) no other point beats in both time and error."""
    ok = [p for p in points if math.isfinite(p[1]) and math.isfinite(p[2])]
    front = []
    for lab, t, e in ok:
        if not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for _, t2, e2 in ok):
            front.append(lab)
    return front


def analyse(rungs: list[Rung], quantities: Iterable[str],
            reference: Mapping[str, float] | None = None,
            sequence: list[str] | None = None, ratio: float = 2.0) -> Analysis:
    """Errors of every rung, observed orders along ``sequence`` (rung labels), Pareto fronts.

    Without a ``reference`` the error is against the rung with the most
    unknowns that succeeded (the finest); of rungs with equally many (time-step
    rungs on one mesh) the last listed, the rungs being listed coarse to fine.
    """
    quantities = list(quantities)
    done = [r for r in rungs if r.status == "succeeded"]
    if reference:
        ref, against = dict(reference), "reference"
    else:
        finest = max(reversed(done), key=lambda r: r.ndof) if done else None
        ref = dict(finest.quantities) if finest else {}
        against = f"finest rung ({finest.label})" if finest else "finest rung"
    for r in rungs:
        r.errors = {q: relative_error(r.quantities.get(q), ref.get(q)) for q in quantities}
    orders: dict[str, float | None] = {}
    if sequence:
        by_label = {r.label: r for r in rungs}
        seq = [by_label[s] for s in sequence if s in by_label]
        for q in quantities:
            orders[q] = observed_order([r.quantities.get(q) for r in seq], ratio)
    pareto = {q: pareto_front([(r.label, r.wall_time_s, r.errors[q]) for r in done])
              for q in quantities}
    return Analysis(against, rungs, orders, pareto)


def plot(analysis: Analysis, quantities: Iterable[str], path, title: str = "") -> None:
    """Log-log error against wall time, one panel per quantity, the Pareto front joined.

    Drawn on a :class:`matplotlib.figure.Figure` of its own, not through pyplot: the
    backend (a notebook's, say) is left as it is."""
    from matplotlib.figure import Figure

    quantities = list(quantities)
    n = len(quantities)
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(5.2 * cols, 4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, q in zip(axes.ravel(), quantities, strict=False):
        pts = [(r.label, r.wall_time_s, r.errors.get(q, float("nan"))) for r in analysis.rungs]
        pts = [p for p in pts if math.isfinite(p[1]) and math.isfinite(p[2]) and p[2] > 0]
        for lab, t, e in pts:
            ax.loglog(t, e, "o", color="tab:blue")
            ax.annotate(lab, (t, e), fontsize=7, xytext=(3, 3), textcoords="offset points")
        front = sorted((p for p in pts if p[0] in analysis.pareto.get(q, [])),
                       key=lambda p: p[1])
        if front:
            ax.loglog([p[1] for p in front], [p[2] for p in front], "-o", color="tab:red",
                      label="Pareto front")
            ax.legend(fontsize=8)
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(f"relative error of {q}")
        ax.set_title(q, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    if title:
        width = max(50, int(10 * 5.2 * cols))  # characters that fit the figure at 10 pt
        fig.suptitle(textwrap.fill(f"{title} (error against {analysis.against})", width),
                     fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
