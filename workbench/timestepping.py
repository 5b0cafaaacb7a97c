"""Steady solves and time integration of a :class:`~workbench.problem.MonolithicProblem`."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import NewtonDivergence, NumericalError

SCHEMES = ("implicit_euler", "crank_nicolson", "shifted_crank_nicolson")

log = logging.getLogger(__name__)


def theta_for(scheme: str, dt: float, shift: float = 1.0) -> float:
    """Theta of a scheme: 1 (implicit Euler), 1/2 (Crank-Nicolson), 1/2 + shift dt (shifted CN).

    The shifted scheme damps the highest modes, which plain Crank-Nicolson
    leaves undamped, while staying second order in time.
    """
    if scheme == "implicit_euler":
        return 1.0
    if scheme == "crank_nicolson":
        return 0.5
    if scheme == "shifted_crank_nicolson":
        return min(1.0, 0.5 + shift * dt)
    raise ValueError(f"unknown time scheme {scheme!r}; known: {', '.join(SCHEMES)}")


@dataclass
class SolveLog:
    """Solver statistics of a run."""

    steps: int = 0
    newton_iterations: int = 0
    factorizations: int = 0
    det_F_min: float = 1.0
    load_splits: int = 0  # steady solves: how often the load increment was halved
    substeps: int = 0  # sub-steps shorter than the full step (TimeLoop's step control)
    failed_steps: int = 0  # (sub-)steps whose Newton solve diverged and that were retried
    newton_restarts: int = 0  # solves restarted with fresh Jacobians (Newton.solve)
    failed_iterations: int = 0  # Newton iterations of solves that failed (then retried)
    remeshes: int = 0  # new meshes a run went on with (TimeLoop.run's remesh)
    rejected_steps: int = 0  # converged (sub-)steps whose error estimate exceeded the tolerance
    tolerance_exceeded: int = 0  # accepted at the shortest sub-step with the estimate above it
    error_estimate_max: float = 0.0  # largest local error estimate of an accepted (sub-)step
    accepted_steps: int = 0  # (sub-)steps of any length that were kept (the time loop's)

    def add(self, stats) -> None:
        self.newton_iterations += stats.iterations
        self.factorizations += stats.factorizations
        self.newton_restarts += stats.restarts

    def add_failed(self, err) -> None:
        """Count the iterations of a failed solve that is retried (its residual history)."""
        self.failed_iterations += max(len(err.residuals) - 1, 0)
        self.failed_steps += 1

    def to_dict(self) -> dict:
        n = max(self.steps, 1)
        return {"steps": self.steps, "newton_iterations": self.newton_iterations,
                "factorizations": self.factorizations,
                "newton_iterations_per_step": self.newton_iterations / n,
                "factorizations_per_step": self.factorizations / n,
                "det_F_min": self.det_F_min, "load_splits": self.load_splits,
                "substeps": self.substeps, "failed_steps": self.failed_steps,
                "newton_restarts": self.newton_restarts,
                "failed_iterations": self.failed_iterations, "remeshes": self.remeshes,
                "rejected_steps": self.rejected_steps,
                "tolerance_exceeded": self.tolerance_exceeded,
                "error_estimate_max": self.error_estimate_max,
                "accepted_steps": self.accepted_steps,
                "newton_iterations_per_accepted_step":
                    self.newton_iterations / max(self.accepted_steps, 1),
                "factorizations_per_accepted_step":
                    self.factorizations / max(self.accepted_steps, 1)}


#: Newton iterations within which a load increment counts as easy (``solve_steady(grow=True)``).
EASY_ITERATIONS = 6


def solve_steady(problem, log: SolveLog, max_splits: int = 4, grow: bool = False,
                 predict: bool = True, first_increment: float = 1.0,
                 increment_rtol: float | None = None) -> None:
    """Steady Newton solve, with load continuation if the full load diverges.

    The loads (prescribed velocities, body forces, active strains through
    ``problem.load``) are applied in one step; when Newton diverges the load
    increment is halved, down to 2^-max_splits of the load.  With ``grow``
    an increment that converged in at most :data:`EASY_ITERATIONS` Newton
    iterations doubles the next one (large deformations that need small
    increments only part of the way).  With ``predict`` (default) each
    increment after the first starts from the secant extrapolation of the
    last two converged states (linear in the load), not from the last one:
    along a large rotation the start then already carries most of the
    increment's motion, where a Newton step from the last state moves the
    structure along the tangent of its rotation and stretches it.  Measured
    on the gravity step of the eleven-chamber pneunet section (FEM, 8 754
    unknowns, 7 halvings): 457 Newton iterations and 157 factorisations
    against 2 160 and 961 without, 112 s against 384 s, the same tip to 1e-9 m.
    ``first_increment`` (a power of two, with ``grow``) starts the
    continuation at that fraction of the load instead of halving down to it
    through failed solves.  ``increment_rtol``: the increments short of the
    full load, stepping stones, are solved to this tolerance relative to
    their start instead of the Newton settings' ``rtol`` (the last one
    always to ``rtol``).
    """
    done, inc, splits = 0.0, first_increment, 0
    previous = None  # (load, state) converged before the last one
    while done < 1.0:
        target = min(1.0, done + inc)
        saved = problem.gfu.vec.CreateVector()
        saved.data = problem.gfu.vec
        if predict and previous is not None:
            load0, state0 = previous
            r = (target - done) / (done - load0)
            problem.gfu.vec.data = (1.0 + r) * saved - r * state0
        problem.load.Set(target)
        problem.set_dirichlet()
        problem.update_state_loads()
        problem.b.Assemble()
        smallest = inc <= 0.5**max_splits
        try:  # a Newton restart only for the smallest increment: halving is the cheaper remedy
            stats = problem.solve_current(
                restart=smallest, rtol=increment_rtol if target < 1.0 else None)
        except NewtonDivergence as err:
            if smallest:
                raise
            log.add_failed(err)
            splits += 1
            log.load_splits = splits
            inc *= 0.5
            problem.gfu.vec.data = saved
            problem.newton.invalidate()
            continue
        log.add(stats)
        if grow and stats.iterations <= EASY_ITERATIONS:
            inc = min(1.0, 2 * inc)
        if predict:
            previous = (done, saved)
        done = target
    log.steps = 1
    log.det_F_min = problem.check_mesh(0.0, 0)


#: Error constants C of the estimate C |x - x_pred| at constant steps: implicit Euler's
#: local error x'' h^2 / 2 against the linear extrapolation's x'' h^2 gives 1/3, the
#: trapezoidal rule's x''' h^3 / 12 against the quadratic extrapolation's x''' h^3 1/13.
ERROR_CONSTANT = {1: 1.0 / 3.0, 2: 1.0 / 13.0}
#: Fields the local error is measured on (by default).
ERROR_FIELDS = ("v", "d")


@dataclass
class TimeLoop:
    """Theta-scheme integration from the current state to ``t_end`` (docs/time-stepping.md).

    Attributes
    ----------
    dt, t_end:
        Time step (the recording interval) and end time (s); the loop runs from
        the problem's current time to ``t_end``.
    scheme, shift:
        Time scheme name (:data:`SCHEMES`) and the shift c of the shifted
        Crank-Nicolson scheme.
    max_halvings:
        Fixed steps: a step (or sub-step) whose Newton solve diverges is taken
        again from its start at half its length, down to dt / 2**max_halvings;
        0 (the default) raises at once.  The shorter sub-step is kept until
        :data:`GROW_AFTER` sub-steps in a row have converged at it (more after
        a longer one failed, up to :data:`GROW_AFTER_MAX`), then doubles where
        it still ends on the grid of the longer ones.  ``log.substeps`` counts
        the sub-steps shorter than dt, ``log.failed_steps`` the attempts that
        diverged.
    tolerance:
        Local error control (0: off, the fixed step ``dt``): steps of any
        length h <= dt chosen by Gustafsson's controller (:meth:`_factor`) on
        the estimate of :func:`local_error`; a step above ``tolerance`` is
        rejected and taken again shorter, down to dt / 2**max(max_halvings,
        :data:`CONTROL_LEVELS`), where it is accepted and counted in
        ``log.tolerance_exceeded``; a Newton failure halves it.  Every step
        ends on the grid of ``dt`` and on every time of ``events`` inside it.
    events:
        Times the controlled steps meet exactly (the drive's switches, a
        ramp's end) besides the grid of ``dt``.
    error_fields:
        The fields the local error is measured on (:data:`ERROR_FIELDS`).
    """

    dt: float
    t_end: float
    scheme: str = "shifted_crank_nicolson"
    shift: float = 1.0
    log: SolveLog = field(default_factory=SolveLog)
    max_halvings: int = 0
    tolerance: float = 0.0
    # step control state: sub-step level (length dt / 2**level), converged sub-steps in
    # a row at it, how many are asked for before growing, whether it grew to this level
    # and has not yet converged GROW_AFTER sub-steps at it
    _level: int = field(default=0, init=False, repr=False)
    _streak: int = field(default=0, init=False, repr=False)
    _grow_after: int = field(default=0, init=False, repr=False)
    _grown: bool = field(default=False, init=False, repr=False)
    #: ``on_substep(step, t)`` is called after every converged sub-step that ends inside
    #: a step (a checkpoint there resumes inside the step: :meth:`controller_state`
    #: holds the position)
    on_substep: Callable[[int, float], None] | None = None
    # the step being taken: its start time and the part done, in shortest sub-steps
    _start: float = field(default=0.0, init=False, repr=False)
    _done: int = field(default=0, init=False, repr=False)
    # error control: accepted states (time, vector) before the current one, the largest
    # norms of the fields so far
    _history: list = field(default_factory=list, init=False, repr=False)
    _scale: dict = field(default_factory=dict, init=False, repr=False)
    events: tuple[float, ...] = ()
    error_fields: tuple[str, ...] = ERROR_FIELDS
    # the controller (tolerance > 0): the next step's length, the last accepted step's
    # estimate and length, whether the last attempt was rejected, the time reached inside
    # the step
    _length: float = field(default=0.0, init=False, repr=False)
    _error_last: float | None = field(default=None, init=False, repr=False)
    _length_last: float = field(default=0.0, init=False, repr=False)
    _rejected: bool = field(default=False, init=False, repr=False)
    _position: float = field(default=0.0, init=False, repr=False)

    def n_steps(self, t_start: float = 0.0) -> int:
        """Steps from ``t_start`` to ``t_end`` (at least one)."""
        return max(1, int(round((self.t_end - t_start) / self.dt)))

    def last_step(self, t: float, first_step: int = 1) -> int:
        """Number of the last step of a run that takes step ``first_step`` from ``t``
        (a resumed run, ``first_step`` > 1, may have none left)."""
        if first_step == 1:
            return self.n_steps(t)
        return first_step - 1 + max(0, int(round((self.t_end - t) / self.dt)))

    def controller_state(self) -> dict:
        """The step control's state (sub-step level and streaks, the position inside the
        step being taken), for a checkpoint."""
        return {"level": self._level, "streak": self._streak, "grow_after": self._grow_after,
                "grown": self._grown, "step_start": self._start, "done": self._done,
                "max_halvings": self.max_halvings, "length": self._length,
                "error_last": self._error_last, "length_last": self._length_last,
                "rejected": self._rejected,
                "position": self._position}

    def set_controller_state(self, state: dict) -> None:
        """Take the step control's state from :meth:`controller_state` (a resumed run)."""
        self._level, self._streak = int(state["level"]), int(state["streak"])
        self._grow_after, self._grown = int(state["grow_after"]), bool(state["grown"])
        self._start, self._done = float(state.get("step_start", 0.0)), int(state.get("done", 0))
        if self._done and int(state["max_halvings"]) != self.max_halvings:
            raise ValueError("a position inside a step needs the same max_halvings")
        self._length = float(state.get("length", 0.0))
        last = state.get("error_last")
        self._error_last = None if last is None else float(last)
        self._length_last = float(state.get("length_last", 0.0))
        self._rejected = bool(state.get("rejected", False))
        self._position = float(state.get("position", 0.0))

    def run(self, problem, after_step: Callable[[int, float], None],
            progress: Callable[[float, float], None] | None = None,
            check: Callable[[int, float], None] | None = None,
            remesh: Callable[[object, int, float], object | None] | None = None,
            first_step: int = 1):
        """Integrate; ``after_step(step, t)`` records quantities after each step.

        Every step checks the mesh map; a failure raises a
        :class:`~workbench.errors.NumericalError` carrying time and step, after
        the quantities of the steps before it were recorded.  ``check(step, t)``
        is called after every converged sub-step that ends inside a step (states
        that are not recorded): a monitor that must see every state, e.g. of
        the gap between walls that may not touch, raises from there.
        ``remesh(problem, step, t)``, called after every recorded step, may
        return a new problem that carries the state on (a remeshed one,
        :mod:`workbench.remesh`); the loop goes on with it.  Returns the
        problem the loop ended with.

        ``first_step`` > 1 goes on with a run resumed after step
        ``first_step - 1`` (:mod:`workbench.checkpoint`), or inside step
        ``first_step``: the steps keep their numbers, and the step control
        goes on from the state given to :meth:`set_controller_state`.
        """
        t = problem.time.Get()
        recent: list[tuple[float, tuple[float, ...]]] = []  # det F min of the last steps
        self._history = []  # a resumed run extrapolates from its own steps
        if first_step == 1:
            self._level, self._streak, self._grow_after, self._grown = 0, 0, GROW_AFTER, False
            self._done, self._position = 0, 0.0
            # no estimate before there is a history: the first steps short
            self._length, self._error_last = self.dt * 2.0**-START_LEVELS, None
            self._length_last, self._rejected = 0.0, False
        elif self._done or self._position:  # resumed inside a step
            t = self._start
        n = self.last_step(t, first_step)
        advance = self._advance_controlled if self.tolerance > 0 else self._advance
        for step in range(first_step, n + 1):
            t_new = t + self.dt
            try:
                advance(problem, t, self.dt, step, check)
            except NewtonDivergence as err:
                _note_collapsing_mesh(err, recent)
                raise
            self.log.steps = step
            jmin = problem.check_mesh(t_new, step)
            self.log.det_F_min = min(self.log.det_F_min, jmin)
            if problem.fsi:
                recent = (recent + [problem.last_mesh_jacobian])[-COLLAPSE_WINDOW:]
            t = t_new
            after_step(step, t)
            if progress is not None:
                progress(t, self.t_end)
            if remesh is not None and step < n:
                try:
                    new = remesh(problem, step, t)
                except NumericalError as err:  # raised without the time it happened at
                    err.time, err.step = t, step
                    err.args = (err.describe(),)
                    raise
                if new is not None:
                    problem, recent = new, []
                    self._history = []  # states of the old mesh
                    self.log.remeshes += 1
        return problem

    def _advance(self, problem, t: float, dt: float, step: int, check=None) -> None:
        """One full step from t to t + dt in sub-steps of dt / 2**level (see
        ``max_halvings``)."""
        finest = 2**self.max_halvings  # positions in units of the shortest sub-step
        done, self._start = self._done, t  # done > 0: resumed inside the step
        while done < finest:
            level = self._level
            size = finest >> level
            saved = problem.save_state() if level < self.max_halvings else None
            h = dt * size / finest
            t0 = t + dt * done / finest
            try:
                problem.begin_step(t + dt * (done + size) / finest, h,
                                   theta_for(self.scheme, h, self.shift))
                # sub-steps count as later steps: an extrapolated one uses the step
                # tolerance; a Newton restart only where no halving is left (halving
                # is the cheaper remedy)
                first = done == 0 and level == 0
                self.log.add(problem.solve_current(step if first else max(step, 2),
                                                   restart=saved is None))
            except NewtonDivergence as err:
                if saved is None:
                    raise
                self.log.add_failed(err)
                log.info("step %d at t = %.6g s: Newton failed on a sub-step of %.3g s; "
                         "halving it (%s)", step, t0, h, err)
                problem.restore_state(saved)
                if self._grown:  # the longer sub-step failed again: wait longer next time
                    self._grow_after = min(2 * self._grow_after, GROW_AFTER_MAX)
                self._level, self._streak, self._grown = level + 1, 0, False
                continue
            self.log.accepted_steps += 1
            done += size
            if level > 0:
                self.log.substeps += 1
                if check is not None and done < finest:
                    check(step, t + dt * done / finest)
            self._streak += 1
            if self._grown and self._streak >= GROW_AFTER:  # the longer sub-step holds
                self._grow_after, self._grown = GROW_AFTER, False
            if level > 0 and self._streak >= self._grow_after and done % (2 * size) == 0:
                self._level, self._streak, self._grown = level - 1, 0, True
            self._done = done % finest
            if self._done and self.on_substep is not None:
                self.on_substep(step, t + dt * done / finest)

    def _advance_controlled(self, problem, t: float, dt: float, step: int,
                            check=None) -> None:
        """One full step from t to t + dt in steps chosen by the error control (see
        ``tolerance`` and ``events``)."""
        self._start, end = t, t + dt
        close = 1e-9 * dt  # times this close are the same
        stops = sorted(e for e in self.events if t + close < e < end - close) + [end]
        shortest = dt * 2.0 ** -max(self.max_halvings, CONTROL_LEVELS)
        order = scheme_order(self.scheme)
        t0 = self._position if self._position > t else t  # resumed inside the step
        while t0 < end - close:
            stop = next(e for e in stops if e > t0 + close)
            # the distance to the next stop in equal steps no longer than the controller's
            n = max(1, math.ceil((stop - t0) / min(self._length, dt) - 1e-6))
            h = (stop - t0) / n
            if abs(h - problem.dt.Get()) <= close:  # the last length: keep its Jacobian
                h = problem.dt.Get()
            t1 = stop if n == 1 else t0 + h
            saved = problem.save_state()
            start = problem.gfu.vec.CreateVector()
            start.data = problem.gfu.vec
            floor = h <= shortest * (1 + 1e-9)
            try:
                problem.begin_step(t1, h, theta_for(self.scheme, h, self.shift), varied=True)
                first = step == 1 and t0 == t and not self._history
                self.log.add(problem.solve_current(step if first else max(step, 2),
                                                   restart=floor))
            except NewtonDivergence as err:
                if floor:
                    raise
                self.log.add_failed(err)
                log.info("step %d at t = %.6g s: Newton failed on a step of %.3g s; halving "
                         "it (%s)", step, t0, h, err)
                problem.restore_state(saved)
                self._length, self._rejected = 0.5 * h, True
                continue
            est = self._estimate(problem, order, t0, start, t1)
            if est is not None and est > self.tolerance:
                if not floor:  # too large: the step again, shorter
                    self.log.rejected_steps += 1
                    log.debug("step %d at t = %.6g s: error estimate %.3g > %.3g on a step "
                              "of %.3g s", step, t0, est, self.tolerance, h)
                    problem.restore_state(saved)
                    self._length = max(h * self._factor(h, est, True), shortest)
                    self._rejected = True
                    continue
                self.log.tolerance_exceeded += 1
            self._accept(problem, t0, start)
            self.log.accepted_steps += 1
            if est is not None:
                self.log.error_estimate_max = max(self.log.error_estimate_max, est)
                self._length = self._next_length(h, est)
                self._error_last, self._length_last = est, h
            self._rejected = False
            t0 = t1
            if h < dt * (1 - 1e-9):
                self.log.substeps += 1
            if t0 < end - close:
                if check is not None:
                    check(step, t0)
                self._position = t0
                if self.on_substep is not None:
                    self.on_substep(step, t0)
        self._position = 0.0

    def _factor(self, h: float, est: float, rejected: bool) -> float:
        """The step ratio after a step of length ``h`` with the estimate ``est``:
        SAFETY (tol / est)^(1/k) (k = p + 1, the estimate is O(h^k)), and after an
        accepted step that followed another the smaller of that and Gustafsson's
        predictive ratio, which also extrapolates the change of the estimate from the
        last accepted step (h / h_last) (est_last / est)^(1/k); clipped to
        [:data:`SHRINK_MAX`, :data:`GROW_MAX`], at most 1 after a rejection."""
        k = scheme_order(self.scheme) + 1
        e = max(est, 1e-12 * self.tolerance)
        fac = SAFETY * (self.tolerance / e) ** (1.0 / k)
        if not rejected and self._error_last is not None and self._length_last > 0:
            fac = min(fac, fac * (h / self._length_last)
                      * (self._error_last / e) ** (1.0 / k))
        if rejected:
            fac = min(fac, 1.0)
        return min(GROW_MAX, max(SHRINK_MAX, fac))

    def _next_length(self, h: float, est: float) -> float:
        """The controller's next step length after an accepted step of length ``h``: the
        controller's ratio, kept at 1 inside [1, :data:`KEEP_BELOW`] (a new length is a
        new Jacobian)."""
        fac = self._factor(h, est, self._rejected)
        if 1.0 <= fac <= KEEP_BELOW:
            fac = 1.0
        # a step cut short to meet a stop does not shorten the controller's length
        return max(h * fac, self._length) if fac >= 1.0 else h * fac

    def _estimate(self, problem, order: int, t0: float, start, t1: float) -> float | None:
        """The local error estimate of the step from (t0, start) to t1 (None before there
        are enough accepted states to extrapolate from)."""
        if len(self._history) < order:
            return None
        times = [tk for tk, _ in self._history[-order:]] + [t0]
        states = [xk for _, xk in self._history[-order:]] + [start]
        return local_error(problem, times, states, t1, order, self._scale, self.error_fields)

    def _accept(self, problem, t0: float, start) -> None:
        """Keep the accepted step's start in the history, and the fields' largest norms."""
        self._history = (self._history + [(t0, start)])[-2:]
        for name, norm in problem.field_norms(problem.gfu.vec, self.error_fields).items():
            self._scale[name] = max(self._scale.get(name, 0.0), norm)


