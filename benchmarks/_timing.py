"""Shared timing helper for the benchmarks: medians of many short batches.

Import it before anything that imports python-can: it takes the benchmarks folder off
``sys.path``, where ``benchmarks/can.py`` (the issue's name for the CAN benchmark) would
otherwise shadow the ``can`` package.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]


def per_call(fn: Callable[[], object], batches: int = 200, batch: int = 50) -> list[float]:
    """Seconds per call, one value per batch (after a warm-up batch)."""
    for _ in range(batch):
        fn()
    out = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        out.append((time.perf_counter() - t0) / batch)
    return out


def median_us(fn: Callable[[], object], **kw: int) -> float:
    """Median time per call (us)."""
    return 1e6 * statistics.median(per_call(fn, **kw))


def interleaved_us(fns: dict[str, Callable[[], object]], batches: int = 200, batch: int = 50) -> dict[str, float]:
    """Median time per call (us) of each function, their batches interleaved (one batch of
    each in turn), so that a change of the machine's load between them cancels in their ratios."""
    for fn in fns.values():
        for _ in range(batch):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(batches):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(batch):
                fn()
            times[name].append((time.perf_counter() - t0) / batch)
    return {name: 1e6 * statistics.median(v) for name, v in times.items()}
