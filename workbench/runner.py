"""The run harness every scene shares: solve, record, time, write, fail cleanly.

A scene builds its :class:`~workbench.problem.MonolithicProblem`, says what to
record after each step and which quantities to report, and hands over to
:func:`finish_run`.  The harness runs the steady solve or the time loop, keeps
the time series, writes HDF5 (and VTK on request), fills in the metadata and,
on a numerical failure, attaches the partial result to the raised error.
"""

from __future__ import annotations

import platform
import time as _time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import NumericalError
from .quantities import PointEvaluator, periodic_statistics
from .result import Result
from .timestepping import SolveLog, TimeLoop, solve_steady


def versions() -> dict[str, str]:
    """Versions of the software a result was computed with."""
    import ngsolve

    from . import __version__

    return {"fsi_workbench": __version__, "ngsolve": ngsolve.__version__,
            "numpy": np.__version__, "python": platform.python_version()}


class Recorder:
    """Collects the time series of a run and writes VTK snapshots.

    Parameters
    ----------
    scene, params:
        Scene name and parameter values (for the result and its metadata).
    problem:
        The run's :class:`~workbench.problem.MonolithicProblem`.
    out_dir:
        Directory for ``result.h5`` and VTK files; ``None`` writes nothing.
    vtk, vtk_every:
        Write the fields to ``out_dir/fields.pvd`` every ``vtk_every`` steps.
    """

    def __init__(self, scene: str, params: dict[str, Any], problem, out_dir=None,
                 vtk: bool = False, vtk_every: int = 1):
        self.scene, self.params, self.problem = scene, params, problem
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.rows: dict[str, list[float]] = {}
        self.solver: dict[str, list[int]] = {}
        self.vtk_every = vtk_every
        self._vtk = None
        self._meshes = 0  # meshes switched to (Recorder.switch)
        if vtk:
            if self.out_dir is None:
                raise ValueError("VTK output needs an output directory")
            self._vtk = self._make_vtk()

    def switch(self, problem) -> None:
        """Go on recording ``problem`` (a remeshed one that carries the run on); VTK
        output continues in ``fields_<k>.pvd``, one file per mesh."""
        self.problem = problem
        self._meshes += 1
        if self._vtk is not None:
            self._vtk = self._make_vtk()

    def point(self, xy) -> PointEvaluator:
        """An evaluator at a point of the reference configuration."""
        return PointEvaluator(self.problem.mesh, xy)

    def add(self, step: int, row: dict[str, float]) -> None:
        """Append one row of scalars (the same keys every step) and write VTK if due."""
        for k, v in row.items():
            self.rows.setdefault(k, []).append(float(v))
        if self._vtk is not None and step % self.vtk_every == 0:
            self._vtk.Do(time=row.get("time", 0.0))

    def series(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.rows.items()}
        n = len(next(iter(self.rows.values()), []))
        out.update({k: np.asarray(v) for k, v in self.solver.items() if len(v) == n})
        return out

    @staticmethod
    def periodic(series: dict[str, np.ndarray], names) -> dict[str, float]:
        """``<q>_mean``, ``<q>_amplitude``, ``<q>_frequency`` over the last full period.

        A frequency that cannot be computed (no full period yet) is None.
        """
        out = {}
        for q in names:
            for k, v in periodic_statistics(series["time"], series[q]).items():
                out[f"{q}_{k}"] = v if np.isfinite(v) else None  # None: not computable
        return out

    def _make_vtk(self):
        from ngsolve import VTKOutput

        p = self.problem
        coefs, names = [], []
        for name in p.fields:
            coefs.append(p.component(name))
            names.append({"v": "velocity", "p": "pressure", "d": "displacement"}[name])
        self.out_dir.mkdir(parents=True, exist_ok=True)
        name = "fields" if not self._meshes else f"fields_{self._meshes}"
        return VTKOutput(p.mesh, coefs=coefs, names=names,
                         filename=str(self.out_dir / name), subdivision=p.order - 1)


