"""Turning a request into validated jobs before anything is queued.

Every job of a sweep is validated with the scene's ``make_config`` up front; a
single bad value rejects the whole sweep, so nothing of it is enqueued.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

from .store import JobSpec


class RequestError(Exception):
    """A request that names an unknown scene, a bad parameter or value, or a bad sweep shape.

    ``loc`` is where in the request body the problem is (FastAPI style), the
    other attributes follow :class:`workbench.errors.InputError`.
    """

    def __init__(self, loc: Sequence[str | int], message: str, param: str | None = None,
                 value: Any = None, allowed: str | None = None):
        super().__init__(message)
        self.loc = list(loc)
        self.message = message
        self.param = param
        self.value = value
        self.allowed = allowed

    def to_dict(self) -> dict[str, Any]:
        """One entry of the 422 answer's ``detail`` list (every value JSON-safe and short)."""
        return {"loc": ["body", *(shorten(p) for p in self.loc)], "msg": shorten(self.message, 300),
                "type": "invalid_parameter", "param": shorten(self.param),
                "value": shorten(self.value), "allowed": shorten(self.allowed, 2000)}


def shorten(value: Any, limit: int = 60) -> Any:
    """``value`` made safe to quote in an answer: JSON-encodable and short.

    Booleans, ``None``, finite numbers (integers of at most 18 digits) and
    short strings stay as they are; a long string is cut to ``limit``
    characters (with ``...``), a lone surrogate is written as its escape, a
    non-finite number or an overlong integer or anything else becomes its
    shortened ``repr``.
    """
    from workbench.errors import short_repr

    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value if abs(value) < 10**18 else short_repr(value, limit)
    if isinstance(value, float):
        return value if math.isfinite(value) else short_repr(value, limit)
    if isinstance(value, str):
        text = value.encode("utf-8", "backslashreplace").decode("utf-8")
        return text if len(text) <= limit else text[:limit] + "..."
    if isinstance(value, list) and len(value) <= 4:
        return [shorten(v, limit) for v in value]
    return short_repr(value, limit).encode("utf-8", "backslashreplace").decode("utf-8")


def scenes() -> dict:
    """The registered scenes (:func:`workbench.scene.scenes`), loaded on first use."""
    from workbench.scene import scenes as registered

    return registered()


def find_scene(name: str):
    """The scene called ``name``; :class:`RequestError` at ``scene`` otherwise."""
    from workbench.errors import InputError, short_repr
    from workbench.scene import get_scene

    try:
        return get_scene(name)
    except InputError as err:
        raise RequestError(["scene"], f"unknown scene {short_repr(name)}: allowed is "
                           f"{err.allowed}",
                           "scene", name, err.allowed) from None


def _job(scene, values: Mapping[str, Any], varied: Sequence[str], where,
         max_steps: float | None = None, steps_loc: Sequence[str] = ("params",)) -> JobSpec:
    from workbench.errors import InputError

    try:
        cfg = scene.make_config(dict(values), strict=True)
    except InputError as err:
        raise RequestError(where(err.param), str(err), err.param, err.value, err.allowed) from None
    if max_steps is not None:
        _check_steps(cfg, max_steps, list(steps_loc))
    params = scene.params_of(cfg)
    return JobSpec(scene=scene.name, params=params, varied={k: params[k] for k in varied},
                   headline=list(scene.headline(cfg)))


def time_steps(cfg) -> float:
    """The time steps a run of ``cfg`` takes (its end time over its step; 0 if steady)."""
    if getattr(cfg, "steady", True) or not hasattr(cfg, "t_end"):
        return 0.0
    try:
        return cfg.t_end / cfg.time_step
    except (ZeroDivisionError, OverflowError):
        return math.inf


def _check_steps(cfg, max_steps: float, loc: Sequence[str | int]) -> None:
    """Refuse a run of more than ``max_steps`` time steps before it is queued."""
    steps = time_steps(cfg)
    if not steps <= max_steps:
        raise RequestError(loc, f"the run would take {steps:.3g} time steps, at most "
                           f"{max_steps:g} are allowed (--max-steps): a shorter end time "
                           "or a longer time step", None, shorten(steps),
                           f"at most {max_steps:g} time steps")


def _check_value(scene, name: str, value: Any, loc: Sequence[str | int]) -> None:
    """Validate one parameter value alone (its type, range and choices)."""
    from workbench.errors import InputError, UnknownParameter
    from workbench.params import specs

    by_name = {s.name: s for s in specs(scene.config)}
    try:
        if name not in by_name:
            raise UnknownParameter(name, value, sorted(by_name))
        by_name[name].convert(value, strict=True)
    except InputError as err:
        raise RequestError(loc, str(err), err.param, err.value, err.allowed) from None


def plan_job(scene_name: str, params: Mapping[str, Any],
             max_steps: float | None = None) -> JobSpec:
    """The validated job of ``POST /jobs`` (of at most ``max_steps`` time steps)."""
    scene = find_scene(scene_name)
    return _job(scene, params, (), lambda p: ["params", p], max_steps)


def plan_sweep(scene_name: str, base: Mapping[str, Any], vary: Mapping[str, Sequence[Any]],
               max_jobs: int, max_steps: float | None = None) -> list[JobSpec]:
    """The validated jobs of ``POST /sweeps``: the cartesian product of ``vary`` over ``base``.

    Raises :class:`RequestError` for an unknown scene, an empty ``vary`` or an
    empty value list, more than ``max_jobs`` jobs, or any job whose parameters
    the scene rejects (naming the parameter, the value and what is allowed).
    """
    scene = find_scene(scene_name)
    if not vary:
        raise RequestError(["vary"], "empty sweep: 'vary' must name at least one parameter "
                           "with a list of values (use POST /jobs for a single run)")
    for name, values in vary.items():
        if len(values) == 0:
            raise RequestError(["vary", name], f"empty sweep: no values given for "
                               f"parameter '{name}'", name, [], "a non-empty list of values")
    total = 1
    for values in vary.values():  # stop multiplying once over the cap: no huge numbers
        total *= len(values)
        if total > max_jobs:
            count = math.prod(len(v) for v in vary.values()) if len(vary) <= 8 else None
            size = (f"{count} jobs" if count is not None and count < 10**18
                    else f"more than {max_jobs} jobs")
            raise RequestError(["vary"], f"sweep too large: {size}, at most {max_jobs} "
                               "are allowed per sweep", None, shorten(count),
                               f"at most {max_jobs} jobs")
    names = list(vary)
    for name, value in base.items():  # base values that vary shadows: checked on their own
        if name in vary:
            _check_value(scene, name, value, ["base", name])

    def where(combo):
        def loc(param):
            if param in vary:
                return ["vary", param, combo[names.index(param)]]
            return ["base", param]
        return loc

    jobs = []
    for combo in itertools.product(*(range(len(vary[n])) for n in names)):
        values = dict(base)
        values.update({n: vary[n][i] for n, i in zip(names, combo, strict=True)})
        # a job too long: the combination of the varied values makes it so
        jobs.append(_job(scene, values, names, where(combo), max_steps, ("vary",)))
    return jobs
