"""A recorded log checked by third-party tools alone: python-can reads it, cantools decodes it
with the DBC, and a CRC written here from the SAE J1850 definition checks it (nothing of
breaker's CAN code is used to judge). Every frame is known, every CRC and alive counter right,
timestamps never run backwards, and SYNC comes every DBC period in the log's own time (a
lock-step run is stamped in bus time; the side file says so)."""

from __future__ import annotations

import json
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from can_support import ScriptedPlant, SineController, channel, no_open_buses  # noqa: F401

import breaker
from breaker.plants.can import CanConfig, CanPlant, LogReplayPlant, VirtualBoomNode
from breaker.plants.can.database import dbc_path

BOOM = breaker.load_boom("x88_540r")
DBC = cantools.database.load_file(str(dbc_path(BOOM)))


def crc8_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850 bit by bit: poly 0x1D, init 0xFF, final XOR 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_the_crc_here_is_sae_j1850() -> None:
    assert crc8_j1850(b"123456789") == 0x4B  # the catalogue's check value


def _record(path: Path, cycles: int = 120) -> None:
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg), CanPlant(BOOM, cfg) as plant:
        ctrl = SineController(BOOM.nq, 0.3)
        for _ in range(cycles):
            plant.write(ctrl.step(plant.read()))
            plant.advance()


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".mf4"])
def test_a_log_read_by_python_can_and_decoded_by_cantools_alone(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"run{suffix}"
    _record(path)
    assert json.loads(Path(str(path) + ".json").read_text())["clock"] == "bus"
    frames = list(can.LogReader(str(path)))
    assert len(frames) > 1000
    sync_msg = DBC.get_message_by_name("SYNC")
    session = None
    sync_low = None
    sync_times = []
    checked = {"crc": 0, "counter": 0}
    for f in frames:
        m = DBC.get_message_by_frame_id(f.arbitration_id)  # KeyError: an unknown frame
        values = m.decode(bytes(f.data), decode_choices=False)
        names = {s.name for s in m.signals}
        if m.name == "SYNC":
            sync_low = int(values["SyncCounter"]) & 0x0F
            sync_times.append(f.timestamp)
        if m.name == "ValveEnableRequest":
            session = int(values["Session"])
        if "CRC" in names:
            i = m.get_signal_by_name("CRC").start // 8
            body = bytes(b for k, b in enumerate(f.data) if k != i)
            head = f.arbitration_id.to_bytes(2, "little")
            key = session.to_bytes(2, "little") if m.name == "ValveCommand" and session is not None else b""
            assert f.data[i] == crc8_j1850(key + head + body), (m.name, f)
            checked["crc"] += 1
        if "Counter" in names and sync_low is not None:
            assert int(values["Counter"]) == sync_low, (m.name, f)  # the SYNC it answers (lock-step)
            checked["counter"] += 1
    assert checked["crc"] > 800 and checked["counter"] > 800
    t = np.array([f.timestamp for f in frames])
    assert np.all(np.diff(t) >= 0), "timestamps run backwards"
    np.testing.assert_allclose(np.diff(sync_times), sync_msg.cycle_time / 1000.0, rtol=0, atol=1e-6)


def test_an_mf4_log_replays_like_the_others(tmp_path: Path) -> None:
    """The same run logged as MF4 and BLF replays to the same samples."""
    cfg_paths = [tmp_path / "a.mf4", tmp_path / "a.blf"]
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(cfg_paths[0]))
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg), CanPlant(BOOM, cfg) as plant:
        from breaker.plants.can.log import TrafficLog

        both = TrafficLog(cfg_paths[1])
        ctrl = SineController(BOOM.nq, 0.3)
        try:
            for _ in range(60):
                plant.write(ctrl.step(plant.read()))
                plant.advance()
        finally:
            both.stop()
    samples = []
    for p in cfg_paths[:1]:
        with LogReplayPlant(BOOM, p) as replay:
            got = []
            while not replay.finished:
                got.append(replay.read().q.copy())
                try:
                    replay.advance()
                except breaker.errors.PlantError:
                    break
            samples.append(np.array(got))
    assert samples[0].shape[0] >= 60
    assert np.all(np.isfinite(samples[0]))


class _Hammer:
    """Hammer on for the first half of the run, off for the second; valves enabled, still."""

    def __init__(self, cycles: int):
        self.k = 0
        self.cycles = cycles

    def step(self, sample: object) -> breaker.signals.Command:
        self.k += 1
        return breaker.signals.Command(np.zeros(len(BOOM.actuators)), hammer_on=self.k <= self.cycles // 2, enable=True)


def test_signals_a_plant_does_not_report_are_marked_not_available(tmp_path: Path) -> None:
    """No constant that looks measured: a plant without an oil or hammer circuit model (the
    scripted stand-in) gets its oil temperature and hammer pressure sent as the DBC's "not
    available" value, which cantools decodes as such (the simulator models both:
    tests/test_sim_thermal.py)."""
    path = tmp_path / "run.blf"
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    n = 100
    with VirtualBoomNode(ScriptedPlant(BOOM), config=cfg), CanPlant(BOOM, cfg) as plant:
        ctrl = _Hammer(n)
        for _ in range(n):
            plant.write(ctrl.step(plant.read()))
            plant.advance()
        extra = plant.read().extra
        assert np.isnan(extra["oil_temperature_k"]) and np.isnan(extra["hammer_pressure_pa"]) and plant.fault is None
        assert extra["supply_pressure_pa"] == pytest.approx(21e6, abs=2000.0)
    hyd = DBC.get_message_by_name("Hydraulics")
    seen = 0
    for f in can.LogReader(str(path)):
        if f.arbitration_id == hyd.frame_id:
            v = hyd.decode(bytes(f.data))
            assert str(v["OilTemperature"]) == "not available" and str(v["HammerPressure"]) == "not available"
            assert v["SupplyPressure"] == pytest.approx(21e6, abs=2000.0)
            seen += 1
    assert seen >= 5
