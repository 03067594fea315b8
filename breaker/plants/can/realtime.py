"""Real time: asking the operating system for SCHED_FIFO and a CPU of one's own, and the
driver's cycle paced by the monotonic clock with its overrun policy."""

from __future__ import annotations

import os
import time
from collections import deque


def request_real_time(priority: int, cpu: int | None = None, pin: bool = True) -> list[str]:
    """Ask for SCHED_FIFO at ``priority`` and (with ``pin``) one CPU for this process.

    Threads started afterwards inherit both. Nothing is raised: where the system refuses
    (no CAP_SYS_NICE, no such CPU, not Linux), the process runs on as it was.

    Args:
        priority: SCHED_FIFO priority, 1..99; 0 asks for nothing.
        cpu: The CPU to pin to; the last one when None.
        pin: Whether to pin at all.

    Returns:
        What was refused, one sentence each (empty when everything was granted).
    """
    said = []
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, OSError, AttributeError, ValueError) as err:
            said.append(f"SCHED_FIFO {priority} not permitted ({err}); running with the normal scheduler")
    if pin:
        try:
            cpus = sorted(os.sched_getaffinity(0))
            os.sched_setaffinity(0, {cpus[-1] if cpu is None else cpu})
        except (PermissionError, OSError, AttributeError, ValueError) as err:
            said.append(f"CPU affinity not set ({err})")
    return said


class CyclePacer:
    """The driver's real-time cycle: each SYNC slot on the monotonic clock, and the overrun policy.

    Slot ``k`` is due at ``t0 + k * period`` (s, ``time.monotonic()``). A cycle that starts more
    than one period late (an overrun) does not try to catch up: the slots missed are skipped
    (the schedule moves on by whole periods, so no burst of SYNCs), the overrun is counted, and
    more than ``limit`` of them within ``window`` cycles are a fault (:meth:`wait` says which).

    Args:
        period: The cycle period (s).
        limit: Overruns tolerated within ``window`` cycles.
        window: The window of ``limit`` (cycles).

    Attributes:
        t0: Monotonic time of slot 0 (s).
        lateness: How late each cycle started against its slot (s).
        overruns: Cycles that started more than one period late.
    """

    def __init__(self, period: float, limit: int, window: int):
        self.period = period
        self.limit = limit
        self.window = window
        self.t0 = time.monotonic()
        self.lateness: list[float] = []
        self.overruns = 0
        self._overrun_cycles: deque[int] = deque()

    def anchor(self, start: float, cycle: int) -> None:
        """Slot ``cycle`` started at monotonic time ``start`` (s): the schedule from there on."""
        self.t0 = start - cycle * self.period

    def wait(self, cycle: int) -> str | None:
        """Sleep until slot ``cycle + 1``; the fault when the overruns exceed the limit, else None."""
        period = self.period
        target = self.t0 + (cycle + 1) * period
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        late = time.monotonic() - target
        self.lateness.append(late)
        if late <= period:
            return None
        self.t0 += int(late // period) * period
        self.overruns += 1
        self._overrun_cycles.append(cycle)
        while self._overrun_cycles and cycle - self._overrun_cycles[0] >= self.window:
            self._overrun_cycles.popleft()
        if len(self._overrun_cycles) <= self.limit:
            return None
        return (
            f"control cycle overran its period {len(self._overrun_cycles)} times within "
            f"{self.window} cycles (limit {self.limit}); last {late * 1e3:.1f} ms late"
        )
