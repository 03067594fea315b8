"""Depth sensor, rock piles and perception, checked against the simulator's truth and closed forms."""

from __future__ import annotations

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from breaker.errors import PerceptionError, SiteError
from breaker.model.site import Site, default_site
from breaker.perception import PerceptionConfig, PointCloud, Tracker, perceive, read_ply, write_ply
from breaker.plants.sim.convex_rock import ConvexRock
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import PileRock, random_pile

SEEDS = range(6)


@cache
def _site() -> Site:
    return default_site("x88_540r")


@cache
def _scan(seed: int) -> tuple[tuple[PileRock, ...], PointCloud, np.ndarray]:
    pile = random_pile(_site(), seed)
    cloud, labels = DepthSensor(_site(), seed).scan_labelled([p.rock for p in pile])
    return pile, cloud, labels


def _box(x: float, y: float, half: float, top: float) -> ConvexRock:
    c = np.array([[x + sx * half, y + sy * half, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, top)])
    return ConvexRock.from_points(c)


# ------------------------------------------------------------------ files
@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip(tmp_path, binary) -> None:
    pts = np.random.default_rng(1).normal(size=(50, 3))
    cloud = PointCloud(pts, 80, 1.25, np.array([1.0, 2.0, 3.0]))
    back = read_ply(write_ply(cloud, tmp_path / "a.ply", binary=binary))
    np.testing.assert_allclose(back.points, pts.astype(np.float32), rtol=1e-6, atol=1e-6)
    assert (back.rays, back.time_s) == (80, 1.25)
    np.testing.assert_array_equal(back.sensor_position_m, [1.0, 2.0, 3.0])
    head = (tmp_path / "a.ply").read_bytes()[:200]
    assert head.startswith(b"ply\nformat ") and b"element vertex 50\n" in head


def test_ply_bad_file_is_a_perception_error(tmp_path) -> None:
    (tmp_path / "b.ply").write_bytes(b"not a ply")
    with pytest.raises(PerceptionError):
        read_ply(tmp_path / "b.ply")
    with pytest.raises(PerceptionError):
        read_ply(tmp_path / "missing.ply")


# ------------------------------------------------------------------ sensor
def test_sensor_sees_bars_and_rocks_where_geometry_says() -> None:
    site = dataclasses.replace(_site(), sensor_range_noise_m=0.0, sensor_dropout_probability=0.0)
    rock = _box(2.0, 0.0, 0.15, 0.4)
    sensor = DepthSensor(site)
    hits = sensor.cast([rock])
    pts = hits.origins + hits.ranges[:, None] * hits.directions
    on_bar = hits.labels == 0
    assert on_bar.sum() > 1000 and (hits.labels == 1).sum() > 50
    np.testing.assert_allclose(pts[on_bar, 2], site.grid_top_z_m, atol=1e-9)
    p, w = site.cell_pitch_m, site.grid_bar_width_m
    u = pts[on_bar, 0] - (site.grid_center_m[0] - 0.5 * site.rows * p)
    v = pts[on_bar, 1] - (site.grid_center_m[1] - 0.5 * site.columns * p)
    off = np.minimum(np.abs(u - p * np.round(u / p)), np.abs(v - p * np.round(v / p)))
    assert np.all(off <= 0.5 * w + 1e-9)  # every grid return lies on a bar
    top = pts[hits.labels == 1]
    assert np.all(np.abs(rock.signed_distance(top)) < 1e-9)  # rock returns on its surface
    # a ray down the middle of a cell far from the rock sees nothing (the opening)
    miss = ~np.isfinite(hits.ranges)
    assert miss.sum() > 1000


def test_sensor_noise_and_dropout_statistics() -> None:
    site = dataclasses.replace(_site(), sensor_range_noise_m=0.01, sensor_dropout_probability=0.3)
    sensor = DepthSensor(site, seed=3)
    clean = sensor.cast([])
    cloud, _ = sensor.scan_labelled([])
    hit = int(np.isfinite(clean.ranges).sum())
    assert abs(len(cloud.points) / hit - 0.7) < 4 * math.sqrt(0.21 / hit)
    z = cloud.points[:, 2] - site.grid_top_z_m  # range noise seen along the ray's vertical
    assert 0.004 < float(np.std(z)) < 0.01