def finish_run(rec: Recorder, config, record: Callable[[int, float], None],
               quantities: Callable[[dict[str, np.ndarray]], dict[str, float]],
               progress=None, reference: dict[str, float] | None = None,
               initial: Callable[[SolveLog], None] | None = None,
               check: Callable[[int, float], None] | None = None,
               remesh: Callable[[object, int, float], object | None] | None = None) -> Result:
    """Solve the recorder's problem according to ``config`` and assemble the Result.

    ``config`` provides ``steady``, and for unsteady runs ``time_step``,
    ``t_end``, ``time_scheme``, ``theta_shift`` and optionally
    ``max_halvings`` (:class:`~workbench.timestepping.TimeLoop`).  ``record(step, t)`` is
    called for the initial state (unsteady runs) and after every step;
    ``quantities(series)`` turns the series into the headline scalars.
    ``initial(log)`` (unsteady runs) computes the initial state before it is
    recorded -- e.g. a static preload step -- inside the timed and guarded
    part of the run: its solver work counts in ``log`` and a numerical
    failure there is reported like one of the time loop.  ``check(step, t)``
    sees the states inside a step that a halved step passes through
    (:meth:`~workbench.timestepping.TimeLoop.run`).  ``remesh(problem, step, t)``
    may return a new problem to go on with after a step (see
    :meth:`~workbench.timestepping.TimeLoop.run`); the recorder switches to it.
    """
    problem = rec.problem
    log = SolveLog()
    wall0 = _time.perf_counter()
    meta: dict[str, Any] = {"ndof": problem.ndof, "fields": list(problem.fields),
                            "order": problem.order, "solver": problem.solver,
                            "versions": versions(), "steady": bool(config.steady)}
    if reference:
        meta["reference"] = reference

    def result(status: str, error=None) -> Result:
        series = rec.series()
        q = quantities(series) if series and status == "succeeded" else {}
        meta.update(log.to_dict(), wall_time_s=_time.perf_counter() - wall0)
        return Result(scene=rec.scene, params=rec.params, quantities=q, series=series,
                      metadata=dict(meta), status=status, error=error)

    def record_with_solver(step: int, t: float) -> None:
        record(step, t)
        # cumulative solver work, so its cost over the run can be read off the series
        rec.solver.setdefault("newton_iterations_total", []).append(log.newton_iterations)
        rec.solver.setdefault("factorizations_total", []).append(log.factorizations)

    try:
        if config.steady:
            solve_steady(problem, log)
            record(0, 0.0)
        else:
            if initial is not None:
                initial(log)
            record_with_solver(0, 0.0)
            loop = TimeLoop(dt=config.time_step, t_end=config.t_end,
                            scheme=config.time_scheme, shift=config.theta_shift, log=log,
                            max_halvings=getattr(config, "max_halvings", 0))
            meta.update(dt=loop.dt, t_end=loop.t_end, time_scheme=loop.scheme)
            t_loop = _time.perf_counter()

            def switch(old, step, t):
                new = remesh(old, step, t)
                if new is not None:
                    rec.switch(new)
                return new

            problem = loop.run(problem, record_with_solver, progress, check=check,
                               remesh=switch if remesh is not None else None)
            if log.remeshes:
                meta["ndof_final"] = problem.ndof
            per_step = (_time.perf_counter() - t_loop) / max(log.steps, 1)
            irreducible = problem.newton.time_irreducible()
            meta.update(wall_per_step_s=per_step, irreducible_step_s=irreducible,
                        step_cost_ratio=per_step / irreducible,
                        refresh_cost_measured=problem.newton.measured_refresh_cost)
    except NumericalError as err:
        err.result = result("failed", err.to_dict())
        _write(rec, err.result)
        raise
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM through the CLI: keep what was done
        err.result = result("interrupted", {
            "reason": "interrupted", "message": "the run was interrupted (SIGINT or SIGTERM)",
            "time": rec.problem.time.Get(), "step": log.steps})
        _write(rec, err.result)
        raise
    res = result("succeeded")
    _write(rec, res)
    return res


def _write(rec: Recorder, res: Result) -> None:
    if rec.out_dir is not None:
        res.to_hdf5(rec.out_dir / "result.h5")
