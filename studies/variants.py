"""Run a scene in several variants side by side and compare cost and results.

    python -m studies.variants robotic_fish --set cycles=1.5 --set ramp_cycles=0.5 \\
        --variant displacement: --variant hu_washizu:solid_form=hu_washizu \\
        --json docs/figures/variants_fish_2d_3hz.json

Each variant is ``NAME:NAME=VALUE,NAME=VALUE`` (parameters over the common
``--set`` ones; nothing after the colon: the common ones alone).  The
variants run as separate processes (``python -m workbench run ... --out``,
their ``result.h5`` read back) with ``--threads`` threads each, ``--parallel``
of them at a time, so two variants on two cores share the machine's load alike: their wall times are
comparable, their ratio is the figure to quote.  For each variant it prints
the wall time, Newton iterations, factorisations and failed attempts per
step, the seconds spent refreshing Jacobians and compiling integrands, the
time steps' own cost (seconds, Newton iterations and factorisations per time
step, a static preload step such as pneunet's gravity step left out), and
the headline quantities with their relative difference from the first
variant.  ``--env NAME:VAR=VALUE,...`` runs variant NAME with environment
variables set (e.g. ``CCACHE_DISABLE=1`` against a warm compiler cache: with
``--parallel 1`` the variants run one after the other, in the order given).  A benchmark: it
reports, it does not judge.  Exit code 2 for bad arguments, 3 if a variant
failed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from workbench.jsontext import dumps
from workbench.quantities import format_number

from . import common

#: Solver figures copied from a run's metadata into its row.
SOLVER_KEYS = ("ndof", "steps", "newton_iterations_per_step", "factorizations_per_step",
               "failed_steps", "substeps", "rejected_steps", "tolerance_exceeded",
               "accepted_steps", "newton_iterations_per_accepted_step",
               "factorizations_per_accepted_step",
               "newton_iterations", "factorizations", "refresh_time_s", "wall_time_s",
               "compile_time_s", "wall_per_step_s", "krylov_products")


#: The time steps' own figures (:func:`time_step_work`).
STEP_KEYS = ("step_newton_per_step", "step_factorizations_per_step")


def time_step_work(series: dict) -> dict:
    """Newton iterations and factorisations per time step after the initial state (a
    static preload step's work left out), from a result's cumulative solver series."""
    n, f = series.get("newton_iterations_total"), series.get("factorizations_total")
    if n is None or f is None or len(n) < 2:
        return {}
    steps = len(n) - 1
    return {"step_newton_per_step": float(n[-1] - n[0]) / steps,
            "step_factorizations_per_step": float(f[-1] - f[0]) / steps}


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``NAME:A=1,B=2`` to ``("NAME", ["A=1", "B=2"])``."""
    from workbench.errors import InputError

    name, sep, rest = text.partition(":")
    if not sep or not name:
        raise InputError("--variant", text, "NAME:NAME=VALUE,... (e.g. 'hw:solid_form=hu_washizu')")
    sets = [s for s in rest.split(",") if s]
    for s in sets:
        if "=" not in s:
            raise InputError("--variant", text, "parameters as NAME=VALUE separated by commas")
    return name, sets


def run_variant(scene: str, sets: list[str], threads: int,
                env: dict[str, str] | None = None) -> dict:
    """One run as its own process (with ``env`` added to the environment): its result's
    status, quantities, error and metadata, and the process's wall time."""
    from workbench.result import Result

    with tempfile.TemporaryDirectory() as out_dir:
        cmd = [sys.executable, "-m", "workbench", "run", scene, "--quiet", "--out", out_dir,
               "--threads", str(threads)]
        for s in sets:
            cmd += ["--set", s]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True,
                              env={**os.environ, **(env or {})})
        wall = time.perf_counter() - t0
        path = Path(out_dir) / "result.h5"
        if not path.exists():
            return {"status": "failed", "process_wall_s": wall,
                    "error": {"message": proc.stderr.strip()[-2000:]}}
        res = Result.from_hdf5(path)
    return {"status": res.status, "quantities": res.quantities, "error": res.error,
            "metadata": {**res.metadata, **time_step_work(res.series)},
            "process_wall_s": wall}


