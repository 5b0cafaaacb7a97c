"""Quantities of interest: point values and periodic statistics."""

from __future__ import annotations

import math

import numpy as np


class PointEvaluator:
    """Evaluate a field at a fixed point of the reference configuration.

    The mesh point is located once; ALE fields live on the undeformed mesh,
    so a material point keeps its reference coordinates.
    """

    def __init__(self, mesh, point):
        self.point = tuple(float(c) for c in point)
        self._mip = mesh(*self.point)

    def __call__(self, cf) -> np.ndarray:
        return np.atleast_1d(np.asarray(cf(self._mip), dtype=float)).ravel()


def _extrema(t: np.ndarray, f: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the strict local maxima (or minima), refined by a parabola."""
    g = f if kind == "max" else -f
    i = np.where((g[1:-1] > g[:-2]) & (g[1:-1] >= g[2:]))[0] + 1
    tt, vv = [], []
    for k in i:
        y0, y1, y2 = g[k - 1], g[k], g[k + 1]
        den = y0 - 2 * y1 + y2
        s = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        h = 0.5 * (t[k + 1] - t[k - 1])
        tt.append(t[k] + s * h)
        vv.append(y1 - 0.25 * (y0 - y2) * s)
    vv = np.array(vv)
    return np.array(tt), (vv if kind == "max" else -vv)


def periodic_statistics(t, f, min_relative_amplitude: float = 1e-6) -> dict[str, float]:
    """Mean, amplitude and frequency over the last full period of ``f(t)``.

    The last full period runs between the last two local maxima; over it
    ``mean = (max + min) / 2`` and ``amplitude = (max - min) / 2`` (the
    Turek-Hron convention), and ``frequency = 1 / period``.  Series that do
    not oscillate (fewer than two maxima, or an amplitude below
    ``min_relative_amplitude`` of the mean) give NaN for the frequency and
    the mean/amplitude of the whole last half of the series.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    nan = float("nan")
    if len(t) < 3:
        v = float(f[-1]) if len(f) else nan
        return {"mean": v, "amplitude": 0.0 if len(f) else nan, "frequency": nan}
    tmax, _ = _extrema(t, f, "max")
    if len(tmax) >= 2:
        t0, t1 = tmax[-2], tmax[-1]
        window = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
        _, vmax = _extrema(t, f, "max")
        tmin, vmin = _extrema(t, f, "min")
        inside = (tmin > t0) & (tmin < t1)
        hi = max(vmax[-1], vmax[-2])
        lo = vmin[inside].min() if inside.any() else f[window].min()
        amp = 0.5 * (hi - lo)
        mean = 0.5 * (hi + lo)
        if amp > min_relative_amplitude * max(abs(mean), 1e-300):
            return {"mean": float(mean), "amplitude": float(amp), "frequency": 1.0 / (t1 - t0)}
    tail = f[len(f) // 2:]
    return {"mean": float(0.5 * (tail.max() + tail.min())),
            "amplitude": float(0.5 * (tail.max() - tail.min())), "frequency": nan}


def relative_error(value: float | None, reference: float | None) -> float:
    """|value - reference| / |reference| (NaN where either is missing)."""
    if value is None or reference is None or reference == 0 or not math.isfinite(value):
        return float("nan")
    return abs(value - reference) / abs(reference)
