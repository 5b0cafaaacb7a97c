"""Benchmark: run scene cases at their default settings and compare with the references.

    python -m studies.bench turek_hron                       # CSM1, CFD1, FSI1
    python -m studies.bench turek_hron --cases FSI2,FSI3     # the unsteady ones (long)
    python -m studies.bench turek_hron --cases FSI1 --set order=2 --json out.json
    python -m studies.bench turek_hron --from-json out.json --markdown  # table for a README

For every case and quantity it prints the value, the 2006 and the fine
Featflow reference, the relative error against the fine one, and the run's
wall time (and the process's CPU time: on a shared machine the wall time
includes waiting for a core), ndof, steps, Newton iterations and
factorisations per step, and
(unsteady cases) the wall time per simulated second beside the ratio of
the wall time per step to the irreducible work of a step -- one residual
evaluation plus one solve with an existing factorisation, timed at the end
of the same run.  This
is a benchmark, not a test: it reports, it does not judge.
"""

from __future__ import annotations

import json
import math
import sys
import time

from workbench.jsontext import dumps
from workbench.quantities import format_number as _fmt
from workbench.quantities import relative_error

from . import common

DEFAULT_CASES = {"turek_hron": ("CSM1", "CFD1", "FSI1")}


def bench_turek_hron(cases, extra: dict[str, str], progress: bool = True,
                     out_dir: str | None = None) -> list[dict]:
    """Run the Turek-Hron cases; one row per case and quantity (HDF5 per case in ``out_dir``)."""
    from models import turek_hron as th
    from workbench.errors import NumericalError
    from workbench.parallel import threads
    from workbench.params import make_config
    from workbench.progress import TimeBar

    rows = []
    for case in cases:
        cfg = make_config(th.Config, {**extra, "case": case})
        t0, c0 = time.perf_counter(), time.process_time()
        bar = TimeBar(case) if progress and not cfg.steady else None
        try:
            with threads():
                res = th.run(cfg, progress=bar,
                             out_dir=f"{out_dir}/{case}" if out_dir else None)
        except NumericalError as err:
            res = err.result
            print(f"{case}: {err}", file=sys.stderr)
        finally:
            if bar is not None:
                bar.close()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        simulated = res.metadata.get("t_end") if res is not None and not cfg.steady else None
        ref_old = th.reference_values(case, "turek_hron_2006")
        ref_fine = th.reference_values(case, "featflow_fine")
        has_fine = "featflow_fine" in th.REFERENCE["cases"][case]
        for key in th.quantity_names(cfg):
            v = res.quantities.get(key) if res is not None else None
            fine = ref_fine.get(key) if has_fine else None
            old = ref_old.get(key)
            against = fine if fine is not None else old
            err = relative_error(v, against)
            err = err if math.isfinite(err) else None
            rows.append({"case": case, "quantity": key, "value": v, "ref_2006": old,
                         "ref_fine": fine, "rel_error": err,
                         "error_against": "featflow_fine" if fine is not None else "2006",
                         "wall_time_s": wall, "cpu_time_s": cpu, "ndof": res.ndof if res else None,
                         "steps": res.metadata.get("steps") if res else None,
                         "newton_per_step": res.metadata.get("newton_iterations_per_step")
                         if res else None,
                         "factorizations_per_step": res.metadata.get("factorizations_per_step")
                         if res else None,
                         "step_cost_ratio": res.metadata.get("step_cost_ratio") if res else None,
                         "simulated_s": simulated,
                         "status": res.status if res else "failed",
                         "params": res.params if res else {}})
    return [_with_cost_per_simulated_second(r) for r in rows]


def _with_cost_per_simulated_second(row: dict) -> dict:
    """``row`` with its wall time per simulated second (None for a steady case).

    A row written before the rows carried ``simulated_s`` gets it from the run's
    ``end_time``, or the case's default where the run kept it."""
    simulated = row.get("simulated_s")
    if "simulated_s" not in row:
        from models import turek_hron as th

        case = th.CASES.get(row.get("case"))
        end = (row.get("params") or {}).get("end_time") or (case.end_time if case else None)
        simulated = end if case is not None and not case.steady and end else None
    wall = row.get("wall_time_s")
    return {**row, "simulated_s": simulated,
            "wall_per_simulated_s": wall / simulated if simulated and wall else None}


