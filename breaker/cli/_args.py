"""Argument types of the command line: a bad value is one argparse error line, exit 2."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import threading
from collections.abc import Iterator


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def finite(text: str) -> float:
    """A finite number (NaN and infinities refused)."""
    return _number(text)


def positive(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be > 0")
    return value


def positive_seconds(text: str) -> float:
    """A finite time > 0 (s)."""
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be > 0 s")
    return value


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 0")
    return value


def port_number(text: str) -> int:
    """A TCP port, 0 (any free port) to 65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value}: a port is 0 (any free port) to 65535")
    return value



@contextlib.contextmanager
def serving(
    tool: str, priority: int, cpu: int | None = None, pin: bool = False, refused: list[str] | None = None
) -> Iterator[threading.Event]:
    """A long-running tool's frame: SIGINT and SIGTERM set the event it yields (their handlers are
    restored on exit; only on the main thread), and SCHED_FIFO at ``priority`` (and with ``pin``
    the CPU ``cpu``, the last one when None) is asked for, what was refused printed once,
    prefixed by ``tool``, and appended to ``refused``."""
    from breaker.plants.can.realtime import request_real_time

    done = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        done.set()

    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    for line in request_real_time(priority, cpu, pin=pin):
        print(f"{tool}: {line}", flush=True)
        if refused is not None:
            refused.append(line)
    try:
        yield done
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
