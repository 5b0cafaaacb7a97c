"""Studies: scripts a researcher runs (benchmarks, sweeps, accuracy reports).

Each is ``python -m studies.NAME ...`` or, the same, ``fsi-workbench study NAME ...``
(:func:`main`); what they share on the command line is in :mod:`studies.common`.
"""

from __future__ import annotations

import importlib
import sys

#: the study scripts, by module name
STUDIES = ("accuracy", "bench", "eel_modes", "eel_sweep", "fish_frequency_sweep",
           "orderings", "pneunet_pressurisation_rate", "stability", "step_cost", "validation",
           "variants")


def main(argv: list[str] | None = None, prog: str = "fsi-workbench study") -> int:
    """``fsi-workbench study NAME ARGS...``: run study NAME's ``main`` on ARGS (and the
    ``--log-level LEVEL`` given to ``fsi-workbench`` before ``study``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    given = argv[:2] if argv[:1] == ["--log-level"] else []  # fsi-workbench's, passed on
    argv = argv[len(given):]
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: {prog} NAME [ARGS...]   (NAME --help for a study's options)\n\n"
              f"studies: {', '.join(STUDIES)}")
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in STUDIES:
        print(f"{prog}: error: study {name!r} is unknown; one of {', '.join(STUDIES)}",
              file=sys.stderr)
        return 2
    module = importlib.import_module(f"{__name__}.{name}")
    return module.main([*given, *rest], prog=f"{prog} {name}")