def print_table(rows: list[dict], out=None) -> None:
    out = out or sys.stdout  # the stream of the moment (not the one at import)
    head = (f"{'case':<5} {'quantity':<16} {'value':>12} {'ref 2006':>12} {'ref fine':>12} "
            f"{'error':>8} {'wall s':>8} {'ndof':>7} {'steps':>6} {'newton/st':>9} {'fact/st':>7} "
            f"{'cost/irr':>8} {'wall/sim s':>10}")
    print(head, file=out)
    print("-" * len(head), file=out)
    for r in rows:
        err = f"{100 * r['rel_error']:.3f}%" if r["rel_error"] is not None else "-"
        print(f"{r['case']:<5} {r['quantity']:<16} {_fmt(r['value']):>12} "
              f"{_fmt(r['ref_2006']):>12} {_fmt(r['ref_fine']):>12} {err:>8} "
              f"{r['wall_time_s']:>8.2f} {_fmt(r['ndof'], 'd'):>7} {_fmt(r['steps'], 'd'):>6} "
              f"{_fmt(r['newton_per_step'], '.2f'):>9} "
              f"{_fmt(r['factorizations_per_step'], '.3f'):>7} "
              f"{_fmt(r['step_cost_ratio'], '.2f'):>8} "
              f"{_fmt(r.get('wall_per_simulated_s'), '.1f'):>10}", file=out)


def markdown_table(rows: list[dict]) -> str:
    """The rows as a Markdown table (for the README), one line per quantity."""
    lines = ["| case | quantity | value | ref 2006 | ref fine | error | wall | steps | "
             "Newton/step | fact./step | cost/irreducible | wall per simulated s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    seen = set()
    for r in rows:
        first = r["case"] not in seen
        seen.add(r["case"])
        err = f"{100 * r['rel_error']:.2f} %" if r["rel_error"] is not None else "-"
        cpu = r.get("cpu_time_s")
        wall = f"{r['wall_time_s'] / 60:.1f} min" + (f" ({cpu / 60:.1f} CPU)" if cpu else "")
        run = ([wall, _fmt(r["steps"], "d"),
                _fmt(r["newton_per_step"], ".2f"), _fmt(r["factorizations_per_step"], ".3f"),
                _fmt(r["step_cost_ratio"], ".2f"),
                _fmt(r.get("wall_per_simulated_s"), ".1f")] if first else [""] * 6)
        lines.append("| " + " | ".join([r["case"] if first else "", r["quantity"],
                                        _fmt(r["value"]), _fmt(r["ref_2006"]),
                                        _fmt(r["ref_fine"]), err] + run) + " |")
    return "\n".join(lines)


def main(argv=None, prog=None) -> int:
    p = common.parser(__file__, __doc__, prog)
    p.add_argument("scene", choices=sorted(DEFAULT_CASES))
    p.add_argument("--cases", help="comma-separated cases (default: CSM1,CFD1,FSI1)")
    common.add_set(p, "override a parameter for every case")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.add_argument("--from-json", metavar="FILE", help="print the table of rows written "
                   "earlier with --json instead of running")
    p.add_argument("--markdown", action="store_true", help="print a Markdown table")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--out", metavar="DIR", help="write each case's result (HDF5) to DIR/CASE")
    args = p.parse_args(argv)
    return common.run(lambda: _main(args), args.log_level)


def _main(args) -> int:
    from workbench.cli import parse_sets

    cases = args.cases.split(",") if args.cases else list(DEFAULT_CASES[args.scene])
    extra = parse_sets(args.set)
    if args.from_json:
        with open(args.from_json) as f:
            rows = [_with_cost_per_simulated_second(r) for r in json.load(f)]
    else:
        common.check_params(args.scene, [{**extra, "case": c} for c in cases])
        rows = bench_turek_hron(cases, extra, progress=not args.quiet, out_dir=args.out)
    if args.markdown:
        print(markdown_table(rows))
    else:
        print_table(rows)
    if args.json:
        with open(args.json, "w") as f:
            f.write(dumps(rows, indent=1))
    return 0 if all(r.get("status") == "succeeded" for r in rows) else 3


if __name__ == "__main__":
    sys.exit(main())
