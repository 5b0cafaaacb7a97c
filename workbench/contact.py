"""Contact between solid surfaces: the gap monitor (penalty contact: :mod:`workbench.solid`).

:class:`GapMonitor` watches pairs of solid boundaries that may come into
contact (the facing walls of neighbouring chambers of an inflated actuator)
and measures their signed gap in the current configuration.  A run that
would need contact stops with :class:`~workbench.errors.ContactRequired`
(time, step, which pair, the gap, where) instead of returning walls that
pass through each other.

The gap of a pair ``(A, B)`` is, over sample points ``x_a`` of the deformed
boundary A, ``min (x_a - x_b) . n_b``, ``x_b`` the nearest sample point of
the deformed boundary B and ``n_b`` B's current outward unit normal there
(Nanson's formula on the surface deformation gradient).  Positive while the
surfaces are apart; zero at touching; negative when they interpenetrate.
The sample points are the boundary elements' integration points, so the
resolution is a fraction of the boundary element size.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import ContactRequired


@dataclass(frozen=True)
class GapReading:
    """The smallest gap of one pair: its value (m) and the point of A (reference coords)."""

    pair: str
    gap: float
    where: tuple[float, ...]


class GapMonitor:
    """Signed gaps between pairs of solid boundaries of one mesh.

    Parameters
    ----------
    mesh:
        The (curved) NGSolve mesh.
    pairs:
        Name to ``(regex_a, regex_b)``: two boundaries with outward normals
        facing each other.
    materials:
        Regex of the solid regions the boundaries belong to (orients the normals).
    min_gap:
        :meth:`check` raises when a gap falls to or below this value (m).
    order:
        Integration order of the sample points on each boundary element.
    """

    def __init__(self, mesh, pairs: Mapping[str, tuple[str, str]], materials: str,
                 min_gap: float = 0.0, order: int = 6):
        from ngsolve import BND, ET, CoefficientFunction, IntegrationRule, x, y, z

        self.mesh, self.dim, self.min_gap = mesh, mesh.dim, float(min_gap)
        et = ET.SEGM if self.dim == 2 else ET.TRIG
        self._pts = mesh.MapToAllElements({et: IntegrationRule(et, order)}, BND)
        coords = CoefficientFunction((x, y) if self.dim == 2 else (x, y, z))
        X = np.asarray(coords(self._pts)).reshape(-1, self.dim)
        self._X = X
        self.pairs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        from .kinematics import outward_normal

        self._N = outward_normal(mesh, "|".join(f"{a}|{b}" for a, b in pairs.values()),
                                 materials)
        for name, (ra, rb) in pairs.items():
            masks = []
            for regex in (ra, rb):
                cf = mesh.BoundaryCF({regex: 1.0}, default=0.0)
                m = np.asarray(cf(self._pts)).ravel() > 0.5
                if not m.any():
                    raise ValueError(f"gap pair {name!r}: no boundary matches {regex!r}")
                masks.append(m)
            self.pairs[name] = (masks[0], masks[1])

    def readings(self, d) -> list[GapReading]:
        """The smallest gap of every pair for the displacement ``d`` (None: undeformed)."""
        from scipy.spatial import cKDTree

        from .kinematics import area_vector

        X = self._X
        if d is None:
            u = np.zeros_like(X)
            n = np.asarray(self._N(self._pts)).reshape(-1, self.dim)
        else:
            u = np.asarray(d(self._pts)).reshape(-1, self.dim)
            n = np.asarray(area_vector(d, self.dim, self._N)(self._pts)).reshape(-1, self.dim)
        size = np.linalg.norm(n, axis=1, keepdims=True)  # 0 off the watched boundaries
        n = np.divide(n, size, out=np.zeros_like(n), where=size > 0)
        xc = X + u
        out = []
        for name, (ma, mb) in self.pairs.items():
            xa, xb, nb = xc[ma], xc[mb], n[mb]
            _, j = cKDTree(xb).query(xa)
            g = np.einsum("ij,ij->i", xa - xb[j], nb[j])
            i = int(np.argmin(g))
            out.append(GapReading(name, float(g[i]), tuple(float(c) for c in X[ma][i])))
        return out

    def smallest(self, d) -> GapReading:
        """The smallest gap over all pairs."""
        return min(self.readings(d), key=lambda r: r.gap)

    def check(self, d, time: float, step: int) -> GapReading:
        """Raise :class:`ContactRequired` if a gap is at or below ``min_gap``; else the smallest."""
        r = self.smallest(d)
        if not r.gap > self.min_gap:
            raise ContactRequired(
                f"walls {r.pair} touch: gap {r.gap:.3g} m (limit {self.min_gap:.3g} m) at "
                f"reference point {tuple(round(c, 6) for c in r.where)}; this run needs "
                "contact between them", time=time, step=step, residuals=[], pair=r.pair,
                gap=r.gap, where=list(r.where))
        return r
