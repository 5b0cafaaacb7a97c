"""fsi-workbench core: monolithic ALE fluid-structure interaction on NGSolve.

The core knows nothing of particular scenes: it offers materials, fluid and
solid forms, mesh extensions, the monolithic problem, Newton, time stepping,
quantities and I/O.  Scenes live in :mod:`models`.
"""

__version__ = "0.1.0"
