"""Replaying a recorded run's CAN log into the preview (``breaker view --replay LOG``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yourdfpy
from can_support import ScriptedPlant, SineController, channel, no_open_buses  # noqa: F401

from breaker import load_boom, urdf_path
from breaker.cli import main
from breaker.errors import InvalidParameter
from breaker.model import boom_names
from breaker.plants import run_loop
from breaker.plants.can import CanConfig, CanPlant, LogReplayPlant, VirtualBoomNode
from breaker.viz import Preview, Scene
from breaker.viz.replay import replay

ROOT = "/meshcat/breaker"
CYCLES = 150


def _record(name: str, path: Path) -> list[np.ndarray]:
    boom = load_boom(name)
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        live = run_loop(plant, SineController(len(boom.actuators)), CYCLES)
    return [np.asarray(s.q) for s in live.samples]


@pytest.mark.parametrize("name", boom_names())
def test_replay_draws_the_recorded_motion(name: str, tmp_path: Path) -> None:
    log = tmp_path / "run.blf"
    q_live = _record(name, log)
    out = tmp_path / "replay.html"
    assert main(["view", "--boom", name, "--no-grid", "--replay", str(log), "--speed", "0", "--html", str(out)]) == 0
    scene = Scene.from_static_html(out.read_text(encoding="utf-8"))
    trace = scene[f"{ROOT}/paths/tool"].points()
    assert len(trace) >= CYCLES - 2
    # the trace is the tool tip of the recorded joint angles, by an independent FK (yourdfpy)
    robot = yourdfpy.URDF.load(str(urdf_path(name)), load_meshes=False, build_collision_scene_graph=False)
    tool_link = load_boom(name).description.tool_link
    for k in (0, len(trace) // 2, len(trace) - 1):
        robot.update_cfg(dict(zip(robot.actuated_joint_names, q_live[k], strict=True)))
        want = robot.get_transform(frame_to=tool_link, frame_from=robot.base_link)[:3, 3]
        np.testing.assert_allclose(trace[k], want, atol=1e-5)  # float32 in the scene
    # the boom is left at the last replayed posture
    robot.update_cfg(dict(zip(robot.actuated_joint_names, q_live[len(trace) - 1], strict=True)))
    link, lk = next((ln, lk) for ln, lk in robot.link_map.items() if lk.visuals and "hammer" in ln)
    want = robot.get_transform(frame_to=link, frame_from=robot.base_link) @ lk.visuals[0].origin
    np.testing.assert_allclose(scene.world(f"{ROOT}/boom/{link}_0")[:3, 3], want[:3, 3], atol=1e-9)
    # the motion really moved the boom: the trace is not one point
    assert np.ptp(trace, axis=0).max() > 0.05


def test_replay_summary_and_bad_plant(tmp_path: Path) -> None:
    log = tmp_path / "run.asc"
    _record("mc_compact", log)
    boom = load_boom("mc_compact")
    with Preview(boom) as preview, LogReplayPlant(boom, log) as plant:
        summary = replay(preview, plant, speed=0.0)
        assert summary.cycles >= CYCLES - 2
        assert summary.duration_s == pytest.approx((summary.cycles - 1) * plant.control_period, abs=1e-6)
        assert summary.hammer_on_s == 0.0 and summary.faults == []
        with pytest.raises(InvalidParameter, match="replays a log"):
            replay(preview, ScriptedPlant(boom))
