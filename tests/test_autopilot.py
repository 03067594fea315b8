"""The autopilot (issue 18): scan -> choose -> break -> re-scan, judged against the simulator's truth."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from breaker.cli import main
from breaker.control.sequence import BreakingSequence
from breaker.errors import InvalidParameter
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.perception import PointCloud
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock, SimConfig, SimTruth, Simulator
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile, settle, shifted, split_rock
from breaker.runs.autopilot import (
    AutopilotConfig,
    AutopilotResult,
    PileWorld,
    run_autopilot,
    session_report,
)


@pytest.fixture(scope="module")
def x88():
    return load_boom("x88_540r"), default_site("x88_540r")


def _box(x: float, y: float, lx: float, ly: float, h: float, z0: float = 0.0, **props: object) -> ConvexRock:
    c = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (0.0, 1.0)])
    return ConvexRock.from_points(c * [lx, ly, h] + [x, y, z0], **props)


class _Dropping:
    """A sensor whose first ``bad`` scans return nothing (a dropout), then the real sensor."""

    def __init__(self, sensor: DepthSensor, bad: int):
        self.sensor, self.bad, self.calls = sensor, bad, 0

    @property
    def period_s(self) -> float:
        return self.sensor.period_s

    def scan(self, rocks, time_s=0.0, occluders=()):
        self.calls += 1
        if self.calls <= self.bad:
            return PointCloud(np.zeros((0, 3)), 32000, time_s, self.sensor.position)
        return self.sensor.scan(rocks, time_s, occluders)


# ---------------------------------------------------------------- the world: fragments and settling
def test_split_rock_keeps_the_volume_and_each_piece_is_smaller() -> None:
    rng = np.random.default_rng(4)
    rock = _box(2.0, 0.0, 0.8, 0.6, 0.5)
    pieces = split_rock(rock, rng, 3, spread_m=(0.0, 0.0))  # no gap: the pieces tile the rock
    assert len(pieces) >= 2
    whole = ConvexHull(rock.vertices).volume
    assert sum(ConvexHull(p.vertices).volume for p in pieces) == pytest.approx(whole, rel=1e-6)
    assert all(ConvexHull(p.vertices).volume < whole for p in pieces)


def test_settle_rests_every_rock_on_the_grid_or_another_without_overlap() -> None:
    rng = np.random.default_rng(7)
    rocks = [*split_rock(_box(2.0, 0.0, 0.9, 0.7, 0.6, z0=0.3), rng, 4), _box(2.0, 0.0, 0.3, 0.3, 0.2, z0=0.5)]
    out = settle(rocks, 0.0)
    assert len(out) == len(rocks)
    for i, a in enumerate(out):
        assert a.base_z >= -1e-9
        others = [b for j, b in enumerate(out) if j != i]
        # resting: on the grid, or 2 mm lower it would overlap another rock
        if a.base_z > 1e-6:
            low = ConvexRock.from_points(a.vertices - [0.0, 0.0, 0.002])
            assert any(
                float(b.signed_distance(low.vertices).min()) < 0.0 or float(low.signed_distance(b.vertices).min()) < 0.0
                for b in others
            )
        for b in others:  # no vertex of one rock inside another
            assert float(b.signed_distance(a.vertices).min()) > -1e-6


def test_pile_world_splits_a_broken_rock_and_drops_what_passes(x88) -> None:
    _, site = x88
    big = _box(2.25, 0.0, 1.0, 0.9, 0.6)
    world = PileWorld([big], site, 0, AutopilotConfig(fragments=(4, 4)))

    class _State:
        broken, slips = True, 0

    truth = replace_truth([_State()])
    broken, fell = world.after(truth, np.array([2.25, 0.0, 0.6]))
    assert broken == 1
    assert len(world.rocks) + fell >= 2
    assert all(r.base_z >= -1e-9 for r in world.rocks)


def replace_truth(states: list[object]) -> SimTruth:
    """A truth with only its rock states filled in (what :meth:`PileWorld.after` reads)."""
    z = np.zeros(1)
    return SimTruth(0.0, z, z, z, z, z, z, z, z, np.zeros(3), np.zeros(3), None, tuple(states), 0, 0.0, None, False, np.zeros(3))  # type: ignore[arg-type]


def test_config_validates() -> None:
    with pytest.raises(InvalidParameter):
        AutopilotConfig(max_attempts=0)
    with pytest.raises(InvalidParameter):
        AutopilotConfig(fragments=(3, 2))


# ---------------------------------------------------------------- nothing moves without a usable scan
def test_a_dead_sensor_never_starts_a_motion(x88) -> None:
    boom, site = x88
    dead = replace(site, sensor_dropout_probability=0.999)
    rocks = [p.rock for p in random_pile(dead, 2)]
    res = run_autopilot(boom, dead, rocks, DepthSensor(dead, seed=2), config=AutopilotConfig(scan_retries=3))
    assert res.motions == 0 and res.unusable_scans == res.scans == 3
    assert "sensor" in res.stop_reason
    assert not any("motion" in e for _, e in res.events)
    np.testing.assert_array_equal(res.final_q, np.asarray(site.standby_q))  # the boom never moved
    assert res.left_too_big == res.initial_too_big


def test_an_empty_grid_never_starts_a_motion(x88) -> None:
    boom, site = x88
    res = run_autopilot(boom, site, [], DepthSensor(site, seed=0))
    assert res.motions == 0 and res.stop_reason == "grid clear"
    np.testing.assert_array_equal(res.final_q, np.asarray(site.standby_q))


def test_dropouts_first_then_one_break_on_the_rock_seen(x88) -> None:
    """Two dead scans (no motion), then a scan, one attempt on the rock the scan shows; the chosen
    point lies on the true rock's top and the report says what happened."""
    boom, site = x88
    rock = _box(2.25, 0.25, 0.7, 0.6, 0.35, break_time=1.0)
    sensor = _Dropping(DepthSensor(site, seed=1), bad=2)
    res = run_autopilot(boom, site, [rock], sensor, config=AutopilotConfig(max_motions=1, fragments=(1, 1)))
    kinds = [e.split(":")[0].split(" ")[0] for _, e in res.events]
    assert kinds[:4] == ["scan", "scan", "scan", "motion"] and res.unusable_scans == 2
    assert "unusable" in res.events[0][1] and "unusable" in res.events[1][1]
    assert res.motions == 1
    rec = next(r for r in res.rocks.values() if r.attempts)
    p = np.asarray(rec.chosen_point_m)
    assert abs(float(rock.signed_distance(p[None])[0])) < 0.02  # on the true surface
    assert p[2] > rock.top_z - 0.03  # on its top
    assert rec.broken and rec.outcome == "broken"
    report = session_report(res)
    assert json.loads(json.dumps(report))["rocks"][0]["attempts"] == 1


