"""The result of a run: quantities, time series and metadata, with HDF5 I/O."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def _clean(value: Any) -> Any:
    """JSON-safe copy: NaN/inf become None, numpy scalars become Python numbers."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass
class Result:
    """Outcome of one scene run.

    Attributes
    ----------
    scene:
        Scene name.
    params:
        Parameter values the run used.
    quantities:
        Headline scalars (SI units; ``None`` where a quantity could not be
        computed, e.g. a frequency from a run shorter than one period).
    series:
        Time series as 1-D arrays of equal length; ``series["time"]`` holds
        the times.  Steady runs hold one entry.
    metadata:
        ndof, wall time, versions, solver statistics.
    status:
        ``"succeeded"``, ``"failed"`` or ``"interrupted"`` (SIGINT/SIGTERM; the
        steps done are kept).
    error:
        For failed runs, the typed reason (``NumericalError.to_dict()``); for
        interrupted ones the time and step reached.
    """

    scene: str
    params: dict[str, Any]
    quantities: dict[str, float | None] = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    status: str = "succeeded"
    error: dict[str, Any] | None = None

    @property
    def wall_time_s(self) -> float:
        return float(self.metadata.get("wall_time_s", float("nan")))

    @property
    def ndof(self) -> int:
        return int(self.metadata.get("ndof", 0))

    def summary(self) -> dict[str, Any]:
        """The CLI's JSON object: scene, params, quantities, wall_time_s, ndof, status."""
        out = {"scene": self.scene, "params": self.params, "quantities": self.quantities,
               "wall_time_s": self.wall_time_s, "ndof": self.ndof, "status": self.status}
        if self.error is not None:
            out["error"] = self.error
        return _clean(out)

    def to_hdf5(self, path: str | Path) -> Path:
        """Write the result to an HDF5 file (series as datasets, the rest as JSON attributes)."""
        import h5py

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(path, "w") as f:
            f.attrs["scene"] = self.scene
            f.attrs["status"] = self.status
            f.attrs["params"] = json.dumps(_clean(self.params))
            f.attrs["quantities"] = json.dumps(_clean(self.quantities))
            f.attrs["metadata"] = json.dumps(_clean(self.metadata))
            f.attrs["error"] = json.dumps(_clean(self.error))
            g = f.create_group("series")
            for name, values in self.series.items():
                g.create_dataset(name, data=np.asarray(values, dtype=float))
        return path

    @classmethod
    def from_hdf5(cls, path: str | Path) -> Result:
        """Read a result written by :meth:`to_hdf5`."""
        import h5py

        with h5py.File(path, "r") as f:
            series = {k: np.array(v) for k, v in f["series"].items()}
            return cls(scene=str(f.attrs["scene"]), params=json.loads(f.attrs["params"]),
                       quantities=json.loads(f.attrs["quantities"]), series=series,
                       metadata=json.loads(f.attrs["metadata"]), status=str(f.attrs["status"]),
                       error=json.loads(f.attrs["error"]))