# ------------------------------------------------------------------ piles
def test_pile_is_seeded_and_rocks_do_not_interpenetrate() -> None:
    a, b = random_pile(_site(), 4), random_pile(_site(), 4)
    assert [p.rock.vertices.tolist() for p in a] == [p.rock.vertices.tolist() for p in b]
    for seed in SEEDS:
        pile = random_pile(_site(), seed)
        for i, pi in enumerate(pile):
            assert pi.rock.base_z >= _site().grid_top_z_m - 1e-9
            for j in range(i):
                assert pile[j].rock.signed_distance(pi.rock.vertices).min() > -1e-6
    flags = [p.passes for s in SEEDS for p in random_pile(_site(), s)]
    assert any(flags) and not all(flags)


# ------------------------------------------------------------------ perception against truth
def _match(det_top: np.ndarray, rocks: list[ConvexRock]) -> tuple[int, float]:
    d = [abs(float(r.signed_distance(det_top))) for r in rocks]
    return int(np.argmin(d)), float(min(d))


def test_detection_precision_recall_and_breaking_points_against_truth() -> None:
    tp = fp = missed = exposed = 0
    for seed in SEEDS:
        pile, cloud, labels = _scan(seed)
        rocks = [p.rock for p in pile]
        scene = perceive(cloud, _site())
        assert scene.plane.tilt_rad < math.radians(1.0)
        assert abs(scene.plane.offset - _site().grid_top_z_m) < 0.005
        matched: set[int] = set()
        for det in scene.rocks:
            k, d = _match(det.top_m, rocks)
            if d > 0.03 or k in matched:
                fp += 1
                continue
            tp += 1
            matched.add(k)
            bp = det.breaking_point
            if bp is not None:
                assert -3.0 * bp.point_sigma_m <= rocks[k].top_z - bp.point_m[2] < 0.05  # near the true top
                assert abs(float(rocks[k].signed_distance(bp.point_m))) < 0.03  # on its surface
                assert bp.face_tilt_rad <= 0.35 and bp.approach[2] < -0.9
                assert 0.0 < bp.point_sigma_m < 0.02 and 0.0 < bp.approach_sigma_rad < 0.5
        carrying = {p.resting_on for p in pile}
        seen = {k - 1 for k in np.unique(labels) if k > 0 and np.sum(labels == k) >= 15}
        exposed += len(seen - carrying)
        missed += len(seen - carrying - matched)
    assert tp / (tp + fp) >= 0.9
    assert 1.0 - missed / exposed >= 0.9  # rocks carrying another are seen as one with it


def _flat_faces(rock: ConvexRock, band: float, tilt: float, min_area: float) -> int:
    """Truth: the rock's faces flatter than ``tilt`` (rad) reaching within ``band`` (m) of its
    top with at least ``min_area`` (m^2)."""
    out = 0
    for f, n in zip(rock.faces, rock.normals, strict=True):
        v = rock.vertices[list(f)]
        if math.acos(max(-1.0, min(1.0, float(n[2])))) > tilt or v[:, 2].max() < rock.top_z - band:
            continue
        area = sum(0.5 * float(np.linalg.norm(np.cross(v[k] - v[0], v[k + 1] - v[0]))) for k in range(1, len(v) - 1))
        out += area >= min_area
    return out


@cache
def _fragments(seed: int) -> tuple[list[ConvexRock], PointCloud]:
    """A pile whose too-big rocks were broken (2-4 pieces, as the autopilot's world breaks them),
    the pieces that pass fallen through, the rest settled; and its scan."""
    from breaker.plants.sim.pile import extents, passes_opening, settle, split_rock

    site = _site()
    rng = np.random.default_rng(100 + seed)
    pieces: list[ConvexRock] = []
    for p in random_pile(site, seed):
        if not p.passes:
            pieces += [f for f in split_rock(p.rock, rng, int(rng.integers(2, 5)))
                       if not passes_opening(extents(f.vertices), site.opening_m)]
    rocks = settle(pieces, site.grid_top_z_m)
    return rocks, DepthSensor(site, seed).scan(rocks, 0.1)


