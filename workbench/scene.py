"""What a scene offers the CLI, the service and the studies."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .params import as_dict, make_config, specs
from .result import Result

#: Progress callback: ``progress(t, t_end)``, simulated time over end time.  It may
#: raise :class:`workbench.errors.Cancelled` to stop the solve.
Progress = Callable[[float, float], None]


@dataclass(frozen=True)
class Scene:
    """A registered scene.

    Attributes
    ----------
    name:
        Scene name used on the command line and over HTTP.
    summary:
        One line on what it models.
    config:
        Frozen dataclass type of its parameters (fields made with
        :func:`workbench.params.param`).
    run:
        ``run(config, progress=None, out_dir=None) -> Result``; raises
        :class:`workbench.errors.NumericalError` (with ``.result`` attached) on failure.
    headline:
        Quantity keys shown in sweep tables, given the config (they can depend
        on e.g. whether a case is steady or periodic).
    coarse:
        Parameter values of a quick, coarse run (smoke tests, examples).
    ladder:
        ``ladder(base) -> LadderSpec``: the discretisation ladder of the
        scene's accuracy study (:mod:`workbench.ladder`), or None.
    """

    name: str
    summary: str
    config: type
    run: Callable[..., Result]
    headline: Callable[[Any], tuple[str, ...]]
    coarse: Mapping[str, Any] = field(default_factory=dict)
    ladder: Callable[[dict], Any] | None = None

    def make_config(self, values: dict[str, Any] | None = None):
        """Validated config from raw values; raises InputError."""
        return make_config(self.config, values)

    def schema(self) -> dict[str, Any]:
        """Parameter schema (defaults, units, ranges) for the CLI and HTTP."""
        return {"name": self.name, "summary": self.summary,
                "parameters": [s.to_dict() for s in specs(self.config)]}

    def params_of(self, config) -> dict[str, Any]:
        return as_dict(config)

    def execute(self, values: dict[str, Any] | None = None, progress: Progress | None = None,
                out_dir: str | Path | None = None) -> Result:
        """Validate ``values`` and run."""
        return self.run(self.make_config(values), progress=progress, out_dir=out_dir)
