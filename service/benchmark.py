"""Benchmark: the same sweep of coarse jobs with 1 and with 2 embedded workers, side by side.

``python -m service.benchmark [--jobs 8] [--end-time 0.3]`` starts a fresh
service for each worker count, warms its workers up with one job each, then
times the sweep from submission until every job has finished, and prints both
wall times and their ratio (the target for 2 workers is at most 0.6).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from .client import EmbeddedService

TARGET_RATIO = 0.6


def time_sweep(workers: int, base: dict, vary: dict, data_dir: Path) -> float:
    """Wall time of the sweep on a fresh service with ``workers`` warmed-up workers."""
    with EmbeddedService(data_dir, workers=workers) as svc:
        client = svc.client()
        warm = client.submit_sweep("turek_hron", {"level": [0] * workers},
                                   base={"case": "CSM1", "order": 2})
        client.wait(warm["id"], poll=0.1, progress=False)
        start = time.perf_counter()
        sweep = client.submit_sweep("turek_hron", vary, base=base)
        final = client.wait(sweep["id"], poll=0.1, progress=False)
        elapsed = time.perf_counter() - start
        if final["state"] != "succeeded":
            raise RuntimeError(f"benchmark sweep ended {final['state']}: {final['errors']}")
        return elapsed


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its result."""
    parser = argparse.ArgumentParser(prog="python -m service.benchmark", description=__doc__)
    parser.add_argument("--jobs", type=int, default=8, help="jobs in the sweep (default 8)")
    parser.add_argument("--end-time", type=float, default=0.3,
                        help="simulated seconds of each CSM3 job (dt 0.01; default 0.3)")
    args = parser.parse_args(argv)
    base = {"case": "CSM3", "order": 2, "dt": 0.01, "end_time": args.end_time}
    vary = {"theta_shift": [1.0 + 0.125 * i for i in range(args.jobs)]}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="fsi-bench-") as tmp:
        t1 = time_sweep(1, base, vary, Path(tmp) / "one")
        t2 = time_sweep(2, base, vary, Path(tmp) / "two")
    ratio = t2 / t1
    print(f"sweep of {args.jobs} jobs (turek_hron {base}, varying theta_shift)")
    print(f"  1 worker : {t1:7.2f} s")
    print(f"  2 workers: {t2:7.2f} s")
    print(f"  ratio    : {ratio:7.3f}  (target <= {TARGET_RATIO}: "
          f"{'met' if ratio <= TARGET_RATIO else 'NOT met'})")
    print(f"  {os.cpu_count()} cores; 1-minute load average {load_before:.2f} before the runs "
          "(other work on the cores hides the speed-up of the second worker)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