@pytest.mark.parametrize("fragments", [False, True], ids=["piles", "fragments"])
def test_breaking_points_land_on_flat_faces_of_the_true_rocks(fragments: bool) -> None:
    """Against truth, on whole piles and on fragments (small faces): the face under each breaking
    point (the true rock's face nearest it) is flatter than the limit for >= 90 % of the points
    (precision), and >= 70 % of the too-big rocks that truly have a flat face near their top
    (at least the smallest fit's disc) get a breaking point (recall); the point lies on the true
    surface (median error under 5 mm) and every candidate is flat enough by its own estimate."""
    cfg = PerceptionConfig()
    site = _site()
    flat_ok = chosen = flat_rocks = flat_found = 0
    errors: list[float] = []
    for seed in range(16):
        rocks, cloud = _fragments(seed) if fragments else ([p.rock for p in _scan(seed)[0]], _scan(seed)[1])
        if not rocks:
            continue
        for det in perceive(cloud, site, cfg).too_big:
            k, d = _match(det.top_m, rocks)
            if d > 0.03:
                continue
            rock = rocks[k]
            has_flat = _flat_faces(rock, cfg.top_band_m, cfg.max_face_tilt_rad, math.pi * cfg.min_face_radius_m**2) > 0
            flat_rocks += has_flat
            bp = det.breaking_point
            if bp is None:
                continue
            assert det.candidates[0] is bp
            for c in det.candidates:
                assert c.face_tilt_rad + 2.0 * c.approach_sigma_rad <= cfg.max_face_tilt_rad
            flat_found += has_flat
            chosen += 1
            _, face = rock.plane_distance(bp.point_m)
            flat_ok += rock.slope(face) <= cfg.max_face_tilt_rad
            errors.append(abs(float(rock.signed_distance(bp.point_m))))
    assert chosen >= 15 and flat_rocks >= 15
    assert flat_ok / chosen >= 0.9, (flat_ok, chosen)
    assert flat_found / flat_rocks >= 0.7, (flat_found, flat_rocks)
    assert float(np.median(errors)) < 0.005


def _labelled_detections(rocks: list[ConvexRock], seed: int):
    """Each detection of a scan of ``rocks`` with the true rock most of its points are on (by
    the sensor's labels) and whether it is that rock alone (all its points on it, and no other
    detection on it)."""
    cloud, labels = DepthSensor(_site(), seed).scan_labelled(rocks)
    label_of = {p.tobytes(): int(k) for p, k in zip(cloud.points, labels, strict=True)}
    found = []
    for det in perceive(cloud, _site()).rocks:
        own = np.array([label_of[p.tobytes()] for p in det.surface_m])
        found.append((det, own, int(np.bincount(own[own > 0]).argmax()) if np.any(own > 0) else 0))
    for det, own, k in found:
        if k:
            alone = bool(np.all(own == k)) and sum(j == k for _, _, j in found) == 1
            yield det, rocks[k - 1], alone


def test_pass_is_said_only_of_rocks_that_pass_the_grid() -> None:
    """Against the truth (whole piles and piles of fragments): no rock said to pass is too big;
    a rock seen whole with nothing in front lies inside its size's upper bound; and some rocks that pass
    are said to (perception is not merely unsure of everything)."""
    from breaker.plants.sim.pile import extents, passes_opening, settle, split_rock

    op = _site().opening_m
    wrong = said = passing = bounded = whole = 0
    for seed in range(16):
        rocks = [p.rock for p in random_pile(_site(), seed)]
        if seed % 2:
            rng = np.random.default_rng(seed)
            rocks = settle([f for r in rocks for f in split_rock(r, rng, 3)], _site().grid_top_z_m)
        for det, rock, alone in _labelled_detections(rocks, seed):
            truth = extents(rock.vertices)
            ok = passes_opening(truth, op)
            passing += ok
            said += det.passes
            wrong += det.passes and not ok
            assert det.passes or not det.size_sure or sorted(det.extents_m)[1] >= op
            # the bound is claimed for a rock in the open: seen whole, nothing in front of it
            in_open = alone and sorted(det.extents_m)[1] < op and "front" not in det.size_note and "few" not in det.size_note
            if in_open and det.extents_max_m is not None:
                whole += 1
                bounded += sorted(det.extents_max_m)[1] >= sorted(truth)[1] - det.extents_sigma_m
    assert wrong == 0
    assert passing >= 30 and said >= 0.1 * passing, (said, passing)
    assert whole >= 8 and bounded == whole, (bounded, whole)


