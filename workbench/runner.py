"""The run harness every scene shares: solve, record, time, write, fail cleanly.

A scene builds its :class:`~workbench.problem.MonolithicProblem`, makes a
:class:`SceneRun` of it, says (in the run's hooks) what to record after each
step and which quantities to report, and calls :meth:`SceneRun.run`.  The
harness runs the steady solve or the time loop, keeps the time series, writes
HDF5 (and VTK on request), fills in the metadata and, on a numerical failure,
attaches the partial result to the raised error.  A :class:`RunContext` says
where the run writes checkpoints, which one it resumes and on how many threads.
"""

from __future__ import annotations

import platform
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import compiling
from .checkpoint import Checkpoint, RunCheckpoints
from .errors import InputError, NumericalError
from .parallel import threads
from .params import as_dict, specs
from .quantities import PointEvaluator, periodic_statistics
from .result import Result
from .timestepping import ERROR_FIELDS, SolveLog, TimeLoop, solve_steady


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
        #: scalars a scene computes once and needs for its quantities (e.g. from a
        #: preload step); kept in checkpoints, so a resumed run has them too
        self.extra: dict[str, Any] = {}
        self._vtk_name = "fields"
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

    def resume(self, ck: Checkpoint) -> None:
        """Take the series and scalars of a checkpoint; VTK goes on in
        ``fields_from_<step>.pvd`` (the files before it are the earlier run's)."""
        self.rows = {k: list(v) for k, v in ck.rows.items()}
        self.solver = {k: list(v) for k, v in ck.solver.items()}
        self.extra.update(ck.extra)
        if self._vtk is not None:
            self._vtk_name = f"fields_from_{ck.step}"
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
        name = self._vtk_name if not self._meshes else f"{self._vtk_name}_{self._meshes}"
        return VTKOutput(p.mesh, coefs=coefs, names=names,
                         filename=str(self.out_dir / name), subdivision=p.order - 1)


@dataclass
class RunContext:
    """How a run is carried out, apart from its parameters: its checkpoints
    (:mod:`workbench.checkpoint`) and its solver threads.

    ``checkpoint``: the file checkpoints are written to (None: none), at most
    one per ``every_s`` seconds of wall time (step 0 and the last always);
    ``resume``: the checkpoint the run goes on from.  ``strict`` (the command
    line): a checkpoint that does not fit the run, and a run that cannot be
    checkpointed, are input errors; otherwise (a queue's jobs) such a run
    starts from the beginning, without checkpoints where it cannot have them.
    ``threads``: see :func:`workbench.parallel.threads` (None: all cores).
    """

    checkpoint: Path | None = None
    every_s: float = 60.0
    resume: Checkpoint | None = None
    resume_path: Path | None = None
    strict: bool = True
    threads: int | None = 1

    @classmethod
    def checkpointed(cls, path=None, every_s: float = 60.0, resume=None, strict: bool = True,
                     threads: int | None = 1) -> RunContext:
        """A context writing checkpoints to ``path`` and/or resuming from the checkpoint
        file ``resume`` (both may name the same file); raises InputError on a bad
        ``every_s`` and (``strict``) on a file that is no checkpoint."""
        if every_s < 0 or not np.isfinite(every_s):
            raise InputError("--checkpoint-every", every_s, "a number of seconds >= 0")
        saved = None
        if resume is not None:
            try:
                saved = Checkpoint.read(resume)
            except InputError:
                if strict:
                    raise
        return cls(checkpoint=Path(path) if path is not None else None, every_s=float(every_s),
                   resume=saved, resume_path=Path(resume) if saved is not None else None,
                   strict=strict, threads=threads)

    def run(self, scene, config, progress=None, out_dir=None) -> Result:
        """``scene.run`` of ``config`` in this context (on its threads)."""
        with threads(self.threads):
            return scene.run(config, progress=progress, out_dir=out_dir, context=self)

    def checkpoints(self, rec: Recorder, log: SolveLog, steady: bool, remeshes: bool,
                    started: float, defaults: dict[str, Any] | None = None
                    ) -> RunCheckpoints | None:
        """A run's checkpoints, or None (none asked for, or -- when not strict -- a run
        that cannot have them: a steady one, or one that may remesh); ``defaults``: the
        scene's parameter defaults (:class:`~workbench.checkpoint.RunCheckpoints`)."""
        if self.checkpoint is None and self.resume is None:
            return None
        why = ("a time-dependent run (a steady one has no steps to go on from)" if steady
               else "a run on one mesh (a run that may remesh cannot be checkpointed)"
               if remeshes else None)
        if why is not None:
            if self.strict:
                raise InputError("--resume" if self.resume is not None else "--checkpoint",
                                 rec.scene, why)
            return None
        return RunCheckpoints(rec, log, started, path=self.checkpoint, every_s=self.every_s,
                              resume=self.resume, resume_path=self.resume_path,
                              strict=self.strict, defaults=defaults)


