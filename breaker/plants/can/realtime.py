"""Asking the operating system for real-time service: SCHED_FIFO and a CPU of one's own."""

from __future__ import annotations

import os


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
