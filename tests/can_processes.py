"""Processes of the two-process CAN tests: the bus server, sim-node and the controller, each a
real ``breaker`` process on 127.0.0.1, bounded in time and always ended."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: Longest wait for one expected line (s): process start-up (imports) on a loaded machine.
START_S = 120.0


class Proc:
    """One ``python -m breaker.cli ...`` process, its output in a file."""

    def __init__(self, name: str, args: list[str], out: Path):
        self.name = name
        self.out = out
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
        self._file = out.open("w")
        self.p = subprocess.Popen(
            [sys.executable, "-m", "breaker.cli", *args], stdout=self._file, stderr=subprocess.STDOUT, env=env
        )

    def lines(self) -> list[str]:
        return self.out.read_text().splitlines()

    def wait_for(self, text: str, timeout_s: float = START_S) -> str:
        """The first output line holding ``text``; fails after ``timeout_s`` or if the process ends."""
        polls = int(timeout_s / 0.05)
        for _ in range(polls):
            for line in self.lines():
                if text in line:
                    return line
            if self.p.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"{self.name}: no line with {text!r}; output:\n" + "\n".join(self.lines()[-30:]))

    def wait_event(
        self, prefix: str, pred: Callable[[dict[str, Any]], bool], after: int = 0, timeout_s: float = START_S
    ) -> dict[str, Any]:
        """The first event (a JSON line after ``prefix``) at output line ``after`` or later for
        which ``pred`` holds; fails after ``timeout_s`` or if the process ends."""
        polls = int(timeout_s / 0.05)
        for _ in range(polls):
            for line in self.lines()[after:]:
                if prefix not in line:
                    continue
                try:
                    ev = json.loads(line.split(prefix, 1)[1])
                except ValueError:  # a line still being written: read again at the next poll
                    continue
                if pred(ev):
                    return ev
            if self.p.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"{self.name}: no such {prefix!r} event; output:\n" + "\n".join(self.lines()[-30:]))

    def events(self, prefix: str) -> list[dict[str, Any]]:
        return [json.loads(line.split(prefix, 1)[1]) for line in self.lines() if prefix in line]

    def json_line(self, prefix: str) -> dict[str, Any]:
        got = [json.loads(line.split(prefix, 1)[1]) for line in self.lines() if prefix in line]
        assert got, f"{self.name}: no {prefix!r} line:\n" + "\n".join(self.lines()[-30:])
        return got[-1]

    def kill(self) -> None:
        """SIGKILL: the process dies as a machine loses power."""
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait(10)

    def stop(self, timeout_s: float = 30.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout_s``; the exit status."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
            try:
                self.p.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(10)
        self._file.close()
        return int(self.p.returncode)

    def finish(self, timeout_s: float) -> int:
        """Wait for the process to end by itself (killed after ``timeout_s``); the exit status."""
        try:
            self.p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait(10)
            raise AssertionError(f"{self.name} did not end within {timeout_s} s:\n" + "\n".join(self.lines()[-30:])) from None
        self._file.close()
        return int(self.p.returncode)


class Procs:
    """Every process a test started; :meth:`close` ends them all (teardown)."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.all: list[Proc] = []
        self.url = ""

    def start(self, name: str, *args: str) -> Proc:
        p = Proc(name, list(args), self.tmp / f"{name}.out")
        self.all.append(p)
        return p

    def bus(self) -> str:
        """Start ``breaker can-bus`` on a free loopback port; its channel."""
        b = self.start("bus", "can-bus", "--port", "0")
        self.url = b.wait_for("--channel").split("--channel ", 1)[1].strip()
        assert self.url.startswith("ws://127.0.0.1:")
        return self.url

    def node(self, name: str = "node", *extra: str) -> Proc:
        n = self.start(name, "sim-node", "--interface", "remote", "--channel", self.url,
                       "--log", str(self.tmp / f"{name}.blf"), *extra)
        n.wait_for("answering SYNC")
        return n

    def close(self) -> None:
        for p in reversed(self.all):
            p.stop(5.0)