class SceneRun:
    """One run of a scene: the steady solve or the time loop, the series, the metadata,
    the result written and, on a numerical failure, attached to the raised error.

    A scene makes one with its problem, sets (or, subclassing, overrides) the
    hooks and calls :meth:`run`:

    * ``record(step, t)``: add the state's row to :attr:`rec` (required);
    * ``quantities(series)``: the headline scalars (required);
    * ``initial(log)``: compute the initial state before it is recorded
      (unsteady runs; e.g. a static preload step, its solver work in ``log``);
    * ``check(step, t)``: see the states inside a step a halved step passes;
    * ``remesh(problem, step, t)``: a new problem to go on with after a step,
      or None (:meth:`~workbench.timestepping.TimeLoop.run`);
    * ``resumed(step)``: after a resume, with the last recorded step.

    ``params``: the parameters the result stores (default: the config's);
    ``reference``: published values of the quantities; ``context``:
    :class:`RunContext` (checkpoints).  ``config`` provides ``steady`` and,
    unsteady, ``time_step``, ``t_end``, ``time_scheme``, ``theta_shift``
    (``max_halvings``, ``time_tolerance``, ``time_events``, ``time_error_fields``,
    ``vtk``, ``vtk_every`` optional).
    """

    initial: Callable[[SolveLog], None] | None = None
    check: Callable[[int, float], None] | None = None
    remesh: Callable[[object, int, float], object | None] | None = None
    resumed: Callable[[int], None] | None = None

    def __init__(self, scene: str, config, problem, *, params: dict | None = None,
                 out_dir=None, progress=None, context: RunContext | None = None,
                 reference: dict[str, float] | None = None):
        self.config, self.progress, self.reference = config, progress, reference
        self.context = context or RunContext()
        self.rec = Recorder(scene, as_dict(config) if params is None else params, problem,
                            out_dir, vtk=getattr(config, "vtk", False),
                            vtk_every=getattr(config, "vtk_every", 1))

    @property
    def problem(self):
        """The problem being solved (a remeshed one after a remesh)."""
        return self.rec.problem

    def record(self, step: int, t: float) -> None:
        raise NotImplementedError("a SceneRun needs a record(step, t) hook")

    def quantities(self, series: dict[str, np.ndarray]) -> dict[str, float]:
        raise NotImplementedError("a SceneRun needs a quantities(series) hook")

    def run(self) -> Result:
        """Solve, record and write; returns the Result, raises NumericalError (with
        ``.result``) or KeyboardInterrupt (likewise) with what was done."""
        problem, steady = self.rec.problem, bool(self.config.steady)
        self.log, self.wall0 = SolveLog(), _time.perf_counter()
        # the run's compiling: from its first problem's build (remeshed ones included)
        self.compile_start = getattr(problem, "compile_start", compiling.seconds)
        self.meta: dict[str, Any] = {"ndof": problem.ndof, "dim": problem.mesh.dim,
                                     "fields": list(problem.fields),
                                     "order": problem.order, "solver": problem.solver,
                                     "versions": versions(), "steady": steady,
                                     "compiled": bool(getattr(problem, "realcompile", False))}
        if self.reference:
            self.meta["reference"] = self.reference
        self.ck = self.context.checkpoints(
            self.rec, self.log, steady, self.remesh is not None, self.wall0,
            defaults={s.name: s.default for s in specs(type(self.config))}
            if is_dataclass(self.config) else None)
        try:
            if steady:
                solve_steady(problem, self.log)
                self.record(0, 0.0)
            else:
                self._time_loop()
        except NumericalError as err:
            err.result = self._write(self._result("failed", err.to_dict()))
            raise
        except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM through the CLI: keep what was done
            err.result = self._write(self._result("interrupted", {
                "reason": "interrupted", "message": "the run was interrupted (SIGINT or SIGTERM)",
                "time": self.rec.problem.time.Get(), "step": self.log.steps}))
            raise
        return self._write(self._result("succeeded"))

    def _time_loop(self) -> None:
        c, ck, meta = self.config, self.ck, self.meta
        loop = TimeLoop(dt=c.time_step, t_end=c.t_end, scheme=c.time_scheme,
                        shift=c.theta_shift, log=self.log,
                        max_halvings=getattr(c, "max_halvings", 0),
                        tolerance=getattr(c, "time_tolerance", 0.0),
                        events=tuple(getattr(c, "time_events", ())),
                        error_fields=tuple(getattr(c, "time_error_fields", ERROR_FIELDS)))
        first_step = 1
        if ck is not None and ck.resume is not None:
            first_step, meta["resumed"] = ck.restore(loop)
            if self.resumed is not None:
                self.resumed(meta["resumed"]["step"])
        else:
            if self.initial is not None:
                self.initial(self.log)
            self._record_with_solver(0, 0.0)
            if ck is not None:
                ck.write(0, 0.0, loop, force=True)
        meta.update(dt=loop.dt, t_end=loop.t_end, time_scheme=loop.scheme)
        t_loop = _time.perf_counter()

        def after_step(step: int, t: float) -> None:
            self._record_with_solver(step, t)
            if ck is not None:
                ck.write(step, t, loop, force=t > loop.t_end - 0.5 * loop.dt)

        if ck is not None:  # inside a step: the recorded steps are those before it
            loop.on_substep = lambda step, t: ck.write(step - 1, t, loop)
        problem = loop.run(self.rec.problem, after_step, self.progress, check=self.check,
                           remesh=self._switch if self.remesh is not None else None,
                           first_step=first_step)
        if self.log.remeshes:
            meta["ndof_final"] = problem.ndof
        per_step = (_time.perf_counter() - t_loop) / max(self.log.steps - first_step + 1, 1)
        irreducible = problem.newton.time_irreducible()
        meta.update(wall_per_step_s=per_step, irreducible_step_s=irreducible,
                    step_cost_ratio=per_step / irreducible,
                    refresh_cost_measured=problem.newton.measured_refresh_cost,
                    refresh_time_s=problem.newton.seconds_refreshing,
                    krylov_products=problem.newton.krylov_products)

    def _record_with_solver(self, step: int, t: float) -> None:
        self.record(step, t)
        # cumulative solver work, so its cost over the run can be read off the series
        self.rec.solver.setdefault("newton_iterations_total", []).append(
            self.log.newton_iterations)
        self.rec.solver.setdefault("factorizations_total", []).append(self.log.factorizations)

    def _switch(self, old, step: int, t: float):
        new = self.remesh(old, step, t)
        if new is not None:
            self.rec.switch(new)
        return new

    def _result(self, status: str, error=None) -> Result:
        series = self.rec.series()
        q = self.quantities(series) if series and status == "succeeded" else {}
        self.meta.update(self.log.to_dict(), wall_time_s=_time.perf_counter() - self.wall0)
        self.meta.update(compiling.report(self.meta["compiled"], self.compile_start))
        ck = self.ck
        if ck is not None and ck.segments:  # a resumed run: this process's part and before
            this = ck.this_process()  # read once: the sum is of the segments listed
            self.meta.update(wall_time_s=sum(ck.segments) + this,
                             wall_time_segments_s=[*ck.segments, this])
        return Result(scene=self.rec.scene, params=self.rec.params, quantities=q,
                      series=series, metadata=dict(self.meta), status=status,
                      error=error).with_fields(self.rec.problem)

    def _write(self, res: Result) -> Result:
        if self.rec.out_dir is not None:
            res.to_hdf5(self.rec.out_dir / "result.h5")
        return res