def test_a_rock_that_slid_is_re_detected_not_hammered_blind(x88) -> None:
    """The rock slides 0.3 m after an unbroken attempt: the next attempt aims where it lies now."""
    boom, site = x88
    site = replace(site, hammer_time_limit_s=1.0)
    rock = _box(2.25, -0.3, 0.7, 0.6, 0.35, min_feed_force=1e9)  # never breaks

    class Sliding(PileWorld):
        def after(self, truth, hammered_at):
            self.rocks = [shifted(r, 0.0, 0.3) for r in self.rocks]
            return 0, 0

    world = Sliding([rock], site, 0, AutopilotConfig())
    res = run_autopilot(boom, site, world, DepthSensor(site, seed=3), config=AutopilotConfig(max_motions=2, max_attempts=5))
    points = [np.array(json.loads(e.split(" at ")[1])) for _, e in res.events if e.startswith("motion")]
    assert len(points) == 2
    moved = shifted(rock, 0.0, 0.3)
    assert moved.covers(points[1][0], points[1][1]) and not rock.covers(points[1][0], points[1][1])
    assert abs(float(moved.signed_distance(points[1][None])[0])) < 0.02


# ---------------------------------------------------------------- the command line
def test_cli_writes_the_report(tmp_path, capsys) -> None:
    site_file = tmp_path / "dead.toml"
    text = Path(str(default_site("x88_540r").path)).read_text()
    site_file.write_text(text.replace("dropout_probability = 0.02", "dropout_probability = 0.999"))
    out = tmp_path / "r.json"
    assert main(["autopilot", "--site", str(site_file), "--pile", "1", "--report", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["summary"]["motions"] == 0 and report["summary"]["unusable_scans"] == 3
    assert "sensor" in capsys.readouterr().out


# ---------------------------------------------------------------- the campaign
def test_campaign_rows_and_figures(x88) -> None:
    """Two piles under a dead sensor on the campaign engine (serial): rows without motions; the
    figures summed by hand."""
    boom, site = x88
    from breaker.runs.autopilot_campaign import AutopilotTask, aggregate, run_autopilot_task
    from breaker.runs.campaign import run_campaign
    from breaker.runs.envelope import load_spec

    dead = replace(site, sensor_dropout_probability=0.999)
    tasks = [AutopilotTask(i, 5, boom.description.xml, dead, load_spec(None), AutopilotConfig(min_distance_m=0.1)) for i in range(2)]
    res = run_campaign(tasks, workers=0, runner=run_autopilot_task, progress=False)
    assert [r["index"] for r in res.rows] == [0, 1] and all(r["error"] == "" for r in res.rows)
    assert all(r["motions"] == 0 and not r["collision"] for r in res.rows)
    assert [r["pile"] for r in res.rows] == [500015, 500016]
    fig = aggregate(res.rows)
    assert fig["runs"] == 2 and fig["attempts"] == 0 and fig["collisions"] == 0
    assert fig["cleared"] == sum(r["initial_too_big"] == 0 for r in res.rows)
    rows = [
        {"cleared": True, "time_s": 1800.0, "broken": 3, "motions": 4, "blank_firing_s": 0.5, "collision": False,
         "closer_than_distance": False, "min_distance_m": 0.2, "unusable_scans": 1, "stop_reason": "grid clear", "error": ""},
        {"cleared": False, "time_s": 1800.0, "broken": 1, "motions": 3, "blank_firing_s": 0.25, "collision": True,
         "closer_than_distance": True, "min_distance_m": -0.01, "unusable_scans": 0, "stop_reason": "safe hold: x", "error": ""},
        {"index": 2, "error": "boom"},
    ]
    fig = aggregate(rows)
    assert fig["clearance_rate"] == 0.5 and fig["rocks_per_hour"] == 4.0 and fig["errors"] == 1
    assert fig["collisions"] == 1 and fig["least_distance_m"] == -0.01 and fig["blank_firing_s"] == 0.75
    assert fig["stops"] == {"grid clear": 1, "safe hold": 1}


def _result(stop: str, d: float | None) -> AutopilotResult:
    return AutopilotResult({}, [], stop, 10.0, 1, 1, 0, 0.0, 0, 0, 0, 0, d, np.zeros(4))


def test_a_safe_hold_is_not_a_collision_only_a_true_contact_is() -> None:
    """The counter: a collision is a true least distance below zero; a safe hold (a tracking error,
    nothing touched) and coming closer than the distance are counted apart."""
    from breaker.runs.autopilot_campaign import contact_flags

    hold = contact_flags(_result("safe hold: tracking error 0.501 m above 0.5 m", 0.23), 0.1)
    assert hold == {"collision": False, "safe_hold": True, "closer_than_distance": False}
    touch = contact_flags(_result("nothing left that can be broken", -0.004), 0.1)
    assert touch == {"collision": True, "safe_hold": False, "closer_than_distance": True}
    near = contact_flags(_result("grid clear", 0.05), 0.1)
    assert near == {"collision": False, "safe_hold": False, "closer_than_distance": True}
    unmeasured = contact_flags(_result("grid clear", None), None)
    assert not any(unmeasured.values())


# ---------------------------------------------------------------- the plant it is given
class _Remote(Plant):
    """A plant that is not a simulator (as the CAN driver): it only forwards reads, writes and
    advances to one it hides."""

    def __init__(self, inner: Simulator):
        super().__init__(inner.boom, inner.control_period)
        self.inner = inner

    def _read(self):
        return self.inner.read()

    def _write(self, command):
        self.inner.write(command)

    def _advance(self):
        self.inner.advance()


@pytest.mark.parametrize("remote", [False, True])
def test_the_autopilot_drives_the_plant_it_is_given(x88, remote: bool) -> None:
    """The attempts run on the given plant, which stays open and goes on from where the last one
    ended: its clock advanced by the attempts' time, the boom where the result says. A simulator
    is given the world's rocks (it had none); a plant without truth (CAN) gives no truth figures."""
    boom, site = x88
    rock = _box(2.25, 0.25, 0.7, 0.6, 0.35, break_time=1.0)
    q0 = np.asarray(BreakingSequence(boom, site).standby_q, float)
    # the remote plant's rocks are its own (a real machine's are real); the simulator has none yet
    sim = Simulator(Boom(boom.description), SimConfig(grid_top_z=site.grid_top_z_m), rocks=[rock] if remote else [],
                    seed=4, q0=q0)
    plant = _Remote(sim) if remote else sim
    cfg = AutopilotConfig(max_motions=1, fragments=(1, 1))
    world = PileWorld([rock], site, 0, cfg)
    seen: list[object] = []
    res = run_autopilot(boom, site, world, DepthSensor(site, seed=1), config=cfg, plant=plant,
                        on_attempt=lambda p, seq: seen.append(p))
    assert seen == [plant] and res.motions == 1 and not plant.closed
    if not remote:  # the simulator holds the world as it is after the attempt
        assert [r.rock for r in sim.truth.rocks] == world.rocks
    attempt_s = res.time_s - res.scans * DepthSensor(site).period_s
    assert sim.time == pytest.approx(attempt_s, abs=1e-6)
    hit = sim.truth.first_contact_time is not None
    assert hit  # the tool met the rock the world put in the simulator
    if remote:
        np.testing.assert_allclose(res.final_q, sim.read().q)
        assert res.broken == 0 and res.blank_firing_s == 0.0  # no truth on such a plant
    else:
        np.testing.assert_array_equal(res.final_q, sim.truth.q)
        assert res.broken == 1 and next(iter(res.rocks.values())).broken
    sim.close()


# ---------------------------------------------------------------- the boom as an occluder
def test_the_boom_occludes_the_sensor_and_a_hidden_rock_is_not_cleared(x88) -> None:
    """A link held between the sensor and a rock: the sensor sees the link instead of the rock
    (checked ray by ray against the link's own hull), its points are no rock to perception, and a
    scan that shows nothing too big while the boom hides part of the grid does not clear it."""
    from breaker.runs.autopilot_occlusion import BoomOcclusion

    boom, site = x88
    occ = BoomOcclusion(boom, site)
    sensor = DepthSensor(site, seed=0)
    grid = np.array([*site.grid_center_m, site.grid_top_z_m])
    # a slab-shaped "link" half-way along the line of sight to the grid centre
    mid = 0.5 * (sensor.position + grid)
    slab = _box(float(mid[0]), float(mid[1]), 0.8, 0.8, 0.1, z0=float(mid[2]))
    rock = _box(float(grid[0]), float(grid[1]), 0.6, 0.6, 0.4, z0=site.grid_top_z_m)
    hits = sensor.cast([rock], occluders=[slab])
    free = sensor.cast([rock])
    behind = slab.ray_cast(np.broadcast_to(sensor.position, hits.directions.shape), hits.directions) < np.inf
    assert behind.sum() > 50 and np.all(hits.labels[behind] == -2)  # every ray through the link stops on it
    assert np.array_equal(hits.labels[~behind], free.labels[~behind])  # the others see as before
    assert (free.labels[behind] == 1).sum() > 0 and (hits.labels == 1).sum() < (free.labels == 1).sum()
    cloud = sensor.scan([rock], 0.2, occluders=[slab])
    seen = occ.without_boom(cloud, [slab])
    assert len(seen.points) < len(cloud.points) and np.all(slab.signed_distance(seen.points) > 0.0)
    # the boom at standby hides too little of the grid to hold a rock too big to pass; the slab more
    assert not occ.may_hide_a_rock(occ.hulls(np.asarray(site.standby_q, float)))[0]
    hides, area = occ.may_hide_a_rock([slab])
    assert hides and area >= site.opening_m**2


def test_a_grid_the_boom_hides_is_not_reported_clear(x88, monkeypatch) -> None:
    """The boom hiding part of the grid: an empty scan ends "not cleared", never "grid clear"."""
    from breaker.runs import autopilot_occlusion

    boom, site = x88
    grid = np.array([*site.grid_center_m, site.grid_top_z_m])
    sensor = DepthSensor(site, seed=0)
    mid = 0.5 * (sensor.position + grid)
    slab = _box(float(mid[0]), float(mid[1]), 0.8, 0.8, 0.1, z0=float(mid[2]))
    monkeypatch.setattr(autopilot_occlusion.BoomOcclusion, "hulls", lambda self, q: [slab])
    res = run_autopilot(boom, site, [], sensor)
    assert res.motions == 0 and res.stop_reason.startswith("not cleared: the boom hides")
