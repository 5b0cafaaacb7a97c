"""Checkpoints of a time-dependent run, and resuming from them.

A run that is longer than a batch allocation (or a working session) can
write its state after the recorded steps and go on later in another
process from the last one written:

    python -m workbench run pneunet --set variant=full3d ... --checkpoint run.ckpt.h5
    python -m workbench run pneunet --resume run.ckpt.h5 --checkpoint run.ckpt.h5

A checkpoint holds what the time loop needs to take the next step exactly
as the uninterrupted run would: both time levels of the solution vector,
the time data, the step controller's sub-step level (the halved steps it
keeps), the solver statistics, the series recorded so far, the scene's own
scalars (:attr:`workbench.runner.Recorder.extra`, e.g. the gravity sag of
the pneunet actuator) and the wall time spent.  It does not hold the mesh:
the scene rebuilds it from the parameters, and the resumed run checks that
it is the same mesh (unknowns, vertices, a hash of the vertex coordinates)
before it loads a vector into it.  Newton's factorisation is not kept: the
first step after resuming assembles a fresh Jacobian, so iteration counts
can differ from the uninterrupted run's; the states agree to the Newton
tolerance.

The file is HDF5 (the vectors and series as datasets, the rest as JSON
attributes), written to a temporary name and renamed, so a process killed
while writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .result import _clean

log = logging.getLogger(__name__)

#: Parameters that choose the output, not the run: a resumed run may change them.
OUTPUT_PARAMS = frozenset({"vtk", "vtk_every"})

#: Format of the checkpoint files; a reader refuses any other.
FORMAT = 1


def mesh_fingerprint(problem) -> dict[str, Any]:
    """What identifies a problem's discretisation: unknowns, vertices, elements and a
    hash of the vertex coordinates (rounded to 1e-12 m)."""
    mesh = problem.mesh
    pts = np.array([v.point for v in mesh.vertices], dtype=float)
    digest = hashlib.sha1(np.round(pts, 12).tobytes()).hexdigest()
    return {"ndof": int(problem.ndof), "vertices": int(mesh.nv), "elements": int(mesh.ne),
            "coordinates_sha1": digest}


@dataclass
class Checkpoint:
    """The state of a run after a recorded step (see the module docstring)."""

    scene: str
    params: dict[str, Any]
    step: int
    time: float
    wall_time_s: float
    fingerprint: dict[str, Any]
    problem: dict[str, Any]  # time levels: vectors "new", "old" and the time data
    loop: dict[str, Any]  # TimeLoop.controller_state()
    log: dict[str, Any]  # SolveLog fields
    rows: dict[str, list[float]] = field(default_factory=dict)
    solver: dict[str, list[int]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    segments: list[float] = field(default_factory=list)  # wall time of earlier processes

    def write(self, path: str | Path) -> Path:
        """Write atomically: to ``<path>.tmp``, then renamed over ``path``."""
        import h5py

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            for key in ("scene", "params", "step", "time", "wall_time_s", "fingerprint",
                        "loop", "log", "extra", "segments"):
                f.attrs[key] = json.dumps(_clean(getattr(self, key)))
            f.attrs["problem"] = json.dumps({k: v for k, v in self.problem.items()
                                             if k not in ("new", "old")})
            f.create_dataset("state/new", data=self.problem["new"])
            f.create_dataset("state/old", data=self.problem["old"])
            for group, columns in (("rows", self.rows), ("solver", self.solver)):
                g = f.create_group(group)
                for name, values in columns.items():
                    g.create_dataset(name, data=np.asarray(values, dtype=float))
        os.replace(tmp, path)
        log.info("checkpoint of %s at step %s written to %s", self.scene, self.step, path)
        return path

    @classmethod
    def read(cls, path: str | Path, param: str = "--resume") -> Checkpoint:
        """Read a checkpoint; a missing or foreign file is an :class:`InputError` on ``param``."""
        import h5py

        path = Path(path)
        if not path.is_file():
            raise InputError(param, str(path), "an existing checkpoint file (--checkpoint)")
        try:
            with h5py.File(path, "r") as f:
                fmt = int(f.attrs.get("format", -1))
                if fmt != FORMAT:
                    raise InputError(param, str(path),
                                     f"a checkpoint of format {FORMAT} (this file: {fmt})")
                a = {k: json.loads(f.attrs[k]) for k in
                     ("scene", "params", "step", "time", "wall_time_s", "fingerprint",
                      "loop", "log", "extra", "segments", "problem")}
                problem = {**a.pop("problem"), "new": np.array(f["state/new"]),
                           "old": np.array(f["state/old"])}
                rows = {k: [float(x) for x in v] for k, v in f["rows"].items()}
                solver = {k: [int(x) for x in v] for k, v in f["solver"].items()}
        except OSError as err:
            raise InputError(param, str(path), f"a readable HDF5 checkpoint ({err})") from None
        return cls(problem=problem, rows=rows, solver=solver, **a)

    def check_matches(self, scene: str, params: dict[str, Any], fingerprint: dict[str, Any],
                      param: str = "--resume", defaults: dict[str, Any] | None = None) -> None:
        """Raise :class:`InputError` unless this is a checkpoint of the same run and mesh
        (``fingerprint``: :func:`mesh_fingerprint` of the run's problem); the output
        choices (:data:`OUTPUT_PARAMS`) may differ.  A parameter the checkpoint does
        not name (one added to the scene after it was written) stands at its value in
        ``defaults``, the scene's defaults: the run it was written by had that value."""
        if self.scene != scene:
            raise InputError(param, self.scene, f"a checkpoint of scene {scene!r}")
        stored_params = {**{k: _clean(v) for k, v in (defaults or {}).items()
                            if k in params}, **self.params}
        for name in sorted((set(params) | set(self.params)) - OUTPUT_PARAMS):
            given, stored = _clean(params.get(name)), stored_params.get(name)
            if given != stored:
                raise InputError(name, given, f"the checkpoint's value {stored!r} "
                                 f"(a resumed run keeps the parameters it was started with)")
        now = fingerprint
        if now != self.fingerprint:
            diff = ", ".join(f"{k} {now[k]} (checkpoint: {self.fingerprint.get(k)})"
                             for k in now if now[k] != self.fingerprint.get(k))
            raise InputError(param, self.scene, "a checkpoint of the mesh this run builds; "
                             f"this one differs: {diff}")


def problem_state(problem) -> dict[str, Any]:
    """Both time levels and the time data of a problem as arrays and numbers."""
    (new, old), t, t_old, dt, theta, have_previous = problem.save_state()
    return {"new": np.array(new.FV().NumPy()), "old": np.array(old.FV().NumPy()),
            "time": t, "time_old": t_old, "dt": dt, "theta": theta,
            "have_previous": bool(have_previous)}


def restore_problem_state(problem, state: dict[str, Any]) -> None:
    """Load a :func:`problem_state` into a problem of the same discretisation."""
    vecs = []
    for key in ("new", "old"):
        v = problem.gfu.vec.CreateVector()
        v.FV().NumPy()[:] = state[key]
        vecs.append(v)
    problem.restore_state((vecs, state["time"], state["time_old"], state["dt"], state["theta"],
                           state["have_previous"]))


class RunCheckpoints:
    """One run's checkpoints: the file it writes, the checkpoint it resumes from and the
    wall time of the processes before it.

    ``recorder`` (:class:`workbench.runner.Recorder`: scene, parameters,
    problem, series) and ``log`` (the run's
    :class:`~workbench.timestepping.SolveLog`) are what a checkpoint holds and
    a resume restores.  ``started`` is the run's ``time.perf_counter()`` at
    its start, so that :meth:`wall_time` is the whole run's: the earlier
    processes' time (from the resumed checkpoint) plus this one's.
    ``resume`` is checked against the run's scene, parameters (``defaults``:
    the scene's, for parameters the checkpoint predates) and mesh; one that
    does not fit is an :class:`InputError` when ``strict``, and otherwise
    dropped with a warning: the run starts from the beginning, and a refused
    file it would write over is first renamed to ``<name>.refused<suffix>``.
    """

    def __init__(self, recorder, log, started: float, path: Path | None = None,
                 every_s: float = 60.0, resume: Checkpoint | None = None,
                 resume_path: Path | None = None, strict: bool = True,
                 defaults: dict[str, Any] | None = None):
        self.recorder, self.log, self.started = recorder, log, started
        self.path, self.every_s, self.resume_path = path, every_s, resume_path
        self.fingerprint = mesh_fingerprint(recorder.problem)
        if resume is not None:
            try:
                resume.check_matches(recorder.scene, recorder.params, self.fingerprint,
                                     defaults=defaults)
            except InputError as err:
                if strict:
                    raise
                resume = None  # not this run's: start from the beginning, keeping the file
                self._set_aside(err)
        self.resume = resume
        #: wall time of the processes before this one, each on its own
        self.segments: list[float] = [] if resume is None else \
            [*resume.segments, resume.wall_time_s - sum(resume.segments)]
        self._last_written = -np.inf

    def _set_aside(self, why: InputError) -> None:
        """Warn that the resumed checkpoint is refused; rename it if this run would
        write over it."""
        kept = self.resume_path
        if kept is not None and self.path is not None and Path(kept) == Path(self.path) \
                and Path(kept).exists():
            kept = Path(kept).with_name(f"{Path(kept).stem}.refused{Path(kept).suffix}")
            os.replace(self.resume_path, kept)
        log.warning("checkpoint %s does not fit this run (%s): starting from the beginning; "
                    "the checkpoint is kept as %s", self.resume_path, why, kept)

    def this_process(self) -> float:
        """This process's wall time since the run started."""
        import time

        return time.perf_counter() - self.started

    def wall_time(self) -> float:
        """The run's wall time over all its processes."""
        return sum(self.segments) + self.this_process()

    def restore(self, loop) -> tuple[int, dict[str, Any]]:
        """Load the resumed checkpoint into the problem, the recorder, the solver log and
        the time loop; returns the first step still to take and the metadata entry."""
        r = self.resume
        restore_problem_state(self.recorder.problem, r.problem)
        self.recorder.resume(r)
        for k, v in r.log.items():
            setattr(self.log, k, v)
        loop.set_controller_state(r.loop)
        return r.step + 1, {"checkpoint": str(self.resume_path), "step": r.step,
                            "time": r.time}

    def write(self, step: int, t: float, loop, force: bool = False) -> None:
        """Write the state after recorded step ``step`` (or inside the next one, at ``t``)
        if ``every_s`` has passed since the last one, or if ``force``."""
        import time

        if self.path is None:
            return
        if not force and time.perf_counter() - self._last_written < self.every_s:
            return
        rec = self.recorder
        Checkpoint(scene=rec.scene, params=rec.params, step=step, time=t,
                   wall_time_s=self.wall_time(), fingerprint=self.fingerprint,
                   problem=problem_state(rec.problem), loop=loop.controller_state(),
                   log=dict(vars(self.log)), rows=rec.rows, solver=rec.solver,
                   extra=rec.extra, segments=self.segments).write(self.path)
        self._last_written = time.perf_counter()
