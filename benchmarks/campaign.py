"""Campaign throughput: runs per minute, serial in this process against the local Dask engine
with 1 and 2 worker processes, side by side, on the same runs of the default envelope.

The engine's times include starting the local cluster (its workers import ``breaker``) and
closing it, as a user's campaign does; the serial one imports nothing new. On a machine with
other load the ratio, not the absolute rate, is the figure to read. Run:
``.venv/bin/python benchmarks/campaign.py [RUNS]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

# before breaker: keep benchmarks/can.py from shadowing python-can (inline, not _timing: the
# engine's worker processes re-run this file with the already cleaned path)
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import breaker  # noqa: E402
from breaker.model.site import default_site  # noqa: E402
from breaker.runs.campaign import make_tasks, run_campaign  # noqa: E402
from breaker.runs.envelope import load_spec  # noqa: E402

RUNS = 8


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else RUNS
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    env = load_spec(None)
    tasks = make_tasks(boom.description.xml, site, env, [11, 35, 15, 31, 23], runs, seed=1)
    rows = []
    for label, workers in (("serial", 0), ("local engine, 1 worker", 1), ("local engine, 2 workers", 2)):
        t0 = time.perf_counter()
        c0 = time.process_time()
        result = run_campaign(tasks, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        rows.append((label, len(result.rows), wall, cpu))
    base = rows[0][2]
    print(f"campaign of {runs} runs, default envelope, x88_540r ({os.cpu_count()} cores)")
    print(f"{'engine':<26}{'runs':>6}{'wall s':>9}{'runs/min':>10}{'vs serial':>11}{'client CPU s':>14}")
    for label, n, wall, cpu in rows:
        print(f"{label:<26}{n:>6}{wall:>9.1f}{60.0 * n / wall:>10.1f}{base / wall:>10.2f}x{cpu:>14.1f}")


if __name__ == "__main__":
    main()
