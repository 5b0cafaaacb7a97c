"""The cost of a scene's Jacobian under each fill-reducing ordering of the direct solver.

    python -m studies.orderings robotic_fish --set dim=3 --set frequency=10 \\
        --json docs/figures/orderings_fish_3d.json
    python -m studies.orderings pneunet --set variant=full3d --repeats 2

Builds the scene's problem at its initial state, times one assembly of the
Jacobian, and then for each ordering (``--orderings``, PARDISO's names,
default ``minimum_degree,metis``; set through ``FSI_WORKBENCH_ORDERING``,
see :mod:`workbench.linalg`) a new factorisation, a refactorisation of the
same pattern (each with its assembly and row equilibration, as
:meth:`workbench.newton.Newton.factorize` does them) and the mean of ten
solves -- all in one process, one ordering after the other, ``--repeats``
times over, so that their ratios are measured side by side.  Prints a table
and writes ``--json``.  A benchmark: it reports, it does not judge.
"""

from __future__ import annotations

import os
import sys
import time

from workbench.jsontext import dumps

from . import common

#: Solves timed per ordering (their mean is reported).
SOLVES = 10


def measure(scene_name: str, values: dict, orderings: list[str], repeats: int = 1,
            threads_n: int | None = 1) -> dict:
    """The timings as a dict: ``assembly_s`` once, and per ordering and repeat
    ``new_s``, ``refactor_s`` and ``solve_s``."""
    import importlib

    from workbench import linalg
    from workbench.parallel import threads
    from workbench.problem import MonolithicProblem
    from workbench.scene import get_scene

    scene = get_scene(scene_name)
    config = scene.make_config(values)
    build = importlib.import_module(f"models.{scene_name}").build
    before = os.environ.get(linalg.ORDERING_VARIABLE)
    rows = []
    try:
        with threads(threads_n):
            built = build(config)  # a problem, or a tuple holding it (mesh, problem, ...)
            problem = next(b for b in (built if isinstance(built, tuple) else (built,))
                           if isinstance(b, MonolithicProblem))
            nw = problem.newton
            dofs = nw.freedofs if nw.coupling is None else nw.coupling
            t0 = time.perf_counter()
            nw.a.AssembleLinearization(nw.x.vec)
            assembly = time.perf_counter() - t0
            nw.residual_norm()
            out = nw._r.CreateVector()
            for repeat in range(repeats):
                for ordering in orderings:
                    os.environ[linalg.ORDERING_VARIABLE] = ordering
                    nw.invalidate(pattern=True)
                    t0 = time.perf_counter()
                    nw.factorize()
                    t1 = time.perf_counter()
                    nw.factorize()
                    t2 = time.perf_counter()
                    for _ in range(SOLVES):
                        nw.apply_inverse(nw._r, out)
                    t3 = time.perf_counter()
                    rows.append({"ordering": ordering, "repeat": repeat + 1, "new_s": t1 - t0,
                                 "refactor_s": t2 - t1, "solve_s": (t3 - t2) / SOLVES})
    finally:
        if before is None:
            os.environ.pop(linalg.ORDERING_VARIABLE, None)
        else:
            os.environ[linalg.ORDERING_VARIABLE] = before
    return {"scene": scene_name, "sets": values, "ndof": problem.X.ndof,
            "factorised_dofs": dofs.NumSet(), "matrix_entries": nw.a.mat.nze,
            "threads": threads_n, "solver": nw.solver, "assembly_s": assembly, "rows": rows}


def main(argv=None, prog=None) -> int:
    p = common.parser(__file__, __doc__, prog)
    p.add_argument("scene")
    common.add_set(p)
    p.add_argument("--orderings", default="minimum_degree,metis", metavar="NAME,...",
                   help="PARDISO orderings to time (default minimum_degree,metis)")
    p.add_argument("--repeats", type=int, default=1, help="times over (default 1)")
    p.add_argument("--threads", type=int, default=1, help="solver threads (default 1)")
    p.add_argument("--json", default=None, metavar="FILE", help="write the figures here")
    args = p.parse_args(argv)
    return common.run(lambda: _main(args), args.log_level)


def _main(args) -> int:
    from workbench import linalg
    from workbench.cli import parse_sets
    from workbench.errors import InputError

    values = parse_sets(args.set)
    common.check_params(args.scene, [values])
    orderings = [o.strip() for o in args.orderings.split(",") if o.strip()]
    for o in orderings or [args.orderings]:
        if o not in linalg.PARDISO_ORDERINGS:
            raise InputError("--orderings", o, "PARDISO orderings: "
                             + ", ".join(linalg.PARDISO_ORDERINGS))
    if args.repeats < 1:
        raise InputError("--repeats", args.repeats, "a whole number >= 1")
    if linalg.direct_solver() != "pardiso":
        raise InputError("solver", linalg.direct_solver(), "pardiso (the orderings are its)")
    doc = measure(args.scene, values, orderings, args.repeats, args.threads)
    print(f"{args.scene} {values}: {doc['ndof']} unknowns, {doc['factorised_dofs']} "
          f"factorised, {doc['matrix_entries']} entries; assembly {doc['assembly_s']:.2f} s "
          f"(in every factorisation below)")
    print(f"{'ordering':<16} {'new s':>8} {'refactor s':>11} {'solve s':>8}")
    for r in doc["rows"]:
        print(f"{r['ordering']:<16} {r['new_s']:8.2f} {r['refactor_s']:11.2f} "
              f"{r['solve_s']:8.3f}")
    if args.json:
        with open(args.json, "w") as f:
            f.write(dumps(doc, indent=1))
        print(f"written: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
