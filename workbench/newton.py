"""Newton's method with Jacobian reuse, damping and divergence detection."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from time import perf_counter

import numpy as np
from ngsolve import Norm, Projector

from .errors import InputError, NewtonDivergence
from .linalg import factorize


@dataclass
class NewtonStats:
    """What one nonlinear solve did."""

    iterations: int = 0
    factorizations: int = 0
    residuals: list[float] = field(default_factory=list)
    restarts: int = 0  # restarts with a fresh Jacobian at every iteration (see Newton.solve)


#: What a later time step's ``step_rtol`` is relative to (:class:`NewtonSettings`).
STEP_REFERENCES = ("start", "last_level")
#: Where a later time step's Newton iteration starts (:class:`NewtonSettings`).
STEP_STARTS = ("extrapolated", "last_level")
#: The Jacobian refresh rules (:class:`NewtonSettings`).
REFRESH_RULES = ("cost", "rate")


@dataclass
class NewtonSettings:
    """Tolerances, damping and the Jacobian-reuse policy.

    Converged when the residual (over free dofs) is below
    ``max(atol, rtol * r0)``, ``r0`` the residual at the start of the solve;
    time steps use ``step_rtol`` instead, relative to ``step_reference``:
    ``"start"`` (default), the residual of the step's (extrapolated) start, or
    ``"last_level"``, that of the last time level at the new time (passed in
    by :meth:`~workbench.problem.MonolithicProblem.begin_step`).  ``start``
    says where a later step's iteration starts: ``"extrapolated"`` (default),
    from the last two levels, or ``"last_level"``.  No target is below
    ``floor_rtol`` times the largest start residual the solver has seen; a
    solve also stops at a correction below ``utol`` times the iterate, or at
    the last accepted iterate when its line search stalls after reducing the
    residual by ``stall_rtol``.

    Steps ``x - omega du`` are damped by the natural monotonicity test,
    ``omega`` halved down to ``min_damping``.  With ``reuse`` the factorised
    Jacobian is kept and refreshed when the test fails on an old Jacobian or
    by the rule ``refresh``: ``"cost"`` (default), when the predicted
    iterations cost more than a refresh (``refresh_cost`` iterations; ``None``
    uses the measured seconds) and two iterations; ``"rate"``, when the
    contraction exceeds ``slow_rate``.  ``secant_pairs`` accelerate the
    iterations on a kept Jacobian (:class:`SecantHistory`).  ``krylov`` > 0:
    where a kept Jacobian's step fails the monotonicity test, the correction
    is first sought by GMRES on the current Jacobian (products by differences
    of the residual) preconditioned by the kept factorisation, to
    ``krylov_rtol`` in at most ``krylov`` products (:func:`gmres`), and the
    rest of the solve goes on so; the Jacobian is refreshed where that fails,
    and at the next decision after a correction needed more than half the
    products.  ``state_rtol`` > 0: a later time step also ends where the
    iterate's estimated error in the state is below ``state_rtol`` times the
    step's change (the caller's test, :meth:`Newton.solve`).  Raises
    :class:`~workbench.errors.InputError` on an unknown ``refresh``,
    ``step_reference`` or ``start``.  The reasons for the defaults and the
    measurements behind them: docs/model-notes.md.
    """

    rtol: float = 1e-8
    step_rtol: float = 1e-4
    utol: float = 1e-12
    atol: float = 1e-10
    max_iterations: int = 25
    reuse: bool = True
    slow_rate: float = 0.25
    min_damping: float = 1.0 / 64
    refresh: str = "cost"
    refresh_cost: float | None = 20.0
    secant_pairs: int = 0
    krylov: int = 0
    krylov_rtol: float = 1e-2
    floor_rtol: float = 1e-10
    stall_rtol: float = 1e-6
    step_reference: str = "start"
    start: str = "extrapolated"
    state_rtol: float = 0.0

    def __post_init__(self):
        for name, allowed in (("refresh", REFRESH_RULES), ("step_reference", STEP_REFERENCES),
                              ("start", STEP_STARTS)):
            value = getattr(self, name)
            if value not in allowed:
                raise InputError(name, value, "one of " + ", ".join(allowed))

    @classmethod
    def from_config(cls, config) -> NewtonSettings:
        """The settings a scene's parameters give: each ``newton_<name>`` attribute of
        ``config`` (its ``newton_<name>_in_use`` where it has one) sets the field
        ``<name>``; fields without one keep their default."""
        given = {}
        for f in fields(cls):
            name = "newton_" + f.name
            for attr in (name + "_in_use", name):
                if hasattr(config, attr):
                    given[f.name] = getattr(config, attr)
                    break
        return cls(**given)


#: Relative linear residual a solve must reach (iterative refinement, see
#: :meth:`Newton.apply_inverse`) and the most refinement steps per solve.
LINEAR_RTOL = 1e-9
MAX_REFINEMENT = 5


class Newton:
    """Damped (quasi-)Newton solver for ``R(x) = a.Apply(x) + L x + rhs = 0`` on the free dofs.

    Parameters
    ----------
    a:
        Nonlinear NGSolve BilinearForm (the implicit part of the residual).
    rhs:
        LinearForm whose vector is added to ``a.Apply(x)`` (explicit,
        old-level terms and loads), or None.
    x:
        GridFunction holding the iterate; Dirichlet values must already be set.
    freedofs:
        BitArray of the unknowns.
    solver:
        Sparse direct solver name for ``Inverse``.
    linear:
        The matrix ``L`` of a part of the residual that is linear in ``x``
        (assembled once by the caller), or None.  Its entries are added to
        every assembled Jacobian; its pattern must lie within the Jacobian's.

    The Jacobian is factorised row-equilibrated: each row divided by its
    largest entry (``D J du = D R``, the same correction in exact arithmetic).
    The monolithic rows span many orders of magnitude -- the mesh-extension
    rows are weighted by 1e-12 so they cannot perturb the interface's
    kinematics -- and without equilibration the direct solvers' pivoting mixes
    them with the flow rows: on the fish's 1 mm mesh the extension rows of the
    first correction were not solved at all (residual of the size of the rows
    themselves, a 16 m correction of the mesh displacement, NaN in the next
    residual); equilibrated they are solved to 1e-27 and the correction is
    1.5e-8 m.  After :meth:`factorize`, the factorised matrix holds ``D J``.
    """

    def __init__(self, a, rhs, x, freedofs, solver: str, settings: NewtonSettings | None = None,
                 coupling=None, linear=None):
        self.a, self.rhs, self.x = a, rhs, x
        self.linear = linear
        self._linear_pos = None  # positions of L's entries in the kept pattern's values
        self.freedofs = freedofs
        # a form assembled with condense=True: its matrix is the Schur complement on the
        # coupling dofs; the element-interior unknowns are recovered after each solve
        self.coupling = coupling
        self.solver = solver
        self.settings = settings or NewtonSettings()
        self.inv = None  # the factorisation the iteration uses; None: refresh first
        self._factorization = None  # kept for numeric refactorisation of the same pattern
        self._factorized = None  # the matrix (D J) of the kept factorisation
        self._proj = Projector(freedofs, True)
        vec = x.vec
        self._r = vec.CreateVector()
        self._du = vec.CreateVector()
        self._du_bar = vec.CreateVector()
        self._g = vec.CreateVector()
        self._accelerated = False
        self.secant = SecantHistory(self.settings.secant_pairs, freedofs)
        self._x0 = vec.CreateVector()
        self._start = vec.CreateVector()  # a solve's start, for its restart
        self._tmp = vec.CreateVector()
        self._scaled = vec.CreateVector()
        self._row_scale = None  # D, one entry per row (1 for empty rows)
        self._lin_res = vec.CreateVector()
        self._condensed_r = vec.CreateVector() if coupling is not None else None
        self._proj_solve = Projector(coupling, True) if coupling is not None else self._proj
        self._refine: bool | None = None  # None: measure on the next solve
        self.refinement_steps = 0  # iterative-refinement steps taken, all solves
        self.total_factorizations = 0
        self.residual_scale = 0.0  # largest start residual so far (the round-off floor's scale)
        self.seconds_refreshing = 0.0  # all refreshes (assembly, equilibration, factorisation)
        self.seconds_factorize: float | None = None  # running means, for the refresh rule
        self.seconds_iteration: float | None = None
        self._kept_used = False  # the last iteration sequence accepted a kept Jacobian's step
        self._kr = [vec.CreateVector() for _ in range(4)] if self.settings.krylov else None
        self.krylov_products = 0  # residual products of the Krylov corrections, all solves
        self._stale = False  # a Krylov correction needed over half its budget: refresh next

    def residual_norm(self) -> float:
        """Evaluate the residual at the current iterate into ``self._r``; its free-dof norm."""
        self._residual_at(self.x.vec, self._r)
        self._tmp.data = self._proj * self._r
        return Norm(self._tmp)

    def _residual_at(self, vec, out) -> None:
        """``out = R(vec)`` on all dofs."""
        self.a.Apply(vec, out)
        if self.linear is not None:
            out.data += self.linear * vec
        if self.rhs is not None:
            out.data += self.rhs.vec

    def factorize(self) -> None:
        """Assemble the Jacobian at the current iterate and factorise it.

        A Jacobian with the sparsity of the last factorisation is refactorised
        numerically only, reusing the solver's ordering and symbolic analysis
        (``Update``): for MKL PARDISO on the FSI3 Jacobian (k = 3, 54k unknowns)
        0.2 s against 1.6 s for a new factorisation; UMFPACK gains little.  The
        same sparsity in a new matrix object (a form whose contact pairs were
        found anew reallocates its matrix, whether or not the pairs changed) is
        copied into the factorised matrix and refactorised so too.
        """
        t0 = perf_counter()
        self.a.AssembleLinearization(self.x.vec)
        mat = self.a.mat
        kept = self._factorized if self._factorization is not None else None
        # the kept reference makes pybind11 hand back the same wrapper for the same matrix
        if kept is not None and mat is not kept and _same_sparsity(mat, kept):
            np.asarray(kept.CSR()[0])[:] = np.asarray(mat.CSR()[0])
            mat = kept
        same_pattern = kept is not None and mat is kept
        if self.linear is not None:
            if not same_pattern:
                self._linear_pos = _positions_within(mat, self.linear)
            np.asarray(mat.CSR()[0])[self._linear_pos] += np.asarray(self.linear.CSR()[0])
        self._equilibrate(mat)
        if same_pattern:
            self._factorization.Update()
        else:
            dofs = self.freedofs if self.coupling is None else self.coupling
            self._factorization = factorize(mat, dofs, self.solver,
                                            self.a.space.mesh.dim)
            self._factorized = mat
        self.inv = self._factorization
        self._stale = False
        self.secant.clear()
        self._refine = None
        self.total_factorizations += 1
        spent = perf_counter() - t0
        self.seconds_refreshing += spent
        self.seconds_factorize = _mean(self.seconds_factorize, spent)

    def _equilibrate(self, mat) -> None:
        """Divide each row of ``mat`` by its largest entry in place; keep the factors."""
        values, _, rowptr = mat.CSR()
        vals = np.asarray(values)
        ptr = np.asarray(rowptr).astype(np.int64)
        counts = np.diff(ptr)
        rmax = np.zeros(len(counts))
        full = counts > 0
        starts = ptr[:-1][full]
        rmax[full] = np.maximum.reduceat(np.abs(vals), starts) if len(starts) else 0.0
        scale = np.ones(len(counts))
        nonzero = rmax > 0
        scale[nonzero] = 1.0 / rmax[nonzero]
        vals *= np.repeat(scale, counts)
        self._row_scale = scale

    def apply_inverse(self, r, out) -> None:
        """``out = J^-1 r`` with the current factorisation (of the equilibrated ``D J``).

        The first solve after a factorisation measures its linear residual;
        where that is above :data:`LINEAR_RTOL` relative (an ill-conditioned
        Jacobian, a solver without refinement of its own), this and every
        later solve with the factorisation are refined iteratively,
        ``out += (D J)^-1 (D r - D J out)``, up to :data:`MAX_REFINEMENT`
        steps and while each halves the residual at least.  Where the first
        solve is accurate (Turek-Hron FSI3: 7e-11) no further product with the
        matrix is spent.
        """
        if self.coupling is not None:  # condensed: solve for the coupling dofs, then recover
            rc = self._condensed_r
            rc.data = r
            rc.data += self.a.harmonic_extension_trans * r
            self._solve_scaled(rc, out)
            out.data += self.a.harmonic_extension * out
            out.data += self.a.inner_solve * r
        else:
            self._solve_scaled(r, out)

    def _solve_scaled(self, r, out) -> None:
        """``out = (D J)^-1 D r`` on the factorised dofs, refined where needed."""
        b = self._scaled
        b.FV().NumPy()[:] = self._row_scale * r.FV().NumPy()
        out.data = self.inv * b
        if self._refine is False:
            return
        res = self._lin_res
        res.data = self._proj_solve * b
        target = LINEAR_RTOL * Norm(res)
        previous = math.inf
        for _ in range(MAX_REFINEMENT):
            res.data = b - self._factorized * out
            res.data = self._proj_solve * res
            size = Norm(res)
            if size <= target or size > 0.5 * previous:  # accurate, or refinement stagnates
                break
            self._refine = True
            out.data += self.inv * res
            self.refinement_steps += 1
            previous = size
        if self._refine is None:
            self._refine = False

    def _should_refresh(self, contraction: float, res: float, target: float,
                        iterations_left: int) -> bool:
        """The refresh rule (see :class:`NewtonSettings`) after an accepted step.

        Under the cost rule a kept factorisation that would need more
        iterations than the solve has left is refreshed whatever the cost.
        """
        s = self.settings
        if contraction >= 1.0:
            return True
        cost = s.refresh_cost if s.refresh_cost is not None else self.measured_refresh_cost
        if s.refresh == "rate" or cost is None:
            return contraction > s.slow_rate
        if contraction <= 0.0:
            return False
        needed = math.log(target / res) / math.log(contraction)
        if needed >= iterations_left:
            return True
        return needed > cost + 2

    @property
    def measured_refresh_cost(self) -> float | None:
        """Seconds of a refresh over seconds of an iteration (running means); None before
        both were timed."""
        if self.seconds_factorize is None or not self.seconds_iteration:
            return None
        return self.seconds_factorize / self.seconds_iteration

    def time_irreducible(self, repeats: int = 3) -> float:
        """Seconds of one residual evaluation plus one solve with the existing factorisation.

        The least work any implicit step can do; the run's wall time per step
        is reported against it.  Leaves the iterate unchanged.
        """
        if self.inv is None:
            self.factorize()
        best = float("inf")
        for _ in range(repeats):
            t0 = perf_counter()
            self.residual_norm()
            self.apply_inverse(self._r, self._du)
            best = min(best, perf_counter() - t0)
        return best

    def invalidate(self, pattern: bool = False) -> None:
        """Refresh the Jacobian before the next iteration (e.g. after the time step changed).

        ``pattern``: the sparsity may have changed too (e.g. new contact pairs),
        so the next factorisation starts from scratch.
        """
        self.inv = None
        self.secant.clear()
        if pattern:
            self._factorization = self._factorized = None

    def solve(self, *, time: float = 0.0, step: int = 0, rtol: float | None = None,
              restart: bool = True, reference: float | None = None,
              state_test=None) -> NewtonStats:
        """Iterate to convergence; raise :class:`NewtonDivergence` if it fails.

        ``rtol`` overrides the settings' relative tolerance for this solve, and
        ``reference`` the residual it is relative to (default: the start's).
        ``state_test(g, theta)``, where given, also ends the solve after an
        accepted step: ``g`` the next correction ``J^-1 R`` at the new iterate
        and ``theta`` < 1 the step's contraction, so that ``|g| / (1 - theta)``
        estimates the iterate's remaining error.
        A solve that fails after it iterated on a kept Jacobian (the kept
        corrections can lead the iterate where no damped step of a fresh
        one is accepted either: seen on the fish's stiff laminate) is
        restarted once from its start with a fresh Jacobian at every
        iteration; the failure is raised only if that fails too, with both
        residual histories.  ``restart=False`` raises at once: for callers
        with a cheaper remedy of their own (a load continuation halves the
        increment instead; a restart of a 3D gravity step costs up to
        ``max_iterations`` factorisations).
        """
        s = self.settings
        stats = NewtonStats()
        res = self.residual_norm()
        stats.residuals.append(res)
        self._check_finite(res, stats, time, step)
        self.residual_scale = max(self.residual_scale, res)
        target = max(s.atol, (s.rtol if rtol is None else rtol)
                     * (res if reference is None else reference),
                     s.floor_rtol * self.residual_scale)
        if res <= target:
            return stats
        if not s.reuse:
            self._iterate(stats, res, target, False, time, step, state_test)
            return stats
        start = self._start
        start.data = self.x.vec
        try:
            self._iterate(stats, res, target, True, time, step, state_test)
        except NewtonDivergence as err:
            if not restart or not self._kept_used or not math.isfinite(stats.residuals[-1]):
                raise
            self.x.vec.data = start
            self.residual_norm()
            first = list(stats.residuals)
            retry = NewtonStats(residuals=[res])
            try:
                self._iterate(retry, res, target, False, time, step, state_test)
            except NewtonDivergence as again:
                again.details["residuals_with_kept_jacobians"] = first
                again.amend(f"; also with a fresh Jacobian at every iteration (first "
                            f"attempt: {err.message})")
                raise
            stats.iterations += retry.iterations
            stats.factorizations += retry.factorizations
            stats.residuals = first + retry.residuals
            stats.restarts += 1
        return stats

    def _iterate(self, stats: NewtonStats, res: float, target: float, reuse: bool,
                 time: float, step: int, state_test=None) -> None:
        """The damped iteration from the current iterate (residual ``res`` in ``self._r``);
        ``reuse``: keep factorisations by the refresh rule, else refresh every iteration.

        ``self._g`` is the simplified correction ``J^-1 R`` at the iterate (the
        level function of the monotonicity test), ``self._du`` the step taken
        from it: ``g`` itself, or on a kept Jacobian the secant-accelerated
        step (see :class:`SecantHistory`)."""
        s = self.settings
        self._kept_used = False
        fresh = False
        # Krylov corrections on the kept factorisation: tried at this iterate, in use,
        # and whether self._du is one (a Newton step: damped, not refreshed, on failure)
        krylov_tried = krylov = krylov_step = False
        if self.inv is None or not reuse:
            self._factor(stats)
            fresh = True
        g, g_new = self._g, self._du_bar
        self.apply_inverse(self._r, g)
        self._direction(g, accelerate=reuse)
        omega = 1.0
        while res > target:
            if stats.iterations >= s.max_iterations:
                raise NewtonDivergence(f"no convergence in {s.max_iterations} iterations",
                                       time=time, step=step, residuals=stats.residuals)
            norm_g = Norm(g)
            if Norm(self._du) <= s.utol * Norm(self.x.vec):
                break  # the correction is at round-off: the residual is its noise floor
            stats.iterations += 1
            self._x0.data = self.x.vec
            while True:
                t_it = perf_counter()
                self.x.vec.data = self._x0 - omega * self._du
                new = self.residual_norm()
                if new <= target:  # converged: no monotonicity test (and no solve) needed
                    contraction = 0.0
                    break
                if math.isfinite(new):
                    self.apply_inverse(self._r, g_new)
                    self.seconds_iteration = _mean(self.seconds_iteration,
                                                   perf_counter() - t_it)
                    contraction = Norm(g_new) / max(norm_g, 1e-300)
                    if contraction < 1 - omega / 4:
                        break
                if self._accelerated:  # the secant step failed: the plain one first
                    self.secant.clear()
                    self._direction(g, accelerate=False)
                    continue
                if krylov_step and omega <= KRYLOV_MIN_DAMPING:  # refresh after all
                    krylov = krylov_step = False
                if not (fresh or krylov_step):  # an old Jacobian's chord step failed
                    self.x.vec.data = self._x0
                    self.residual_norm()
                    if s.krylov and reuse and not krylov_tried and not self._stale:
                        krylov_tried = True
                        if self._krylov_direction(g):
                            krylov = krylov_step = True
                            continue
                    # refresh it at the last accepted iterate
                    self._factor(stats)
                    fresh = True
                    self.apply_inverse(self._r, g)
                    self._direction(g, accelerate=False)
                    norm_g = Norm(g)
                    continue
                omega *= 0.5
                if omega < s.min_damping:
                    if res <= s.stall_rtol * stats.residuals[0]:
                        self.x.vec.data = self._x0  # at the noise floor: keep the last iterate
                        self.invalidate()
                        return
                    stats.residuals.append(new)
                    self._check_finite(new, stats, time, step)
                    raise NewtonDivergence(
                        "no acceptable step along the Newton direction (damping exhausted)",
                        time=time, step=step, residuals=stats.residuals)
            if not fresh:
                self._kept_used = True  # the iterate moved along a kept Jacobian's step
            stats.residuals.append(new)
            res = new
            krylov_tried = False
            omega = min(1.0, 2 * omega)
            if res <= target:
                break
            if state_test is not None and 0.0 < contraction < 1.0 \
                    and state_test(g_new, contraction):
                break
            if reuse:  # a secant pair of the kept factorisation
                self.secant.add(self.x.vec, self._x0, g_new, g)
            wants = not reuse or self._stale or self._should_refresh(
                contraction, res, target, s.max_iterations - stats.iterations)
            g.data = g_new
            krylov_step = False
            if reuse and s.krylov and (krylov or wants) and not self._stale:  # before a refresh
                krylov_step = krylov_tried = self._krylov_direction(g)
                krylov = krylov or krylov_step
            if krylov_step:
                fresh = False
            elif wants:
                self._factor(stats)
                fresh, krylov = True, False
                self.apply_inverse(self._r, g)
                self._direction(g, accelerate=False)
            else:
                fresh = False
                self._direction(g, accelerate=True)

    def _krylov_direction(self, g) -> bool:
        """``self._du`` = the GMRES solution of ``S J du = g`` at the current iterate
        (``J`` its Jacobian, applied by differences of the residual in ``self._r``; ``S``
        the kept factorisation's inverse; ``g = S R``); False where GMRES did not reach
        ``krylov_rtol`` within ``krylov`` products."""
        s = self.settings
        x = self.x.vec
        base, v, xv, jv = self._kr
        base.data = self._r
        scale = 1.0 + Norm(x)

        def apply(arr):
            v.FV().NumPy()[:] = arr
            h = DIFFERENCE_STEP * scale / max(float(np.linalg.norm(arr)), 1e-300)
            xv.data = x + h * v
            self._residual_at(xv, jv)
            jv.data -= base
            jv.data *= 1.0 / h
            self.apply_inverse(jv, v)
            return v.FV().NumPy().copy()

        du, rel, products = gmres(apply, g.FV().NumPy().copy(), s.krylov_rtol, s.krylov)
        self.krylov_products += products
        self._stale = products > s.krylov // 2  # the kept Jacobian has drifted far
        if not (rel <= s.krylov_rtol and np.all(np.isfinite(du))):
            return False
        self._du.FV().NumPy()[:] = du
        self._accelerated = False
        return True

    def _direction(self, g, accelerate: bool) -> None:
        """The step ``self._du`` from the simplified correction ``g``: ``g`` itself, or
        (``accelerate``, a kept factorisation with secant pairs) the secant step."""
        self._accelerated = accelerate and self.secant.apply(g, self._du)
        if not self._accelerated:
            self._du.data = g

    def _factor(self, stats: NewtonStats) -> None:
        self.factorize()
        stats.factorizations += 1

    def _check_finite(self, res: float, stats: NewtonStats, time: float, step: int) -> None:
        if not math.isfinite(res):
            raise NewtonDivergence("residual is not finite (NaN or overflow)", time=time,
                                   step=step, residuals=stats.residuals)


#: The damping below which a failing Krylov step gives way to a refreshed Jacobian.
KRYLOV_MIN_DAMPING = 0.25
#: Relative step of the residual differences that apply the Jacobian (sqrt of the
#: double-precision epsilon, times 1 + |x| over |v|).
DIFFERENCE_STEP = 1.5e-8


def gmres(apply, b: np.ndarray, rtol: float, maxiter: int) -> tuple[np.ndarray, float, int]:
    """GMRES for ``apply(x) = b`` from ``x = 0``: the iterate, its relative residual and
    the products spent (at most ``maxiter``; stops below ``rtol``)."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0 or maxiter < 1:
        return np.zeros_like(b), 0.0 if beta == 0.0 else 1.0, 0
    basis = [b / beta]
    hess = np.zeros((maxiter + 1, maxiter))
    for k in range(maxiter):
        w = apply(basis[k])
        for j in range(k + 1):  # modified Gram-Schmidt
            hess[j, k] = basis[j] @ w
            w -= hess[j, k] * basis[j]
        hess[k + 1, k] = np.linalg.norm(w)
        rhs = np.zeros(k + 2)
        rhs[0] = beta
        y, *_ = np.linalg.lstsq(hess[:k + 2, :k + 1], rhs, rcond=None)
        rel = float(np.linalg.norm(hess[:k + 2, :k + 1] @ y - rhs)) / beta
        if rel <= rtol or hess[k + 1, k] <= 1e-14 * beta:
            break
        basis.append(w / hess[k + 1, k])
    return np.column_stack(basis[:k + 1]) @ y, rel, k + 1


def _same_sparsity(a, b) -> bool:
    """Whether the sparse matrices ``a`` and ``b`` have the same pattern (rows and columns)."""
    if a.nze != b.nze or a.height != b.height:
        return False
    _, ca, ra = a.CSR()
    _, cb, rb = b.CSR()
    return bool(np.array_equal(np.asarray(ra), np.asarray(rb))
                and np.array_equal(np.asarray(ca), np.asarray(cb)))


def _positions_within(mat, part) -> np.ndarray:
    """The index in ``mat``'s CSR values of each entry of ``part`` (same dimensions, its
    pattern within ``mat``'s)."""
    def keys(m):
        _, cols, ptr = m.CSR()
        ptr = np.asarray(ptr).astype(np.int64)
        rows = np.repeat(np.arange(len(ptr) - 1, dtype=np.int64), np.diff(ptr))
        return rows * m.width + np.asarray(cols).astype(np.int64)

    whole, sub = keys(mat), keys(part)
    order = np.argsort(whole, kind="stable")
    found = order[np.minimum(np.searchsorted(whole[order], sub), len(whole) - 1)]
    if not np.array_equal(whole[found], sub):
        raise ValueError("the linear part's sparsity pattern is not within the Jacobian's")
    return found


def _mean(previous: float | None, value: float, weight: float = 0.2) -> float:
    """Running mean of a timing (exponential, so it follows a changing machine load)."""
    return value if previous is None else (1 - weight) * previous + weight * value


class SecantHistory:
    """Secant pairs of a kept factorisation: Anderson acceleration of the chord iteration.

    On a kept Jacobian ``J0`` Newton's iteration is the fixed-point iteration
    ``x <- x - g(x)``, ``g = J0^-1 R``, which contracts only linearly once the
    state has moved away from where ``J0`` was assembled.  Each accepted step
    gives a pair ``(dx, dg)`` of iterate and correction differences (a residual
    and a solve that were spent anyway: no extra work).  From the last
    ``size`` pairs the step is the least-squares secant step
    ``du = g - dG c + dX c``, ``c = argmin |g - dG c|`` (Anderson's type-II
    update; with exact pairs of a linear residual the exact Newton step on
    their span).  The pairs do not depend on the load or the old time level
    (constants of the residual cancel in the differences), so they are kept
    across the solves of a time stepping until the factorisation changes:
    the kept Jacobian is thus corrected by what the last steps measured, and
    refreshed less often.  A step that fails the monotonicity test is
    retried as the plain chord step, the pairs dropped.
    """

    #: pairs whose columns are this close to linearly dependent are left out
    RCOND = 1e-10

    def __init__(self, size: int, freedofs):
        self.size = size
        self._free = np.array(list(freedofs), dtype=bool) if size else None
        self._dx: list[np.ndarray] = []
        self._dg: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._dx)

    def clear(self) -> None:
        self._dx.clear()
        self._dg.clear()

    def add(self, x, x0, g, g0) -> None:
        """Store the pair ``(x - x0, g - g0)`` of two iterates (NGSolve vectors)."""
        if not self.size:
            return
        free = self._free
        dx_a = x.FV().NumPy()[free] - x0.FV().NumPy()[free]
        dg_a = g.FV().NumPy()[free] - g0.FV().NumPy()[free]
        if not (np.all(np.isfinite(dg_a)) and np.any(dg_a)):
            return
        self._dx.append(dx_a)
        self._dg.append(dg_a)
        if len(self._dx) > self.size:
            del self._dx[0], self._dg[0]

    def apply(self, g, out) -> bool:
        """``out`` = the secant step from the correction ``g``; False (``out``
        untouched) when there are no pairs."""
        if not self._dx:
            return False
        free = self._free
        g_a = g.FV().NumPy()[free]
        dG = np.column_stack(self._dg)
        scale = np.linalg.norm(dG, axis=0)
        c, *_ = np.linalg.lstsq(dG / scale, g_a, rcond=self.RCOND)
        c /= scale
        step = g_a - dG @ c + np.column_stack(self._dx) @ c
        if not np.all(np.isfinite(step)):
            return False
        arr = out.FV().NumPy()
        arr[:] = 0.0
        arr[free] = step
        return True