def test_empty_grid_gives_no_rocks() -> None:
    cloud = DepthSensor(_site(), seed=2).scan([])
    scene = perceive(cloud, _site())
    assert scene.rocks == () and scene.too_big == ()


@pytest.mark.parametrize("dropout", [0.97, 0.995])
def test_dropout_heavy_scan_is_refused(dropout) -> None:
    site = dataclasses.replace(_site(), sensor_dropout_probability=dropout)
    pile = random_pile(site, 1)
    cloud = DepthSensor(site, seed=1).scan([p.rock for p in pile])
    with pytest.raises(PerceptionError):
        perceive(cloud, site)


def test_empty_scan_is_refused() -> None:
    with pytest.raises(PerceptionError):
        perceive(PointCloud(np.zeros((0, 3)), 1000), _site())


# ------------------------------------------------------------------ tracking
def test_tracking_keeps_ids_and_restarts_a_moved_rock() -> None:
    site = _site()
    rocks = [_box(1.5, -0.5, 0.3, 0.4), _box(2.8, 0.6, 0.3, 0.4)]
    tracker = Tracker(gate_m=0.15, max_misses=1)
    first = tracker.update(perceive(DepthSensor(site, 1).scan(rocks, 0.0), site))
    second = tracker.update(perceive(DepthSensor(site, 2).scan(rocks, 0.2), site))
    assert len(first) == 2 and {t.id for t in second} == {t.id for t in first}
    assert all(t.hits == 2 and t.misses == 0 for t in second)
    slid = [rocks[0], _box(2.8, 0.0, 0.3, 0.4)]  # the second rock slid 0.6 m
    third = tracker.update(perceive(DepthSensor(site, 3).scan(slid, 0.4), site))
    ids_seen = {t.id for t in third if t.misses == 0}
    assert len(ids_seen) == 2 and len(ids_seen & {t.id for t in first}) == 1
    fourth = tracker.update(perceive(DepthSensor(site, 4).scan(slid, 0.6), site))
    assert len(fourth) == 2  # the lost track is dropped after one miss


# ------------------------------------------------------------------ site
def test_sensor_table_must_be_complete_and_in_range() -> None:
    with pytest.raises(SiteError, match="sensor"):
        dataclasses.replace(_site(), sensor_rate_hz=None)
    with pytest.raises(SiteError, match="dropout"):
        dataclasses.replace(_site(), sensor_dropout_probability=1.0)
    with pytest.raises(SiteError, match="bar_width"):
        dataclasses.replace(_site(), grid_bar_width_m=_site().cell_pitch_m)


# ------------------------------------------------------------------ command line
def test_cli_perceive_writes_cloud_and_detections(tmp_path, capsys) -> None:
    import json

    from breaker.cli import main

    assert main(["perceive", "--pile", "2", "--out", str(tmp_path)]) == 0
    cloud = read_ply(tmp_path / "scan_000.ply")
    data = json.loads((tmp_path / "detections.json").read_text())
    assert cloud.rays == 200 * 160 and data["scans"][0]["points"] == len(cloud.points)
    assert len(data["scans"][0]["rocks"]) >= 1
    assert main(["perceive", "--site", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("breaker perceive: error:")


def test_a_flat_rock_whose_far_flank_is_hidden_is_not_said_to_pass() -> None:
    """A frustum too big to pass (base 0.6 x 0.5 m, flanks steeper than the sensor's rays): its
    seen part is under the opening (the far flank is hidden), yet it must not be said to pass."""
    site = _site()
    x, y = site.grid_center_m[0], site.grid_center_m[1] - 0.4
    base = [[x + sx * 0.3, y + sy * 0.25, site.grid_top_z_m] for sx in (-1, 1) for sy in (-1, 1)]
    top = [[x + sx * 0.25, y + sy * 0.05, site.grid_top_z_m + 0.25] for sx in (-1, 1) for sy in (-1, 1)]
    rock = ConvexRock.from_points(np.array(base + top))
    from breaker.plants.sim.pile import extents, passes_opening

    assert not passes_opening(extents(rock.vertices), site.opening_m)
    for seed in range(3):
        (det,) = perceive(DepthSensor(site, seed).scan([rock]), site).rocks
        assert sorted(det.extents_m)[1] < site.opening_m  # what is seen would pass
        assert not det.passes and not det.size_sure
        assert det.extents_max_m is not None and sorted(det.extents_max_m)[1] >= site.opening_m