def scheme_order(scheme: str) -> int:
    """Order of accuracy of a time scheme (the shifted Crank-Nicolson scheme counts as 2)."""
    return 1 if scheme == "implicit_euler" else 2


def extrapolation_weights(times, t_new: float) -> list[float]:
    """Lagrange weights of the polynomial through ``times``, evaluated at ``t_new``."""
    w = []
    for j, tj in enumerate(times):
        c = 1.0
        for k, tk in enumerate(times):
            if k != j:
                c *= (t_new - tk) / (tj - tk)
        w.append(c)
    return w


def local_error(problem, times, states, t_new: float, order: int,
                scale: dict[str, float] | None = None, fields=ERROR_FIELDS) -> float:
    """Estimated local error of the step just solved (``problem.gfu`` at ``t_new``).

    The predictor extrapolates the accepted ``states`` at ``times`` (order + 1
    of them, the last the step's start) to ``t_new``; the estimate is
    ``ERROR_CONSTANT[order]`` times the difference between the solution and
    the predictor, per field (velocity, displacement) in the Euclidean norm
    of its coefficients relative to the largest norm the field has had in the
    run (``scale``, or its norm now where larger); the largest over the
    ``fields``.
    """
    diff = problem.gfu.vec.CreateVector()
    diff.data = problem.gfu.vec
    for w, x in zip(extrapolation_weights(times, t_new), states, strict=True):
        diff.data -= w * x
    now = problem.field_norms(problem.gfu.vec, fields)
    out = 0.0
    for name, norm in problem.field_norms(diff, fields).items():
        ref = max((scale or {}).get(name, 0.0), now[name])
        if ref > 0.0:
            out = max(out, ERROR_CONSTANT[order] * norm / ref)
    return out


