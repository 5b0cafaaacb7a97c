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


class SpatialPoints:
    """Evaluate fields at fixed points of the *current* (spatial) configuration.

    An ALE field lives on the reference mesh; the material point X now at
    the spatial point x solves X + d(X) = x, found by the fixed-point
    iteration X <- x - d(X) from X = x (it converges where |grad d| < 1,
    i.e. wherever the mesh map is invertible with room to spare).  Points
    whose X lies outside the material ``fluid`` are reported as not in the
    fluid, as a field exported in the spatial frame has no fluid value there.
    """

    ITERATIONS = 30

    def __init__(self, mesh, points, fluid: str = "fluid", tol: float = 1e-9):
        self.x = np.asarray(points, dtype=float).reshape(-1, 2)
        self.tol, self.fluid = tol, fluid
        self.bind(mesh)

    def bind(self, mesh) -> None:
        """Sample on ``mesh`` from now on (e.g. a remeshed one)."""
        from ngsolve import VOL

        self.mesh = mesh
        self._in_fluid = np.array([el.mat == self.fluid for el in mesh.Elements(VOL)])

    def locate(self, d):
        """Mesh points of the reference positions of the sample points, and a mask of those
        not in the fluid (or outside the mesh)."""
        X = self.x.copy()
        for _ in range(self.ITERATIONS):
            mp = self.mesh(X[:, 0], X[:, 1])
            inside = mp["nr"] >= 0
            disp = np.zeros_like(X)
            disp[inside] = np.asarray(d(mp[inside])).reshape(-1, 2)
            new = self.x - disp
            step = np.max(np.abs(new - X)) if len(X) else 0.0
            X = new
            if step < self.tol:
                break
        mp = self.mesh(X[:, 0], X[:, 1])
        out = (mp["nr"] < 0) | ~self._in_fluid[np.maximum(mp["nr"], 0)]
        return mp, out

    def values(self, d, cf) -> np.ndarray:
        """``cf`` at the sample points (rows; NaN where not in the fluid)."""
        mp, out = self.locate(d)
        keep = ~out
        vals = np.full((len(self.x), cf.dim), np.nan)
        if keep.any():
            vals[keep] = np.asarray(cf(mp[keep])).reshape(-1, cf.dim)
        return vals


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


def _fundamental_period(t: np.ndarray, f: np.ndarray) -> float | None:
    """The fundamental period of the end of ``f(t)``, from its autocorrelation.

    The last quarter of the series (the last half if the quarter holds no
    two periods) is resampled uniformly and a linear trend removed; the
    period is the first lag, past the first sign change of the
    autocorrelation, at which it has a local maximum of at least half the
    zero-lag value.  Unlike the spacing of successive maxima this does not
    mistake a secondary hump (the Turek-Hron FSI2 lift has two per period)
    for a period.  None when the series does not repeat.
    """
    for fraction in (0.25, 0.5):
        sel = t >= t[-1] - fraction * (t[-1] - t[0])
        period = _autocorrelation_period(t[sel], f[sel])
        if period is not None:
            return period
    return None


