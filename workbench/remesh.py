"""Remeshing a 2D fluid-solid run in its current configuration.

An ALE mesh of fixed topology follows a solid only as far as the mesh
extension can stretch the fluid cells: a body swinging across a channel
squeezes the cells between it and the wall until the mesh map folds (the
soft eel's tail, docs/scenes/soft_eel.md).  Remeshing makes the current
configuration the new reference:

1. :func:`current_geometry` rebuilds the domain as it is now -- every
   boundary and every interface between regions, each mesh edge on them a
   curve through its current end points and midpoint -- and
   :func:`remesh` meshes it afresh with netgen, with the region and boundary
   names of the old mesh.
2. :class:`StateTransfer` finds every integration point of the new mesh in
   the old one (:func:`locate`: the old element and local coordinates whose
   current position is that point, by Newton's method on the element map
   ``X + d(X)``, in the old region of the same name) and evaluates the old
   fields there.  :meth:`StateTransfer.project` makes them fields of the new
   mesh by an L2 projection with the same integration points, so a field of
   the old mesh's order is transferred to the order's accuracy.
3. The solid's new mesh is not its stress-free configuration: the
   deformation gradient from the stress-free state to the new mesh,
   ``F_ref`` (:meth:`StateTransfer.reference_gradient`, discontinuous, from
   ``(I + grad d) F_ref_old`` at the old points), turns each material into a
   :class:`~workbench.materials.Predeformed` one.  The displacement starts
   again from zero; velocity and pressure are carried over.

What is lost at a remeshing: the velocity is projected, not divergence-free
on the new mesh (the first step's pressure absorbs the difference), and the
fields are interpolated once more -- the error of one projection per
remeshing, so a run remeshes only when the mesh map needs it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

#: Local coordinates of the vertices of NGSolve's reference triangle.
_TRIG_VERTICES = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])


def current_position(d, dim: int = 2):
    """The current position ``X + d(X)`` as a CoefficientFunction (``X`` if ``d`` is None)."""
    from ngsolve import CoefficientFunction, x, y, z

    X = CoefficientFunction((x, y, z)[:dim])
    return X if d is None else X + d


def mesh_points(mesh, elements, local) -> np.ndarray:
    """NGSolve mesh points (a structured array any CoefficientFunction evaluates on) of
    volume elements ``elements`` at the local coordinates ``local`` (n x 2)."""
    from ngsolve import ET, VOL, IntegrationRule

    template = mesh.MapToAllElements({ET.TRIG: IntegrationRule(ET.TRIG, 0)}, VOL)[:1]
    pts = np.zeros(len(elements), dtype=template.dtype)
    pts["meshptr"] = template["meshptr"][0]
    pts["VorB"] = template["VorB"][0]
    pts["facetnr"] = -1
    pts["nr"] = elements
    pts["x"], pts["y"] = local[:, 0], local[:, 1]
    return pts


def _triangles(mesh):
    """(vertex numbers n x 3, material names n) of a 2D triangle mesh."""
    from ngsolve import ET, VOL

    if mesh.dim != 2:
        raise ValueError("remeshing is implemented for 2D meshes")
    verts, mats = [], []
    for el in mesh.Elements(VOL):
        if el.type != ET.TRIG:
            raise ValueError("remeshing is implemented for triangle meshes")
        verts.append([v.nr for v in el.vertices])
        mats.append(str(el.mat))
    return np.array(verts), np.array(mats, dtype=object)


def boundary_edges(mesh):
    """The mesh edges a geometry of the mesh needs: on its boundary and between regions.

    Returns a list of ``(a, b, element, (i, j), left, right, name)``: vertex
    numbers ``a -> b``, an element holding the edge and the edge's local
    vertices in it, the materials on the left and right of ``a -> b``
    (``None`` outside) and the boundary name of the edge ("" if it has none).
    """
    from ngsolve import BND

    verts, mats = _triangles(mesh)
    coords = np.array([mesh[v].point for v in mesh.vertices])
    sides: dict[tuple[int, int], list] = {}
    for e, tri in enumerate(verts):
        for i, j in ((0, 1), (1, 2), (2, 0)):
            key = (min(tri[i], tri[j]), max(tri[i], tri[j]))
            sides.setdefault(key, []).append((e, i, j))
    names = {}
    for el in mesh.Elements(BND):
        a, b = (v.nr for v in el.vertices)
        names[(min(a, b), max(a, b))] = str(el.mat)
    out = []
    for key, adj in sides.items():
        if len(adj) == 2 and mats[adj[0][0]] == mats[adj[1][0]] and key not in names:
            continue  # inside one region
        e, i, j = adj[0]
        a, b = int(verts[e][i]), int(verts[e][j])
        centroid = coords[verts[e]].mean(axis=0)
        t, r = coords[b] - coords[a], centroid - coords[a]
        first_left = t[0] * r[1] - t[1] * r[0] > 0
        other = mats[adj[1][0]] if len(adj) == 2 else None
        left, right = (mats[e], other) if first_left else (other, mats[e])
        if left == right:  # a named edge inside one region: keep it as an interface
            left = right = mats[e]
        out.append((a, b, e, (i, j), left, right, names.get(key, "")))
    return out


def _control_point(p0, m, p1, iterations: int = 8) -> np.ndarray:
    """The control point of netgen's ``spline3`` from ``p0`` to ``p1`` through ``m`` at its
    parameter midpoint.

    netgen's segment is the rational quadratic ``(b0 p0 + w b1 c + b2 p1) / (b0 + w b1
    + b2)``, ``b0, b1, b2 = (1-t)^2, t(1-t), t^2``, with the weight ``w = |p0 p1| /
    sqrt((|p0 c|^2 + |c p1|^2) / 2)`` (a circular arc for a symmetric ``c``); at
    t = 1/2 it passes ``(p0 + p1 + w c) / (2 + w)``.  The weight depends on ``c``:
    a fixed-point iteration from the polynomial curve's ``w = 2``.
    """
    w = 2.0
    chord = np.linalg.norm(p1 - p0)
    for _ in range(iterations):
        c = ((2 + w) * m - p0 - p1) / w
        w = chord / math.sqrt(0.5 * (np.sum((c - p0) ** 2) + np.sum((p1 - c) ** 2)))
    return ((2 + w) * m - p0 - p1) / w


def current_geometry(mesh, d, maxh: Mapping[str, float] | None = None,
                     straight: float = 1e-9):
    """A netgen ``SplineGeometry`` of the mesh's regions in their current configuration.

    Every edge of :func:`boundary_edges` becomes a line (if its current
    midpoint is within ``straight`` times its length of the chord) or a
    rational quadratic spline through its current end points and midpoint.
    Regions keep their material names and get the element size
    ``maxh[name]`` (where given; at least the region's longest boundary edge,
    so that the edges are kept and the boundary is not refined by every
    remeshing); boundaries keep their names.
    """
    from netgen.geom2d import SplineGeometry

    edges = boundary_edges(mesh)
    pos = current_position(d)
    n = len(edges)
    elements = np.array([e for _, _, e, _, _, _, _ in edges])
    ij = [loc for _, _, _, loc, _, _, _ in edges]
    ends = np.array([[_TRIG_VERTICES[i], _TRIG_VERTICES[j]] for i, j in ij])  # n x 2 x 2
    local = np.concatenate([ends[:, 0], ends[:, 1], ends.mean(axis=1)])
    xyz = np.asarray(pos(mesh_points(mesh, np.tile(elements, 3), local))).reshape(3, n, 2)
    p0, p1, mid = xyz
    domains = sorted({m for e in edges for m in e[4:6] if m is not None})
    number = {m: k + 1 for k, m in enumerate(domains)}
    geo = SplineGeometry()
    points: dict[int, int] = {}

    def point(v, xy):
        if v not in points:
            points[v] = geo.AppendPoint(float(xy[0]), float(xy[1]))
        return points[v]

    for k, (a, b, _, _, left, right, name) in enumerate(edges):
        pa, pb = point(a, p0[k]), point(b, p1[k])
        chord = p1[k] - p0[k]
        length = math.hypot(*chord)
        off = mid[k] - 0.5 * (p0[k] + p1[k])
        kw = {"leftdomain": number.get(left, 0), "rightdomain": number.get(right, 0),
              "bc": name or "default"}
        if math.hypot(*off) <= straight * length:
            geo.Append(["line", pa, pb], **kw)
        else:
            c = _control_point(p0[k], mid[k], p1[k])
            geo.Append(["spline3", pa, geo.AppendPoint(float(c[0]), float(c[1])), pb], **kw)
    longest: dict[str, float] = {}  # the longest current boundary edge of each region
    for k, (_, _, _, _, left, right, _) in enumerate(edges):
        length = float(np.hypot(*(p1[k] - p0[k])))
        for m in (left, right):
            if m is not None:
                longest[m] = max(longest.get(m, 0.0), length)
    for m, k in number.items():
        geo.SetMaterial(k, m)
        if maxh and m in maxh:
            # an edge the solid stretched beyond maxh is kept whole, not split: else
            # every remeshing would add boundary edges and none would take them away
            geo.SetDomainMaxH(k, max(float(maxh[m]), 1.02 * longest.get(m, 0.0)))
    return geo


def remesh(mesh, d, order: int, maxh: Mapping[str, float], grading: float = 0.3):
    """A new mesh of the current configuration of ``mesh`` (displacement ``d``), curved
    to ``order``, with element sizes ``maxh`` by material (see :func:`current_geometry`)."""
    from ngsolve import Mesh

    geo = current_geometry(mesh, d, maxh)
    new = Mesh(geo.GenerateMesh(maxh=max(maxh.values()), grading=grading))
    new.Curve(order)
    return new


def locate(mesh, d, points: np.ndarray, elements: np.ndarray | None = None,
           candidates: int = 8, tol: float = 1e-12, inside_tol: float = 1e-8):
    """Mesh points of ``mesh`` whose current position ``X + d(X)`` is ``points`` (n x 2).

    ``elements`` restricts the search to those element numbers (one region).
    The candidates are the elements whose current centroids are nearest to
    each point; in each, Newton's method on the element's map (curved
    geometry and displacement) finds the local coordinates.  Returns
    ``(mesh_points, outside)``: ``outside`` counts the points found in no
    candidate (they take the nearest candidate's point, clamped to its
    triangle: the points of a new mesh that its boundary's curve puts just
    outside the old one).
    """
    from ngsolve import Grad, Id, specialcf
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if elements is None:
        elements = np.arange(mesh.ne)
    elements = np.asarray(elements)
    pos = current_position(d)
    jac = (specialcf.JacobianMatrix(2) if d is None
           else (Id(2) + Grad(d)) * specialcf.JacobianMatrix(2))
    third = np.full((len(elements), 2), 1.0 / 3.0)
    centroids = np.asarray(pos(mesh_points(mesh, elements, third))).reshape(-1, 2)
    k = min(candidates, len(elements))
    _, near = cKDTree(centroids).query(points, k=k)
    near = elements[np.asarray(near).reshape(len(points), k)]
    n = len(points)
    nr = np.full(n, -1)
    xi = np.zeros((n, 2))
    best_nr, best_xi, best_in = near[:, 0].copy(), np.full((n, 2), 1 / 3), np.full(n, -np.inf)
    todo = np.arange(n)
    for c in range(k):
        if not len(todo):
            break
        els = near[todo, c]
        loc = np.full((len(todo), 2), 1.0 / 3.0)
        active = np.arange(len(todo))  # the points whose Newton iteration goes on
        for _ in range(30):
            mp = mesh_points(mesh, els[active], loc[active])
            r = np.asarray(pos(mp)).reshape(-1, 2) - points[todo[active]]
            J = np.asarray(jac(mp)).reshape(-1, 2, 2)
            step = np.linalg.solve(J, r[..., None])[..., 0]
            # far outside the element: the point is another candidate's
            loc[active] = np.clip(loc[active] - step, -1.0, 2.0)
            active = active[~(np.abs(step).max(axis=1) < tol)]  # NaN: stopped, not found
            if not len(active):
                break
        mp = mesh_points(mesh, els, loc)
        r = np.asarray(pos(mp)).reshape(-1, 2) - points[todo]
        J = np.asarray(jac(mp)).reshape(-1, 2, 2)
        lam = np.column_stack([loc, 1 - loc.sum(axis=1)]).min(axis=1)
        scale = np.sqrt(np.abs(np.linalg.det(J)))  # element size
        found = (lam >= -inside_tol) & (np.hypot(*r.T) <= 1e-8 * scale + 1e-14)
        better = lam > best_in[todo]
        best_in[todo[better]], best_nr[todo[better]] = lam[better], els[better]
        best_xi[todo[better]] = loc[better]
        nr[todo[found]], xi[todo[found]] = els[found], loc[found]
        todo = todo[~found]
    if len(todo):
        lam = np.column_stack([best_xi[todo], 1 - best_xi[todo].sum(axis=1)])
        lam = np.clip(lam, 0.0, None)
        lam /= lam.sum(axis=1, keepdims=True)
        nr[todo], xi[todo] = best_nr[todo], lam[:, :2]
    return mesh_points(mesh, nr, xi), len(todo)


class StateTransfer:
    """The integration points of a new mesh located in the old one, region by region.

    Parameters
    ----------
    old_mesh, d:
        The old mesh and its displacement GridFunction (the current
        configuration is ``X + d``).
    new_mesh:
        A mesh of that current configuration (:func:`remesh`) whose
        materials are named as the old mesh's.
    order:
        Quadrature order of the projections (at least twice the field order).
    """

    def __init__(self, old_mesh, d, new_mesh, order: int):
        from ngsolve import VOL, CoefficientFunction, x, y
        from ngsolve.comp import IntegrationRuleSpace

        self.old_mesh, self.new_mesh, self.d = old_mesh, new_mesh, d
        self.irs = IntegrationRuleSpace(new_mesh, order=order)
        self.rules = self.irs.GetIntegrationRules()
        new_pts = new_mesh.MapToAllElements(self.rules, VOL)
        self.xy = np.asarray(CoefficientFunction((x, y))(new_pts)).reshape(-1, 2)
        _, new_mats = _triangles(new_mesh)
        _, old_mats = _triangles(old_mesh)
        self.material = new_mats[new_pts["nr"]]
        self.points = None
        self.outside = 0
        for m in np.unique(self.material):
            sel = np.flatnonzero(self.material == m)
            old = np.flatnonzero(old_mats == m)
            if not len(old):
                raise ValueError(f"region {m!r} of the new mesh is not in the old one")
            pts, outside = locate(old_mesh, d, self.xy[sel], old)
            if self.points is None:
                self.points = np.zeros(len(self.xy), dtype=pts.dtype)
            self.points[sel] = pts
            self.outside += outside

    def values(self, cf, regions: str | None = None) -> np.ndarray:
        """The old-mesh CoefficientFunction ``cf`` at the new points (rows; zero outside
        ``regions``, a regex of material names)."""
        import re

        sel = (np.ones(len(self.xy), dtype=bool) if regions is None
               else np.isin(self.material, [m for m in np.unique(self.material)
                                            if re.fullmatch(regions, m)]))
        vals = np.zeros((len(self.xy), cf.dim))
        if sel.any():
            vals[sel] = np.asarray(cf(self.points[sel])).reshape(int(sel.sum()), cf.dim)
        bad = ~np.isfinite(vals).all(axis=1)
        if bad.any():
            from .errors import RemeshFailed

            i = int(np.flatnonzero(bad)[0])
            raise RemeshFailed(f"{int(bad.sum())} non-finite values of the old state at the "
                               f"new mesh's points, the first at {tuple(self.xy[i].round(5))} "
                               f"in {self.material[i]!r}")
        return vals

    def project(self, values: np.ndarray, gf, regions: str | None = None,
                fixed=None) -> None:
        """Set ``gf`` (a GridFunction of the new mesh) to the L2 projection of ``values``
        (rows at the new points, as :meth:`values` gives them) over ``regions``.

        ``fixed`` (a BitArray of ``gf``'s space) keeps those dofs at their value in
        ``gf`` (e.g. prescribed boundary values) and projects the rest.
        """
        from ngsolve import (
            BilinearForm,
            CoefficientFunction,
            GridFunction,
            InnerProduct,
            LinearForm,
            dx,
        )

        space = gf.space
        values = np.asarray(values).reshape(len(self.xy), -1)
        comps = []
        for j in range(values.shape[1]):
            g = GridFunction(self.irs)
            g.vec.FV().NumPy()[:] = values[:, j]
            comps.append(g)
        dims = tuple(gf.dims) if len(gf.dims) > 1 else None
        data = comps[0] if len(comps) == 1 else CoefficientFunction(tuple(comps), dims=dims)
        u, w = space.TnT()
        on = {} if regions is None else {"definedon": self.new_mesh.Materials(regions)}
        m = BilinearForm(space)
        m += InnerProduct(u, w) * dx(**on)
        m.Assemble()
        f = LinearForm(space)
        f += InnerProduct(data, w) * dx(intrules=self.rules, **on)
        f.Assemble()
        free = space.FreeDofs() if fixed is None else ~fixed
        if regions is not None:  # only the dofs the region's mass matrix sees
            free = free & space.GetDofs(self.new_mesh.Materials(regions))
        r = f.vec.CreateVector()
        r.data = f.vec - m.mat * gf.vec
        gf.vec.data += m.mat.Inverse(free, inverse="sparsecholesky") * r

    def reference_gradient_field(self, solid: str, order: int, F_ref=None):
        """A new discontinuous matrix field of ``order`` on the solid regions ``solid`` (a
        regex) set by :meth:`reference_gradient`: the ``F_ref`` of
        :class:`~workbench.materials.Predeformed` on the new mesh."""
        from ngsolve import L2, Compress, GridFunction, MatrixValued

        space = Compress(MatrixValued(L2(self.new_mesh, order=order,
                                         definedon=self.new_mesh.Materials(solid)), dim=2))
        gf = GridFunction(space)
        self.reference_gradient(gf, solid, F_ref)
        return gf

    def carry_over(self, old, new) -> None:
        """Put the state of the problem ``old`` (on the old mesh) into ``new`` (on the new
        mesh, a :class:`~workbench.problem.MonolithicProblem` of the same physics).

        The velocity is projected with the new problem's prescribed values kept
        on its Dirichlet boundaries, the pressure over the fluid; the
        displacement starts from zero (the new mesh is the current
        configuration); a free body's rigid-motion multipliers (its holding
        force and moment) are carried as they are.  Both time levels are the
        carried-over state, with the old problem's time, time step and theta;
        the next step is not extrapolated.
        """
        new.gfu.vec[:] = 0.0
        new.time.Set(old.time.Get())
        new.time_old.Set(old.time_old.Get())
        new.dt.Set(old.dt.Get())
        new.theta.Set(old.theta.Get())
        v = new.component("v")
        if v is not None:
            new.set_dirichlet()
            fixed = ~v.space.FreeDofs()
            self.project(self.values(old.component("v")), v, fixed=fixed)
        p = new.component("p")
        if p is not None:
            region = new.fluid.region
            self.project(self.values(old.component("p"), region), p, region)
        r = new.component("r")
        if r is not None and old.component("r") is not None:
            r.vec.data = old.component("r").vec
        new.gfu_old.vec.data = new.gfu.vec

    def reference_gradient(self, gf, solid: str, F_ref=None) -> None:
        """Set ``gf`` (a 2 x 2 matrix-valued discontinuous GridFunction on the solid of
        the new mesh) to the deformation gradient from the stress-free configuration:
        ``(I + grad d) F_ref`` of the old mesh (``F_ref`` None: the old mesh was
        stress-free)."""
        from ngsolve import Grad, Id

        F = Id(2) + Grad(self.d)
        if F_ref is not None:
            F = F * F_ref
        self.project(self.values(F, solid), gf, solid)


class MaterialPoints:
    """Points of a body followed through remeshings (markers, sample lines).

    ``points`` (n x 2) are positions in the stress-free configuration, on
    ``mesh``.  After a remeshing :meth:`move` puts them at their current
    positions on the new mesh, so :meth:`displacement` is always measured from
    the stress-free position and :meth:`values` samples a field at the same
    material points.
    """

    def __init__(self, mesh, points):
        self.X0 = np.asarray(points, dtype=float).reshape(-1, 2)
        self.Y = self.X0.copy()  # the points on the current mesh
        self._mp = mesh(self.Y[:, 0], self.Y[:, 1])
        if (self._mp["nr"] < 0).any():
            raise ValueError(f"points outside the mesh: {self.X0[self._mp['nr'] < 0]}")

    def values(self, cf) -> np.ndarray:
        """``cf`` of the current mesh at the points (rows)."""
        return np.asarray(cf(self._mp)).reshape(len(self.Y), -1)

    def displacement(self, d) -> np.ndarray:
        """Displacement from the stress-free positions (rows), ``d`` the current mesh's."""
        return self.Y + self.values(d) - self.X0

    def move(self, d, mesh) -> None:
        """Follow the points onto ``mesh``, a mesh of the current configuration of the
        mesh ``d`` lives on."""
        self.Y = self.Y + self.values(d)
        self._mp = mesh(self.Y[:, 0], self.Y[:, 1])
        if (self._mp["nr"] < 0).any():
            raise ValueError(f"followed points outside the new mesh: {self.Y[self._mp['nr'] < 0]}")
