"""Shared pieces of the CAN tests: a small scripted boom and the open-bus guard."""

from __future__ import annotations

import uuid
import weakref
from collections.abc import Iterator

import can
import can.interfaces.virtual
import numpy as np
import pytest

from breaker.model import Boom
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample

_BUSES: weakref.WeakSet[can.BusABC] = weakref.WeakSet()
_orig_init = can.interfaces.virtual.VirtualBus.__init__


def _tracking_init(self: can.BusABC, *args: object, **kwargs: object) -> None:
    _orig_init(self, *args, **kwargs)  # type: ignore[arg-type]
    _BUSES.add(self)


can.interfaces.virtual.VirtualBus.__init__ = _tracking_init  # type: ignore[method-assign]


def open_buses() -> set[int]:
    """Ids of the virtual buses open now."""
    return {id(b) for b in _BUSES if not b._is_shutdown}


def close_leaked(before: set[int]) -> list[str]:
    """Shut down every bus opened since ``before`` and still open; return their channels."""
    left = [b for b in _BUSES if not b._is_shutdown and id(b) not in before]
    for b in left:
        b.shutdown()
    return [str(b.channel_info) for b in left]


@pytest.fixture(autouse=True)
def no_open_buses() -> Iterator[None]:
    """Fail a test that leaves a python-can bus open (as python-can's own test suite does)."""
    before = open_buses()
    yield
    left = close_leaked(before)
    if left:
        pytest.fail(f"test left {len(left)} CAN bus(es) open: {left}")


def channel() -> str:
    """A fresh virtual bus name, so tests never hear each other."""
    return f"test-{uuid.uuid4().hex[:10]}"


class ScriptedPlant(Plant):
    """A kinematic stand-in boom: joint speed proportional to spool, pressures holding gravity.

    Each joint moves at ``spool * v_max`` (URDF velocity limit); chamber pressures are the
    ones that hold the gravity load (``J_c^T f = G``) on top of the tank pressure, with seeded
    white noise of ``noise`` (Pa) per transducer.
    """

    def __init__(self, boom: Boom, q0: np.ndarray | None = None, period: float = 0.01,
                 noise: float = 0.3e5, seed: int = 0):
        super().__init__(boom, period)
        self.noise = noise
        self.seed = seed
        self.q = boom.neutral().copy() if q0 is None else np.array(q0, dtype=float)
        self.t = 0.0
        self.command = Command.neutral(len(boom.actuators))
        self.steps = 0

    def _read(self) -> SensorSample:
        f = self.boom.actuator_forces(self.q, self.boom.gravity(self.q))
        tank = 2e5
        p1 = tank + np.maximum(f, 0.0) / self.boom.area_1
        p2 = tank + np.maximum(-f, 0.0) / self.boom.area_2
        if self.noise > 0.0:  # a live transducer's noise (the frozen-value check looks for it), seeded by step
            e = np.random.default_rng([self.seed, self.steps]).normal(0.0, self.noise, 2 * p1.size)
            p1, p2 = p1 + e[: p1.size], p2 + e[p1.size:]
        return SensorSample(
            time=self.t, q=self.q.copy(), p1=p1, p2=p2, hammer_on=self.command.hammer_on,
            extra={"supply_pressure_pa": 21e6, "tank_pressure_pa": tank},
        )

    def _write(self, command: Command) -> None:
        self.command = command

    def _advance(self) -> None:
        v = np.zeros(self.boom.nq)
        act = [a.index for a in self.boom.actuators]
        if self.command.enable:
            v[act] = self.command.spool * self.boom.v_max[act]
        self.q = np.clip(self.q + v * self.control_period, self.boom.q_lower, self.boom.q_upper)
        self.t += self.control_period
        self.steps += 1


class SineController:
    """Moves every joint back and forth; hammer never on."""

    def __init__(self, n: int, amplitude: float = 0.5, period: float = 0.01):
        self.n = n
        self.k = 0
        self.amplitude = amplitude
        self.period = period

    def step(self, sample: SensorSample) -> Command:
        self.k += 1
        spool = self.amplitude * np.sin(2 * np.pi * 0.5 * self.k * self.period + np.arange(self.n))
        return Command(spool, hammer_on=False, enable=True)


class HoldController:
    """Drives every joint to a goal with a saturated P law on the measured angles."""

    def __init__(self, goal: np.ndarray, gain: float = 2.0):
        self.goal = np.asarray(goal, dtype=float)
        self.gain = gain

    def step(self, sample: SensorSample) -> Command:
        if sample.fault is not None or not np.all(np.isfinite(sample.q)):
            return Command(np.zeros(self.goal.size), enable=False)
        return Command(np.clip(self.gain * (self.goal - sample.q), -1.0, 1.0), hammer_on=False, enable=True)
