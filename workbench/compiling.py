"""Compiled integrands: NGSolve's C++ code generation for the residual and its Jacobian.

``CoefficientFunction.Compile()`` flattens an expression tree into a list of
steps that is still interpreted; ``Compile(realcompile=True)`` writes that list
as C++, compiles it with ``ngscxx`` and loads it.  Measured on the Turek-Hron
FSI3 problem (k = 2, 23 397 unknowns, one core): one residual evaluation
0.099 s -> 0.011 s, one Jacobian assembly 1.38 s -> 0.22 s, for about 45 s of
compilation when the problem is built (about ten times the cost of a
time step with interpreted integrands, less on heavier ones).  So the code generation pays
for runs of a few hundred time steps and more, and costs short ones (tests,
coarse presets) their run time: :func:`wanted` decides per run.

``FSI_WORKBENCH_COMPILE`` overrides the decision: ``on`` (always, if a
compiler works), ``off`` (never), ``auto`` (the default: runs of at least
:data:`MIN_STEPS` solves).
"""

from __future__ import annotations

import functools
import os
import sys

#: Solves (time steps) from which a run compiles its integrands under ``auto``.
MIN_STEPS = 200


def _put_interpreter_on_path() -> None:
    """``ngscxx`` asks ``python3`` on the PATH for NGSolve's include paths: make that
    the interpreter running NGSolve (a virtual environment's ``bin`` need not be on it)."""
    here = os.path.dirname(sys.executable)
    path = os.environ.get("PATH", "")
    if here not in path.split(os.pathsep):
        os.environ["PATH"] = here + os.pathsep + path


@functools.cache
def available() -> bool:
    """Whether C++ code generation works here (one tiny expression compiled, once)."""
    _put_interpreter_on_path()
    try:
        from ngsolve import CoefficientFunction

        (CoefficientFunction(1.0) * 2.0).Compile(realcompile=True, wait=True)
        return True
    except Exception:  # noqa: BLE001 - no compiler, no headers: fall back to interpretation
        return False


def wanted(expected_steps: int) -> bool:
    """Whether a run of ``expected_steps`` solves should compile its integrands."""
    mode = os.environ.get("FSI_WORKBENCH_COMPILE", "auto").lower()
    if mode == "off" or (mode == "auto" and expected_steps < MIN_STEPS):
        return False
    return available()


def compile_cf(cf, real: bool, maxderiv: int = 2):
    """``cf`` compiled: to C++ when ``real`` (see :func:`available`), else interpreted.

    ``maxderiv`` is the order of the derivatives the generated code carries:
    1 for a residual that is also linearised, 0 for one that is only evaluated.
    """
    if real:
        _put_interpreter_on_path()
        return cf.Compile(realcompile=True, maxderiv=maxderiv, wait=True)
    return cf.Compile()