#: Sub-steps in a row that converge before :class:`TimeLoop` tries one twice as long.
GROW_AFTER = 2
#: The most converged sub-steps asked for after repeated failures of the longer one.
GROW_AFTER_MAX = 16

# The error control's step-size controller (TimeLoop.tolerance, TimeLoop._factor):
# Gustafsson's predictive controller, as in Hairer and Wanner's RADAU5
#: Safety factor of the step ratio.
SAFETY = 0.9
#: Limits of the step ratio.
GROW_MAX, SHRINK_MAX = 2.0, 0.2
#: Ratios in [1, KEEP_BELOW] keep the step length (and its factorised Jacobian).
KEEP_BELOW = 1.25
#: The first step of a controlled run is dt / 2**START_LEVELS (no history to estimate from).
START_LEVELS = 4
#: A controlled step is at least dt / 2**max(max_halvings, CONTROL_LEVELS).
CONTROL_LEVELS = 10


#: Steps over which a falling det F of the mesh map is reported with a Newton failure.
COLLAPSE_WINDOW = 5


def _note_collapsing_mesh(err, recent) -> None:
    """Add the mesh map's recent det F minima to a Newton failure; say so when they fall.

    A mesh extension that is about to fold often shows first as a Newton
    failure (the cells near a moving corner are so distorted that no damped
    step is accepted), before det F reaches the :class:`DegenerateMesh` limit.
    """
    if not recent:
        return
    values = [j for j, _ in recent]
    err.details["mesh_det_F_recent"] = values
    err.details["mesh_det_F_where"] = list(recent[-1][1])
    falling = all(values[i + 1] < values[i] for i in range(len(values) - 1))
    if len(values) >= 3 and values[-1] < 0.5 and falling:
        where = ", ".join(f"{c:.4g}" for c in recent[-1][1])
        err.amend(f"; the mesh map is collapsing: det F min fell to {values[-1]:.3g} "
                  f"at reference ({where}) over the last {len(values)} steps "
                  "(a stiffer mesh extension or a finer mesh there may help)")
