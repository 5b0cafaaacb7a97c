"""C++-compiled integrands give the same residual and Jacobian as interpreted ones."""

import numpy as np
import pytest

from workbench import compiling


def test_work_threshold_and_override(monkeypatch):
    monkeypatch.setenv("FSI_WORKBENCH_COMPILE", "auto")
    assert not compiling.wanted(compiling.MIN_WORK / 10)
    monkeypatch.setenv("FSI_WORKBENCH_COMPILE", "off")
    assert not compiling.wanted(1e12)


def _residual_and_jacobian(monkeypatch, mode):
    from ngsolve import CoefficientFunction, x, y

    from models import turek_hron as th
    from workbench.params import make_config

    monkeypatch.setenv("FSI_WORKBENCH_COMPILE", mode)
    _, problem = th.build(make_config(th.Config, {"case": "CSM1", "order": 2}))
    assert problem.realcompile == (mode == "on")
    gf = problem.gfu
    gf.components[0].Set(CoefficientFunction((0.01 * x * y, -0.02 * x * x)))
    r = gf.vec.CreateVector()
    problem.a.Apply(gf.vec, r)
    problem.a.AssembleLinearization(gf.vec)
    jr = gf.vec.CreateVector()
    jr.data = problem.a.mat * gf.vec
    return r.FV().NumPy().copy(), jr.FV().NumPy().copy()


def test_compiled_residual_and_jacobian_match(monkeypatch):
    if not compiling.available():
        pytest.skip("no working C++ compiler for NGSolve's code generation here")
    r0, j0 = _residual_and_jacobian(monkeypatch, "off")
    r1, j1 = _residual_and_jacobian(monkeypatch, "on")
    assert np.linalg.norm(r0) > 0 and np.linalg.norm(j0) > 0
    assert np.linalg.norm(r1 - r0) <= 1e-10 * np.linalg.norm(r0)
    assert np.linalg.norm(j1 - j0) <= 1e-10 * np.linalg.norm(j0)


def test_regions_of_equal_materials_share_one_integrand():
    # equal parameters in separate objects: one group (one integrand and compilation)
    from workbench.forms import material_groups as _material_groups
    from workbench.materials import StVenantKirchhoff
    from workbench.solid import SolidModel

    def svk(E):
        return StVenantKirchhoff.from_young(E, 0.4, 1000.0)

    solid = SolidModel(materials={"a": svk(1e6), "b": svk(1e6), "c": svk(2e6)})
    groups = sorted((regions, mat.mu) for regions, mat, _ in _material_groups(solid))
    assert [regions for regions, _ in groups] == ["a|b", "c"]


def test_compiler_scripts_get_their_python_answers_filled_in():
    script = ('#!/usr/bin/bash\nD=$( cd $(dirname $0); pwd )\n'
              'PY=-I$(python3 -c"import sysconfig;print(sysconfig.get_path(\'include\'))")\n'
              'c++ -O3 -I/opt/python/include/python3.11 $PY $*\n')
    import sysconfig

    text = compiling._filled_in(script, "/opt/ngs bin")
    assert "python3 -c" not in text and "$(dirname $0)" not in text
    assert f"PY=-I{sysconfig.get_path('include')}" in text
    assert "cd '/opt/ngs bin'" in text
    # a question the module does not know leaves the script to NGSolve's own
    assert compiling._filled_in(script + 'X=$(python3 -c "import os; print(1)")\n', "/") is None


def test_filled_in_compiler_scripts_come_first_on_the_path():
    import os
    import shutil

    where = compiling.fast_scripts()
    if where is None:
        pytest.skip("NGSolve's ngscxx / ngsld scripts are not the kind this module fills in")
    assert os.path.dirname(shutil.which("ngscxx")) == where
    with open(os.path.join(where, "ngsld"), encoding="utf-8") as f:
        assert "python3 -c" not in f.read()


def test_integrands_compiled_again_in_one_process_evaluate_their_own_fields():
    # the same expression over new fields (a remeshed problem's): its code renumbered
    # to the same text, each library bound to its own addresses
    if not compiling.available():
        pytest.skip("no working C++ compiler for NGSolve's code generation here")
    from ngsolve import H1, GridFunction, Integrate, Parameter, sin, x, y
    from ngsolve.meshes import MakeStructured2DMesh

    mesh = MakeStructured2DMesh(nx=2, ny=2)
    space = H1(mesh, order=2)
    for k in range(3):
        gf = GridFunction(space)
        gf.Set((k + 1) * x * y + k)
        expr = gf * gf * Parameter(0.5 + k) + sin(gf) * 0.75
        compiled = compiling.compile_cf(expr, True, maxderiv=0)
        assert Integrate(compiled, mesh) == pytest.approx(Integrate(expr, mesh), rel=1e-12)


def test_the_address_names_are_renumbered_from_zero_and_hidden():
    import shutil
    import subprocess

    if shutil.which("perl") is None:
        pytest.skip("no perl: the code is compiled as generated")
    code = ('extern "C"  void * compiled_code_pointer57;\n'
            '[[maybe_unused]]  void * compiled_code_pointer58 = 0;\n'
            'f(compiled_code_pointer57, compiled_code_pointer58);\n')
    out = subprocess.run(["perl", "-e", compiling._RENUMBER], input=code, text=True,
                         capture_output=True, check=True).stdout
    assert out == ('extern "C"  __attribute__((visibility("hidden"))) void * '
                   'compiled_code_pointer0;\n'
                   '[[maybe_unused]]  __attribute__((visibility("hidden"))) void * '
                   'compiled_code_pointer1 = 0;\n'
                   'f(compiled_code_pointer0, compiled_code_pointer1);\n')