def row_of(name: str, sets: list[str], out: dict, first: dict | None) -> dict:
    """The compared figures of one variant (relative differences against ``first``)."""
    meta = out.get("metadata", {})
    row = {"variant": name, "sets": sets, "env": out.get("env", {}),
           "status": out.get("status"),
           "process_wall_s": out.get("process_wall_s"),
           **{k: meta.get(k) for k in SOLVER_KEYS + STEP_KEYS},
           "quantities": out.get("quantities", {})}
    if out.get("status") != "succeeded":
        row["error"] = out.get("error")
    if first is not None and first.get("quantities"):
        row["difference"] = {k: (v - first["quantities"][k]) / first["quantities"][k]
                             for k, v in row["quantities"].items()
                             if first["quantities"].get(k) not in (None, 0.0)
                             and isinstance(v, (int, float))}
    return row


def print_rows(rows: list[dict], out=sys.stdout) -> None:
    head = ("variant", "status", "wall s", "steps taken", "Newton/step", "fact./step",
            "failed", "rejected", "refresh s", "compile s", "process s", "s/step",
            "step Newton", "step fact.")
    print("  ".join(f"{h:>12}" for h in head), file=out)
    for r in rows:
        cells = (r["variant"], r["status"], r.get("wall_time_s"), r.get("accepted_steps"),
                 r.get("newton_iterations_per_accepted_step"),
                 r.get("factorizations_per_accepted_step"),
                 r.get("failed_steps"), r.get("rejected_steps"),
                 r.get("refresh_time_s"), r.get("compile_time_s"), r.get("process_wall_s"),
                 r.get("wall_per_step_s"), *(r.get(k) for k in STEP_KEYS))
        print("  ".join(f"{format_number(c):>12}" for c in cells), file=out)
        for k, v in r["quantities"].items():
            diff = r.get("difference", {}).get(k)
            extra = f"  ({100 * diff:+.3f} %)" if diff is not None else ""
            print(f"{'':>14}{k} = {format_number(v)}{extra}", file=out)


def main(argv=None, prog=None) -> int:
    p = common.parser(__file__, __doc__, prog)
    p.add_argument("scene")
    common.add_set(p, "a parameter of every variant")
    p.add_argument("--variant", action="append", default=[], metavar="NAME:SETS",
                   help="a variant: NAME:NAME=VALUE,... (at least one)")
    p.add_argument("--env", action="append", default=[], metavar="NAME:VARS",
                   help="environment of variant NAME: NAME:VAR=VALUE,...")
    p.add_argument("--threads", type=int, default=1, help="threads per run (default 1)")
    p.add_argument("--parallel", type=int, default=2, help="runs at a time (default 2)")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = p.parse_args(argv)
    return common.run(lambda: _main(args), args.log_level)


def _main(args) -> int:
    from workbench.cli import parse_sets
    from workbench.errors import InputError

    parse_sets(args.set)
    variants = [parse_variant(v) for v in args.variant]
    if not variants:
        raise InputError("--variant", None, "at least one variant")
    common.check_params(args.scene, [parse_sets(args.set + sets) for _, sets in variants])
    envs = {name: parse_sets(sets) for name, sets in map(parse_variant, args.env)}
    for name in envs:
        if name not in dict(variants):
            raise InputError("--env", name, "the name of a --variant")
    with ThreadPoolExecutor(max(1, args.parallel)) as pool:
        outs = list(pool.map(lambda v: run_variant(args.scene, args.set + v[1], args.threads,
                                                   envs.get(v[0])), variants))
    for (name, _), out in zip(variants, outs, strict=True):
        out["env"] = envs.get(name, {})
    rows = []
    for (name, sets), out in zip(variants, outs, strict=True):
        rows.append(row_of(name, sets, out, outs[0] if rows else None))
    print_rows(rows)
    if args.json:
        with open(args.json, "w") as f:
            f.write(dumps({"scene": args.scene, "sets": args.set, "threads": args.threads,
                           "parallel": args.parallel, "rows": rows}, indent=1))
    return 0 if all(r["status"] == "succeeded" for r in rows) else 3


if __name__ == "__main__":
    sys.exit(main())
