"""Shared-memory parallelism: NGSolve's task manager around a solve."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def threads(n: int | None = None):
    """Run the enclosed solve with ``n`` threads (NGSolve TaskManager).

    ``n`` defaults to ``FSI_WORKBENCH_THREADS`` or all cores; ``n = 1`` runs
    without the task manager (what queue workers do: one job per core).
    """
    if n is None:
        n = int(os.environ.get("FSI_WORKBENCH_THREADS", os.cpu_count() or 1))
    if n <= 1:
        yield
        return
    from ngsolve import SetNumThreads, TaskManager

    SetNumThreads(n)
    with TaskManager():
        yield
