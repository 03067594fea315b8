"""The one control loop (``run_loop``) and its pacer, against hand-written plants and controllers.

The plants here count what is done to them (reads, writes, advances) on their own clock, so
every check is a count or an order; the pacer runs on a fake clock (its deadlines are exact
arithmetic there) and once, bounded, on the real one with assertions on counts only.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

import breaker
from breaker.errors import InvalidParameter, PlantError
from breaker.plants import LoopResult, NeutralController, Pacer, Plant, StopReason, run_loop
from breaker.signals import Command, SensorSample

PERIOD = 0.01


class CountingPlant(Plant):
    """A plant whose clock is its number of advances; it logs every call and can fail on cue.

    Args:
        boom: Any boom (only its actuator count matters).
        fail_read_at: Raise from the read of this cycle (0-based), or never.
        fail_advance_at: Raise from the advance of this cycle, or never.
        on_read: Called inside every read with the cycle number (lets a test interleave).
    """

    def __init__(self, boom: breaker.Boom, fail_read_at: int = -1, fail_advance_at: int = -1, on_read=None):  # type: ignore[no-untyped-def]
        super().__init__(boom, PERIOD)
        self.n = len(boom.actuators)
        self.steps = 0
        self.calls: list[tuple[str, int]] = []
        self.written: list[Command] = []
        self.fail_read_at = fail_read_at
        self.fail_advance_at = fail_advance_at
        self.on_read = on_read

    @property
    def truth(self) -> int:
        """The ground truth: how many periods have passed."""
        return self.steps

    def _read(self) -> SensorSample:
        self.calls.append(("read", self.steps))
        if self.on_read is not None:
            self.on_read(self.steps)
        if self.steps == self.fail_read_at:
            raise PlantError("encoder bus lost (injected)")
        z = np.zeros(self.n)
        return SensorSample(time=self.steps * PERIOD, q=np.zeros(0), p1=z, p2=z)

    def _write(self, command: Command) -> None:
        self.calls.append(("write", self.steps))
        self.written.append(command)

    def _advance(self) -> None:
        self.calls.append(("advance", self.steps))
        if self.steps == self.fail_advance_at:
            raise PlantError("valve node silent (injected)")
        self.steps += 1


class Working:
    """Spools half open, hammer on; raises ``error`` on the sample of cycle ``fail_at``."""

    def __init__(self, n: int, fail_at: int = -1, error: BaseException | None = None):
        self.n = n
        self.fail_at = fail_at
        self.error = error or RuntimeError("controller bug (injected)")
        self.seen: list[float] = []

    def step(self, sample: SensorSample) -> Command:
        if len(self.seen) == self.fail_at:
            raise self.error
        self.seen.append(sample.time)
        return Command(np.full(self.n, 0.5), hammer_on=True, enable=True)


@pytest.fixture(scope="module")
def boom() -> breaker.Boom:
    return breaker.load_boom("mc_compact")


def _is_neutral(command: Command) -> bool:
    return not command.enable and not command.hammer_on and not np.any(command.spool)


def test_a_cycle_is_read_write_advance_and_the_budget_counts_cycles(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    ctrl = Working(plant.n)
    result = run_loop(plant, ctrl, 7)
    assert (result.cycles, result.stop, result.error) == (7, StopReason.CYCLES, None)
    assert plant.calls == [(what, k) for k in range(7) for what in ("read", "write", "advance")]
    assert len(result.samples) == len(result.commands) == 7 and result.truths == []
    assert [s.time for s in result.samples] == ctrl.seen == [k * PERIOD for k in range(7)]
    assert all(c.hammer_on and c.enable for c in result.commands)  # a clean end touches nothing


def test_recording_off_and_truth_on(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    quiet = run_loop(plant, Working(plant.n), 4, record=False)
    assert quiet.cycles == 4 and quiet.samples == [] and quiet.commands == [] and quiet.truths == []
    plant = CountingPlant(boom)
    result = run_loop(plant, Working(plant.n), 5, truth=lambda: plant.truth)
    # the truth is the plant's right after each read: the number of periods passed before it
    assert result.truths == [0, 1, 2, 3, 4]


def test_stop_predicate_refuses_the_sample_it_sees(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    ctrl = Working(plant.n)
    result = run_loop(plant, ctrl, 100, stop=lambda s: s.time >= 3 * PERIOD - 1e-12)
    assert (result.cycles, result.stop) == (3, StopReason.PREDICATE)
    assert result.last_sample is not None and result.last_sample.time == pytest.approx(3 * PERIOD)
    assert len(ctrl.seen) == len(result.samples) == 3  # the refused sample reached no controller
    assert plant.calls[-1] == ("read", 3)


def test_time_budget_is_plant_time(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    result = run_loop(plant, Working(plant.n), max_time_s=4.5 * PERIOD)
    assert (result.cycles, result.stop) == (5, StopReason.MAX_TIME)
    with pytest.raises(InvalidParameter, match="max_time_s"):
        run_loop(plant, Working(plant.n), max_time_s=0.0)
    with pytest.raises(InvalidParameter, match="cycles"):
        run_loop(plant, Working(plant.n), -1)


def test_hook_is_called_once_per_cycle_before_the_advance(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    seen: list[tuple[SensorSample, Command, int]] = []
    result = run_loop(plant, Working(plant.n), 6, on_cycle=lambda s, c: seen.append((s, c, plant.steps)))
    assert len(seen) == result.cycles == 6
    assert all(s is rs and c is rc for (s, c, _), rs, rc in zip(seen, result.samples, result.commands, strict=True))
    assert [steps for *_, steps in seen] == list(range(6))  # the plant had not advanced yet


def test_stop_event_from_another_thread_ends_the_loop_before_the_next_cycle(boom: breaker.Boom) -> None:
    stop = threading.Event()
    reached, go = threading.Event(), threading.Event()

    def at_read(k: int) -> None:
        if k == 10:  # cycle 10 waits for the other thread to set the stop event
            reached.set()
            go.wait(10.0)

    plant = CountingPlant(boom, on_read=at_read)
    out: list[LoopResult] = []
    th = threading.Thread(target=lambda: out.append(run_loop(plant, Working(plant.n), stop_event=stop)))
    th.start()
    assert reached.wait(10.0)
    stop.set()
    go.set()
    th.join(10.0)
    assert not th.is_alive()
    (result,) = out
    assert (result.cycles, result.stop) == (11, StopReason.EVENT)  # cycle 10 finished, no 11th
    assert plant.calls[-1] == ("advance", 10)


def test_a_raising_controller_ends_in_the_safe_state_with_the_record_kept(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    result = run_loop(plant, Working(plant.n, fail_at=3), 50, truth=lambda: plant.truth)
    assert result.stop is StopReason.FAULT and isinstance(result.error, RuntimeError)
    assert "controller bug" in result.reason and result.cycles == 3
    assert len(result.samples) == len(result.commands) == len(result.truths) == 3
    assert result.last_sample is not None and result.last_sample.time == pytest.approx(3 * PERIOD)
    assert plant.calls[-1] == ("write", 3) and _is_neutral(plant.written[-1])
    assert _is_neutral(plant.last_command)
    with pytest.raises(RuntimeError, match="controller bug"):
        result.raise_error()


@pytest.mark.parametrize(("where", "cycles"), [("read", 2), ("advance", 3)])
def test_a_raising_plant_ends_in_the_safe_state(boom: breaker.Boom, where: str, cycles: int) -> None:
    plant = CountingPlant(boom, **{f"fail_{where}_at": 2})
    result = run_loop(plant, Working(plant.n), 50)
    assert result.stop is StopReason.FAULT and isinstance(result.error, PlantError)
    assert result.cycles == len(result.samples) == cycles  # an advance fault follows a written cycle
    assert _is_neutral(plant.written[-1]) and not _is_neutral(plant.written[-2])


def test_an_interrupt_is_re_raised_after_the_safe_state(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    with pytest.raises(KeyboardInterrupt):
        run_loop(plant, Working(plant.n, fail_at=2, error=KeyboardInterrupt()), 50)
    assert _is_neutral(plant.written[-1])


def test_safe_at_end_and_a_closed_plant(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    run_loop(plant, Working(plant.n), 3, safe_at_end=True)
    assert plant.calls[-1] == ("write", 3) and _is_neutral(plant.written[-1])
    plant = CountingPlant(boom)
    plant.close()
    result = run_loop(plant, Working(plant.n), 3)  # reading a closed plant is a fault, nothing written
    assert result.stop is StopReason.FAULT and result.cycles == 0


def test_neutral_controller(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)
    result = run_loop(plant, NeutralController(), 3)
    assert all(_is_neutral(c) and c.spool.shape == (plant.n,) for c in result.commands)


class FakeClock:
    """Wall time that only moves when slept or when a test says so; every sleep oversleeps."""

    def __init__(self, oversleep: float = 0.0):
        self.now = 100.0
        self.oversleep = oversleep
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s + (self.oversleep if s > 0.0 else 0.0)


def test_pacer_deadlines_do_not_drift_when_every_sleep_is_late(boom: breaker.Boom) -> None:
    clock = FakeClock(oversleep=0.001)
    pacer = Pacer(2.0, clock=clock, sleep=clock.sleep)
    wakes: list[float] = []
    plant = CountingPlant(boom)
    result = run_loop(plant, Working(plant.n), 20, pacer=pacer, on_cycle=lambda s, c: wakes.append(clock.now))
    assert result.cycles == 20 and len(clock.sleeps) == 20 and result.overruns == 0
    # cycle k starts 1 ms after its deadline k * period / speed: the lateness never accumulates
    np.testing.assert_allclose(np.diff(wakes[1:]), PERIOD / 2.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(wakes[1:], 100.0 + np.arange(1, 20) * PERIOD / 2.0 + 0.001, rtol=0, atol=1e-9)


def test_pacer_counts_overruns_and_gives_up_catching_up(boom: breaker.Boom) -> None:
    clock = FakeClock()
    pacer = Pacer(1.0, max_lag_s=0.05, clock=clock, sleep=clock.sleep)

    def slow(s: SensorSample, c: Command) -> None:
        clock.now += 3 * PERIOD  # each cycle takes three periods of wall time

    plant = CountingPlant(boom)
    result = run_loop(plant, Working(plant.n), 10, pacer=pacer, on_cycle=slow)
    assert result.overruns == pacer.overruns == 10 and not any(s > 0.0 for s in clock.sleeps)
    # behind by 2 periods per cycle: past the 5-period lag every third cycle, then re-anchored
    assert pacer.resyncs == 3


def test_pacer_speed_zero_yields_and_a_changing_speed_re_anchors(boom: breaker.Boom) -> None:
    clock = FakeClock()
    speeds = iter([0.0, 0.0, 0.0, 1.0, 1.0, 4.0, 4.0, 4.0])
    pacer = Pacer(lambda: next(speeds), clock=clock, sleep=clock.sleep)
    plant = CountingPlant(boom)
    run_loop(plant, Working(plant.n), 7, pacer=pacer)  # start() asks once, then once per cycle
    assert clock.sleeps[:2] == [0.0, 0.0]  # as fast as possible: only a yield
    assert clock.sleeps[2:4] == pytest.approx([PERIOD, PERIOD])  # real time from the last fast cycle
    # the new speed re-anchors (that cycle is due at once, no sleep), then a quarter period each
    assert clock.sleeps[4:] == pytest.approx([PERIOD / 4.0, PERIOD / 4.0])
    assert pacer.overruns == 0
    with pytest.raises(InvalidParameter, match="speed"):
        Pacer(-1.0)


def test_real_time_pacing_on_a_short_bounded_run(boom: breaker.Boom) -> None:
    """The real clock and sleep, 5 cycles at 100x: counts and order only (speed is for benchmarks)."""
    pacer = Pacer(100.0)
    plant = CountingPlant(boom)
    order: list[str] = []
    result = run_loop(plant, Working(plant.n), 5, pacer=pacer, on_cycle=lambda s, c: order.append("hook"))
    assert result.cycles == pacer.cycles == 5 and order == ["hook"] * 5
    assert 0 <= result.overruns <= 5 and plant.steps == 5


def test_a_raising_hook_is_a_fault_after_the_cycle_was_written(boom: breaker.Boom) -> None:
    plant = CountingPlant(boom)

    def hook(s: SensorSample, c: Command) -> None:
        if plant.steps == 4:
            raise ValueError("live view bug (injected)")

    result = run_loop(plant, Working(plant.n), 50, on_cycle=hook)
    assert result.stop is StopReason.FAULT and isinstance(result.error, ValueError)
    assert result.cycles == len(result.samples) == len(result.commands) == 5
    assert plant.steps == 4 and _is_neutral(plant.written[-1])
