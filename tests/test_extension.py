"""Mesh extensions: the compression-stiffened one keeps a squeezed mesh more regular."""

import numpy as np
import pytest
from netgen.geom2d import unit_square
from ngsolve import (
    ET,
    VOL,
    BilinearForm,
    CoefficientFunction,
    Det,
    Grad,
    GridFunction,
    Id,
    IntegrationRule,
    Mesh,
    VectorH1,
    dx,
    sin,
    x,
    y,
)

from workbench.errors import DegenerateMesh
from workbench.extension import SCALE, get_extension
from workbench.newton import Newton


def _min_det(mesh, gf) -> float:
    pts = mesh.MapToAllElements({ET.TRIG: IntegrationRule(ET.TRIG, 6)}, VOL)
    return float(np.min(Det(Id(2) + Grad(gf))(pts)))


def test_compression_stiffening_keeps_the_mesh_map_more_regular():
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = VectorH1(mesh, order=2, dirichlet=".*")
    d, z = V.TnT()
    gf = GridFunction(V)
    # the left side pushed 30 % of the way across in the middle: the cells there are squeezed
    gf.Set(CoefficientFunction((0.3 * sin(np.pi * y) * (1 - x), 0.0)),
           definedon=mesh.Boundaries(".*"))
    dets = []
    for name in ("harmonic_meshdep", "harmonic_jacobian"):  # the second starts from the first
        a = BilinearForm(V)
        a += get_extension(name)(d, z, mesh) / SCALE * dx  # unscaled: a problem of its own
        Newton(a, None, gf, V.FreeDofs(), "umfpack").solve()
        dets.append(_min_det(mesh, gf))
    plain, stiffened = dets
    assert 0.0 < plain < 0.1 and stiffened > 0.4  # measured: 0.072 and 0.427


def test_pseudo_solid_turns_a_rotated_edge_into_a_rigid_rotation():
    """Frame indifference: one edge turned by 40 degrees, the others free.  The pseudo-solid
    rotates the whole square rigidly (det F = 1); the harmonic extension, which charges a
    rotation like any other gradient, folds the far corner (measured det F min -0.72)."""
    mesh = Mesh(unit_square.GenerateMesh(maxh=0.1))
    V = VectorH1(mesh, order=2, dirichlet="left")
    d, z = V.TnT()
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    rotation = CoefficientFunction(((c - 1) * x - s * y, s * x + (c - 1) * y))
    dets = {}
    for name in ("harmonic_meshdep", "pseudo_solid"):
        gf = GridFunction(V)
        gf.Set(rotation, definedon=mesh.Boundaries("left"))
        a = BilinearForm(V)
        a += get_extension(name)(d, z, mesh) / SCALE * dx
        Newton(a, None, gf, V.FreeDofs(), "umfpack").solve()
        dets[name] = _min_det(mesh, gf)
        if name == "pseudo_solid":
            exact = GridFunction(V)
            exact.Set(rotation)
            exact.vec.data -= gf.vec
            assert np.max(np.abs(exact.vec.FV().NumPy())) < 1e-6
    assert dets["harmonic_meshdep"] < 0.0
    assert abs(dets["pseudo_solid"] - 1.0) < 1e-6


def test_relaxing_the_extension_moves_only_the_fluid_mesh_and_carries_a_translation():
    """A state computed elsewhere (the pneunet gravity step's ersatz air) gets the run's own
    mesh extension: the solid's displacement is kept, the fluid's interior follows it -- a
    translation of the whole solid exactly, as every extension reproduces constants."""
    import models.pneunet as pn
    from workbench.params import make_config

    config = make_config(pn.Config, {"variant": "chamber2d", "extension": "harmonic_meshdep"})
    _, problem = pn.build(config)
    d = problem.component("d")
    shift = (1e-3, -2e-3)
    d.Set(CoefficientFunction(shift), definedon=problem.mesh.Materials("silicone"))
    before = np.array(d.vec.FV().NumPy())
    assert problem.relax_extension() >= 1
    after = np.array(d.vec.FV().NumPy())
    solid = np.array(d.space.GetDofs(problem.mesh.Materials("silicone")), dtype=bool)
    assert np.array_equal(after[solid], before[solid])
    air = problem.mesh.Materials("air")
    pts = problem.mesh.MapToAllElements({ET.TRIG: IntegrationRule(ET.TRIG, 4)}, air)
    values = np.asarray(d(pts)).reshape(-1, 2)
    assert np.allclose(values, shift, rtol=0, atol=1e-10)


@pytest.mark.parametrize("extension", ["pseudo_solid", "harmonic_meshdep"])
def test_only_the_pseudo_solid_extension_carries_a_large_rotation(extension):
    """The free actuator's gravity sag turns its chambers by tens of degrees: relaxed from a
    perturbed start, the pseudo-solid air turns rigidly with the silicone, a harmonic
    extension does not (a linear field solves it only with a constant stiffness)."""
    import math

    from ngsolve import cos

    import models.pneunet as pn
    from workbench.params import make_config

    config = make_config(pn.Config, {"variant": "chamber2d", "extension": extension})
    _, problem = pn.build(config)
    th = math.radians(60.0)
    rotation = CoefficientFunction((cos(th) * x - sin(th) * y - x, sin(th) * x + cos(th) * y - y))
    d = problem.component("d")
    d.Set(rotation)
    D = d.space
    air, silicone = problem.mesh.Materials("air"), problem.mesh.Materials("silicone")
    inside = np.array(D.GetDofs(air) & ~D.GetDofs(silicone), dtype=bool)
    values = d.vec.FV().NumPy()
    values[inside] += 2e-5 * np.random.default_rng(1).standard_normal(inside.sum())
    if extension != "pseudo_solid":
        with pytest.raises(DegenerateMesh):  # folded at the chamber's corners: never used
            problem.relax_extension()
        return
    problem.relax_extension()
    pts = problem.mesh.MapToAllElements({ET.TRIG: IntegrationRule(ET.TRIG, 4)}, air)
    assert np.abs(np.asarray(d(pts)) - np.asarray(rotation(pts))).max() < 1e-9


@pytest.mark.parametrize("name, split", [("harmonic_meshdep2", True), ("pseudo_solid", False)])
def test_a_linear_extension_is_assembled_once_apart_from_the_flow(name, split):
    """A linear extension is a matrix of its own (not a row block of every fluid element
    matrix); a nonlinear one stays in the residual form; the residual is defined either
    way."""
    from models import turek_hron as th
    from workbench.params import make_config

    _, problem = th.build(make_config(th.Config, {"case": "FSI1", "order": 2,
                                                  "extension": name}))
    assert (problem.a_linear is not None) == split
    assert get_extension(name).linear == split
    problem.set_dirichlet()
    r0 = problem.newton.residual_norm()
    assert np.isfinite(r0) and r0 > 0