def _autocorrelation_period(t: np.ndarray, f: np.ndarray) -> float | None:
    n = len(t)
    if n < 8:
        return None
    tu = np.linspace(t[0], t[-1], n)
    g = np.interp(tu, t, f)
    g = g - np.polyval(np.polyfit(tu - tu[0], g, 1), tu - tu[0])
    g0 = float(g @ g) / n
    if g0 <= 0.0:
        return None
    spectrum = np.fft.rfft(g, 2 * n)
    ac = np.fft.irfft(spectrum * spectrum.conj(), 2 * n)[: n // 2]
    ac = ac / (n - np.arange(n // 2)) / g0
    below = np.where(ac < 0.0)[0]  # a period is looked for only past the first decorrelation
    if not len(below):
        return None
    peaks = np.where((ac[1:-1] > ac[:-2]) & (ac[1:-1] >= ac[2:]) & (ac[1:-1] > 0.5))[0] + 1
    peaks = peaks[peaks > below[0]]
    if not len(peaks):
        return None
    k = peaks[0]
    y0, y1, y2 = ac[k - 1], ac[k], ac[k + 1]
    den = y0 - 2 * y1 + y2
    return (k + (0.5 * (y0 - y2) / den if den != 0 else 0.0)) * (tu[1] - tu[0])


def periodic_statistics(t, f, min_relative_amplitude: float = 1e-6) -> dict[str, float]:
    """Mean, amplitude and frequency over the last full period of ``f(t)``.

    The last full period runs between the last two principal maxima -- the
    highest maximum within a fundamental period (:func:`_fundamental_period`),
    so secondary humps are skipped; over it ``mean = (max + min) / 2`` and
    ``amplitude = (max - min) / 2`` (the Turek-Hron convention), and
    ``frequency = 1 / period``.  Series that do not oscillate (no repeating
    pattern, or an amplitude below ``min_relative_amplitude`` of the mean)
    give NaN for the frequency and the mean/amplitude of the whole last half
    of the series.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    nan = float("nan")
    if len(t) < 3:
        v = float(f[-1]) if len(f) else nan
        return {"mean": v, "amplitude": 0.0 if len(f) else nan, "frequency": nan}
    tmax, vmax = _extrema(t, f, "max")
    window = _last_period(tmax, vmax, t[-1], _fundamental_period(t, f))
    if window is not None:
        (t0, v0), (t1, v1) = window
        tmin, vmin = _extrema(t, f, "min")
        inside = (tmin > t0) & (tmin < t1)
        span = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
        hi = max(v0, v1)
        lo = vmin[inside].min() if inside.any() else f[span].min()
        amp = 0.5 * (hi - lo)
        mean = 0.5 * (hi + lo)
        if amp > min_relative_amplitude * max(abs(mean), 1e-300):
            return {"mean": float(mean), "amplitude": float(amp),
                    "frequency": float(1.0 / (t1 - t0))}
    tail = f[len(f) // 2:]
    return {"mean": float(0.5 * (tail.max() + tail.min())),
            "amplitude": float(0.5 * (tail.max() - tail.min())), "frequency": nan}


def crossing_frequency(t, f, band: float = 0.5) -> float:
    """Frequency of ``f(t)`` from the crossings of its mean, for windows of a few periods.

    The crossing times of ``f`` through its (trapezoidal) mean over the
    samples are found by linear interpolation.  A crossing counts only once
    ``f`` has gone on past ``band`` times its half range (half the peak to
    peak) on the other side, and it is the last crossing before that
    (hysteresis): the wiggles of harmonics about the mean, such as a square
    drive's overshoot after each switch, add none.  Where fewer than two
    crossings get past the band (a drift larger than the oscillation), every
    crossing counts.  The frequency is the
    number of full periods between the first and last upward crossings over
    their time span, or, with fewer than two upward crossings, half the
    number of half-periods between the first and last crossing of either
    sense over theirs.  Unlike :func:`periodic_statistics` it needs no
    repeating pattern of several periods (its autocorrelation needs lags up
    to a period within half the window), so it serves the one or two cycles
    after a ramp.  NaN when ``f`` crosses its mean fewer than twice.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    if len(t) < 3 or t[-1] <= t[0]:
        return float("nan")
    g = f - np.trapezoid(f, t) / (t[-1] - t[0])
    level = band * 0.5 * (g.max() - g.min())
    crossings, ups = [], []
    side, last = 0, None  # the side of the band last left (+1 above, -1 below), the crossing
    for k in range(len(g)):
        if k > 0 and np.signbit(g[k - 1]) != np.signbit(g[k]):
            last = t[k - 1] - g[k - 1] * (t[k] - t[k - 1]) / (g[k] - g[k - 1])
        now = 1 if g[k] > level else -1 if g[k] < -level else 0
        if now and now != side:
            # the first exit counts a crossing before it: the window began on the other side
            if last is not None:
                crossings.append(last)
                if now > 0:
                    ups.append(last)
            side, last = now, None
    if len(crossings) < 2:
        # a drift larger than the oscillation keeps it inside the band: every crossing counts
        return float("nan") if band == 0 else crossing_frequency(t, f, band=0.0)
    if len(ups) >= 2:
        return float((len(ups) - 1) / (ups[-1] - ups[0]))
    return float(0.5 * (len(crossings) - 1) / (crossings[-1] - crossings[0]))


def _last_period(tmax, vmax, t_end: float, period: float | None):
    """The last two principal maxima ``((t0, v0), (t1, v1))``, or None.

    Without a fundamental period these are simply the last two maxima.
    """
    if len(tmax) < 2:
        return None
    if period is None:
        return (tmax[-2], vmax[-2]), (tmax[-1], vmax[-1])

    def highest(lo: float, hi: float):
        sel = np.where((tmax >= lo) & (tmax <= hi))[0]
        return None if not len(sel) else sel[np.argmax(vmax[sel])]

    i1 = highest(t_end - 1.1 * period, t_end)
    if i1 is None:
        return None
    i0 = highest(tmax[i1] - 1.25 * period, tmax[i1] - 0.75 * period)
    if i0 is None:
        return None
    return (tmax[i0], vmax[i0]), (tmax[i1], vmax[i1])


def relative_error(value: float | None, reference: float | None) -> float:
    """|value - reference| / |reference| (NaN where either is missing, or the reference 0)."""
    if value is None or reference is None or reference == 0 or not math.isfinite(value):
        return float("nan")
    return abs(value - reference) / abs(reference)


def format_number(value, spec: str = ".6g") -> str:
    """``value`` formatted with ``spec`` for a table; ``-`` for None and a non-finite
    number, a string (or bool) as it is."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, (str, bool)):
        return str(value)
    return format(value, spec)
