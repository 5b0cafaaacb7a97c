"""Error against run time for a scene: a ladder of discretisations.

    python -m studies.accuracy turek_hron                 # FSI1: k = 2, 3, 4 and mesh levels
    python -m studies.accuracy turek_hron --set case=CSM1 --out results/accuracy

Each rung (polynomial order, mesh level, time step -- the scene's ladder)
runs once; the study records its headline quantities, wall time and ndof,
the relative error against the published reference (or the finest rung
where there is none), the observed convergence order along the h-refinement
sequence, and marks the Pareto front of error against wall time.  Writes
``accuracy_<scene>.csv``, ``.json`` and a log-log plot ``.png`` into --out
(``accuracy_<scene>_<variant>.*`` for a scene's second ladder, e.g. the
eel's in water: ``--set fluid=true``).

    python -m studies.accuracy robotic_fish --tolerances 1e-2,1e-3,1e-4

``--tolerances`` adds a rung per ``time_tolerance`` (error-controlled time
steps, docs/time-stepping.md) on the discretisation of the ladder's rung
``--tolerance-rung`` (default: its first), the mesh rungs kept: the report
then reads as tolerance against wall time, each tolerance's quantities
beside the next tighter one's with both wall times.  ``--rungs`` runs the
rungs it names only (e.g. ``--rungs "k2 h4 s80,tol0.01,tol0.001"``).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import sys
import time
from pathlib import Path

from workbench.jsontext import dumps
from workbench.quantities import format_number as _fmt

from . import common


def main(argv=None, prog=None) -> int:
    p = common.parser(__file__, __doc__, prog)
    p.add_argument("scene")
    common.add_set(p, "base parameter values (e.g. case=FSI1)")
    common.add_out(p, __file__)
    p.add_argument("--threads", type=int, default=None,
                   help="threads per run (default: all cores)")
    p.add_argument("--tolerances", default="", metavar="T1,T2,...",
                   help="time_tolerance rungs to add (numbers > 0)")
    p.add_argument("--tolerance-rung", default=None, metavar="LABEL",
                   help="the ladder rung whose discretisation they use (default: the first)")
    p.add_argument("--rungs", default="", metavar="LABEL,...",
                   help="run these rungs only (default: all, the tolerance rungs included)")
    args = p.parse_args(argv)
    return common.run(lambda: _main(args), args.log_level)


def _main(args) -> int:
    from models import get_scene
    from workbench import ladder as lad
    from workbench.cli import parse_sets
    from workbench.errors import InputError
    from workbench.parallel import threads

    scene = get_scene(args.scene)
    if scene.ladder is None:
        raise InputError("scene", args.scene, "a scene with an accuracy ladder")
    spec = scene.ladder(parse_sets(args.set))
    tolerances = lad.tolerance_rungs(spec, _numbers(args.tolerances), args.tolerance_rung) \
        if args.tolerances or args.tolerance_rung else ()
    spec = dataclasses.replace(spec, rungs=(*spec.rungs, *tolerances))
    if args.rungs:
        wanted = [w.strip() for w in args.rungs.split(",") if w.strip()]
        labels = [label for label, _ in spec.rungs]
        for w in wanted:
            if w not in labels:
                raise InputError("--rungs", w, "rungs of the ladder: " + ", ".join(labels))
        spec = dataclasses.replace(spec, rungs=tuple(r for r in spec.rungs if r[0] in wanted))
    for _, values in spec.rungs:  # reject a bad ladder before anything runs
        scene.make_config({**spec.base, **values})

    def report(r):
        q = "  ".join(f"{k}={v:.6g}" for k, v in r.quantities.items() if v is not None)
        q = q or r.failure
        print(f"  {r.label:<8} {r.status:<10} ndof {r.ndof:>7}  {r.wall_time_s:7.2f} s  {q}",
              file=sys.stderr)

    t0 = time.perf_counter()
    print(f"{scene.name} {dict(spec.base)}: {len(spec.rungs)} rungs", file=sys.stderr)
    with threads(args.threads):
        rungs = lad.run_ladder(scene, spec.base, spec.rungs, on_rung=report)
    analysis = lad.analyse(rungs, spec.quantities, spec.reference, list(spec.sequence),
                           spec.ratio)
    total = time.perf_counter() - t0

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"accuracy_{scene.name}{'_' + spec.variant if spec.variant else ''}"
    with open(f"{stem}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["rung", "ndof", "wall_time_s", "status"]
                   + [f"{q}" for q in spec.quantities] + [f"err_{q}" for q in spec.quantities]
                   + ["failure"])
        for r in rungs:
            w.writerow([r.label, r.ndof, f"{r.wall_time_s:.3f}", r.status]
                       + [r.quantities.get(q) for q in spec.quantities]
                       + [r.errors.get(q) for q in spec.quantities] + [r.failure])
    changes = lad.tolerance_changes(rungs, spec.quantities)
    doc = analysis.to_dict()
    doc.update(scene=scene.name, base=dict(spec.base), study_wall_time_s=total)
    if tolerances:
        doc["tolerances"] = changes
    Path(f"{stem}.json").write_text(dumps(doc, indent=1, default=str))
    lad.plot(analysis, spec.quantities, f"{stem}.png",
             title=f"{scene.name} {' '.join(f'{k}={v}' for k, v in spec.base.items())}")

    print(f"\nerror against {analysis.against}; study wall time {total:.1f} s")
    head = f"{'rung':<8} {'ndof':>7} {'wall s':>8} " + " ".join(f"{q:>12}" for q in spec.quantities)
    print(head)
    for r in rungs:
        errs = " ".join(f"{100 * r.errors[q]:11.4f}%" if math.isfinite(r.errors[q])
                        else f"{'-':>12}" for q in spec.quantities)
        print(f"{r.label:<8} {r.ndof:>7} {r.wall_time_s:>8.2f} {errs}")
    if analysis.orders:
        print("observed order along " + ", ".join(spec.sequence) + ": "
              + ", ".join(f"{q} {v:.2f}" if v is not None else f"{q} -"
                          for q, v in analysis.orders.items()))
    print("Pareto front: " + "; ".join(f"{q}: {', '.join(v)}" for q, v in analysis.pareto.items()))
    if changes:
        print("\ntime tolerance against wall time; change against the next tighter tolerance")
        for c in changes:
            diff = " ".join(f"{q} {_fmt(c['quantities'][q])}"
                            + (f" ({100 * c['change'][q]:.3g} %)" if c["change"].get(q)
                               is not None else "") for q in spec.quantities)
            against = (f" against {c['tighter']} ({c['tighter_wall_time_s']:.1f} s)"
                       if c["tighter"] else "")
            print(f"  {c['label']:<8} {c['status']:<10} {c['wall_time_s']:8.1f} s  {diff}"
                  f"{against}")
    print(f"written: {stem}.csv, .json, .png")
    return 0


def _numbers(text: str) -> list[float]:
    """The comma-separated numbers of ``--tolerances``."""
    from workbench.errors import InputError

    try:
        return [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise InputError("--tolerances", text, "comma-separated numbers > 0") from None


if __name__ == "__main__":
    sys.exit(main())
