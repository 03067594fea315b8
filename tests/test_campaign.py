"""Campaigns: the envelope and its validation, the perturbed plant, the engines, the output.

Runs are cut short (``--max-time``) to keep the tests small: the table's equality across
engines does not need finished runs. The external-cluster test starts a real ``dask scheduler``
and ``dask worker`` on 127.0.0.1 and ends them in a ``finally``.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

from breaker.cli import main
from breaker.errors import InvalidParameter, UnknownName
from breaker.model import Boom, load_boom
from breaker.model.site import default_site
from breaker.runs.campaign import SensorModel, draw_run, make_tasks, run_campaign, run_one
from breaker.runs.campaign_report import spearman
from breaker.runs.envelope import Drawer, Envelope, load_spec, parse_spec, run_rng
from breaker.runs.perturb import perturb_urdf
from breaker.signals import SensorSample

ROOT = Path(__file__).resolve().parent.parent
BOOM = load_boom("x88_540r")
SITE = default_site("x88_540r")
SHORT = "25"  # simulated seconds per run in the engine tests


def _spec(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(text, encoding="utf-8")
    return p


# ------------------------------------------------------------------ spec validation
@pytest.mark.parametrize(
    ("text", "error", "names"),
    [
        ("[plant]\nfriction_scal = [0.5, 2.0]\n", UnknownName, "plant.friction_scal"),
        ("[plants]\nfriction_scale = [0.5, 2.0]\n", UnknownName, "plants"),
        ("[plant]\nfriction_scale = [2.0, 0.5]\n", InvalidParameter, "plant.friction_scale"),
        ("[plant]\nlink_mass_scale = [-0.2, 1.2]\n", InvalidParameter, "plant.link_mass_scale"),
        ("[sensors]\ndelay_s = [-0.01, 0.02]\n", InvalidParameter, "sensors.delay_s"),
        ("[rock]\nradius_pitch = [0.0, 0.5]\n", InvalidParameter, "rock.radius_pitch"),
        ("[rock]\ntop_offset_m = 0.3\n", InvalidParameter, "rock.top_offset_m"),
        ("[scenario]\ntargets = \"all\"\n", InvalidParameter, "scenario.targets"),
        ("[scenario]\ncells = [11]\n", UnknownName, "scenario.cells"),
    ],
)
def test_bad_spec_names_the_key(tmp_path, text, error, names):
    with pytest.raises(error, match=names.replace(".", r"\.")):
        load_spec(_spec(tmp_path, text))


def test_bad_spec_is_one_line_exit_1(tmp_path, capsys):
    spec = _spec(tmp_path, "[plant]\nbulk_modulus_scale = [1.5, 0.5]\n")
    status = main(["campaign", "--spec", str(spec), "--runs", "1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert status == 1
    assert len(err.splitlines()) == 1 and "plant.bulk_modulus_scale" in err and "inverted" in err


def test_default_spec_covers_the_issue_ranges():
    env = load_spec(None)
    r = env.ranges

    def covers(key: str, lo: float, hi: float) -> bool:
        return r[key][0] <= lo and r[key][1] >= hi

    assert covers("plant.link_mass_scale", 0.8, 1.2) and covers("plant.hammer_mass_scale", 0.7, 1.3)
    assert covers("plant.overlap_offset", -0.05, 0.05) and covers("plant.flow_gain_scale", 0.85, 1.15)
    assert covers("plant.friction_scale", 0.5, 2.0) and covers("plant.bulk_modulus_scale", 0.5, 1.5)
    assert covers("sensors.pressure_offset_pa", -5e5, 5e5)
    # the rocks scaled by the site (the old absolute draw is campaigns/offcentre.toml)
    assert covers("rock.center_offset_opening", 0.0, 0.3) and r["rock.center_offset_opening"][1] < 0.5
    assert r["rock.radius_opening"][0] > 0.5 and covers("rock.top_height_scale", 0.8, 1.2)


# ------------------------------------------------------------------ draws and the perturbed plant
def test_draws_depend_on_seed_and_index_only():
    env = load_spec(None)
    a = Drawer(env, run_rng(5, 3))
    b = Drawer(env, run_rng(5, 3))
    for d in (a, b):
        perturb_urdf(BOOM.description.xml, d)
    assert a.values == b.values
    c = Drawer(env, run_rng(5, 4))
    perturb_urdf(BOOM.description.xml, c)
    assert c.values != a.values


def _masses(xml: str) -> dict[str, float]:
    root = ET.fromstring(xml)
    return {
        link.attrib["name"]: float(link.find("inertial/mass").attrib["value"])  # type: ignore[union-attr]
        for link in root.findall("link")
        if link.find("inertial") is not None
    }


def test_perturbed_urdf_scales_what_was_drawn():
    env = parse_spec({"plant": {"link_mass_scale": [0.8, 1.2], "hammer_mass_scale": [0.7, 1.3],
                                "bulk_modulus_scale": [0.5, 1.5], "friction_scale": [0.5, 2.0]}})
    d = Drawer(env, run_rng(1, 0))
    xml = perturb_urdf(BOOM.description.xml, d)
    plant = Boom.from_xml(xml)  # still a valid boom
    nominal, drawn = _masses(BOOM.description.xml), _masses(xml)
    for name, m in nominal.items():
        key = "plant.hammer_mass_scale" if name == "hammer" else f"plant.mass_scale.{name}"
        assert drawn[name] == pytest.approx(m * d.values[key], rel=1e-12)
    # Pinocchio sees the drawn total mass
    total = sum(plant.model.inertias[i].mass for i in range(1, plant.model.njoints))
    assert total == pytest.approx(sum(drawn.values()), rel=1e-9)
    from breaker.model.hydraulics import read_hydraulics

    h0, h1 = read_hydraulics(BOOM.description), read_hydraulics(plant.description)
    assert h1.bulk_modulus == pytest.approx(h0.bulk_modulus * d.values["plant.bulk_modulus_scale"])


def test_empty_envelope_leaves_the_boom_unchanged():
    d = Drawer(Envelope(), run_rng(0, 0))
    plant = Boom.from_xml(perturb_urdf(BOOM.description.xml, d))
    q = BOOM.neutral()
    np.testing.assert_allclose(plant.gravity(q), BOOM.gravity(q), rtol=1e-12)
    np.testing.assert_allclose(plant.mass_matrix(q), BOOM.mass_matrix(q), rtol=1e-12)


def test_sensor_model_offsets_and_delay():
    n = 2
    model = SensorModel(np.array([1.0, 2.0]), np.array([-1.0, 0.0]), delay_cycles=2)
    seen = []
    for k in range(5):
        s = SensorSample(float(k), np.full(n, float(k)), np.full(n, 10.0 * k), np.zeros(n))
        seen.append(model(s))
    assert [s.time for s in seen] == [0.0, 1.0, 2.0, 3.0, 4.0]  # the time stamp is current
    assert [float(s.q[0]) for s in seen] == [0.0, 0.0, 0.0, 1.0, 2.0]  # the values two cycles old
    np.testing.assert_allclose(seen[4].p1, [21.0, 22.0])
    np.testing.assert_allclose(seen[4].p2, [-1.0, 0.0])


def test_spearman_matches_scipy():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 5, 40).astype(float)  # ties
    y = (x + rng.normal(0, 2, 40) > 2).astype(float)
    assert spearman(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)
    assert spearman(x, np.ones(40)) is None


# ------------------------------------------------------------------ runs and engines
def test_a_run_that_raises_is_a_row_and_the_campaign_goes_on():
    env = load_spec(None)
    good = make_tasks(BOOM.description.xml, SITE, env, [23], 1, 0, max_time_s=1.0)
    bad = make_tasks(BOOM.description.xml, SITE, env, [99], 1, 0, max_time_s=1.0, indices=[1])
    result = run_campaign(good + bad, workers=0, progress=False)
    assert [r["index"] for r in result.rows] == [0, 1]
    assert result.rows[0]["error"] == ""
    assert "99" in result.rows[1]["error"] and result.rows[1]["completed"] is False


def test_ctrl_c_leaves_the_runs_finished_so_far():
    env = load_spec(None)
    tasks = make_tasks(BOOM.description.xml, SITE, env, [23], 4, 0, max_time_s=0.5)

    def interrupt(rows):  # type: ignore[no-untyped-def]
        if len(rows) == 2:
            raise KeyboardInterrupt

    result = run_campaign(tasks, workers=0, progress=False, on_row=interrupt)
    assert result.interrupted and [r["index"] for r in result.rows] == [0, 1]


def test_run_uses_the_drawn_plant():
    """The simulator holds the perturbed boom: its initial hold pressures carry the drawn masses."""
    env = parse_spec({"plant": {"hammer_mass_scale": [1.3, 1.3]}})
    task = make_tasks(BOOM.description.xml, SITE, env, [23], 1, 0, max_time_s=0.05)[0]
    drawn = draw_run(task, BOOM)
    from breaker.plants.sim import SimConfig, Simulator

    cfg = SimConfig(ideal_sensors=True)
    with Simulator(BOOM, cfg, q0=SITE.rest_q) as a, Simulator(Boom.from_xml(drawn.plant_xml), cfg, q0=SITE.rest_q) as b:
        fa = BOOM.piston_forces(a.truth.p1, a.truth.p2)
        fb = BOOM.piston_forces(b.truth.p1, b.truth.p2)
    # the hold forces balance gravity of each plant: the heavier hammer needs more
    g_a = np.linalg.solve(BOOM.state(SITE.rest_q).J_c.T, BOOM.gravity(SITE.rest_q))
    plant = Boom.from_xml(drawn.plant_xml)
    g_b = np.linalg.solve(plant.state(SITE.rest_q).J_c.T, plant.gravity(SITE.rest_q))
    np.testing.assert_allclose(fa, g_a, rtol=1e-6, atol=1.0)
    np.testing.assert_allclose(fb, g_b, rtol=1e-6, atol=1.0)
    assert not np.allclose(fa, fb, rtol=1e-3)
    row = run_one(task)
    assert row["error"] == "" and row["plant.hammer_mass_scale"] == pytest.approx(1.3)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _campaign(out: Path, *extra: str) -> int:
    return main(["campaign", "--runs", "2", "--seed", "11", "--max-time", SHORT, "--quiet", "--out", str(out), *extra])


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("serial")
    assert _campaign(out, "--workers", "0") == 1  # short runs do not complete
    return out


def test_local_and_external_cluster_give_the_same_table(tmp_path, serial):
    local = tmp_path / "local"
    assert _campaign(local, "--workers", "2") == 1  # short runs do not complete
    summary = json.loads((local / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["errors"] == 0
    for key in ("completed_rate", "false_breaks", "false_contacts", "grid_impacts", "metrics", "worst_runs", "correlations"):
        assert key in summary
    assert set(summary["metrics"]["max_cartesian_error_m"]) >= {"p50", "p95", "max", "within_target"}
    assert summary["metrics"]["max_cartesian_error_m"]["max"] is not None  # the runs got as far as moving
    assert "--only" in summary["worst_runs"][0]["command"]
    assert (local / "metrics.png").stat().st_size > 0 and (local / "failures.png").stat().st_size > 0

    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    dask = [sys.executable, "-m", "dask"]
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        ))
        procs.append(subprocess.Popen(
            [*dask, "worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        ))
        deadline = time.monotonic() + 60.0
        while True:  # wait for the scheduler to listen
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        remote = tmp_path / "remote"
        assert _campaign(remote, "--scheduler", address) == 1
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    assert (remote / "runs.csv").read_bytes() == (local / "runs.csv").read_bytes()
    assert (serial / "runs.csv").read_bytes() == (local / "runs.csv").read_bytes()


def test_only_reproduces_one_row(tmp_path, serial):
    full = serial
    one = tmp_path / "one"
    assert main(["campaign", "--seed", "11", "--max-time", SHORT, "--only", "1", "--out", str(one)]) == 1
    rows_full = (full / "runs.csv").read_text().splitlines()
    rows_one = (one / "runs.csv").read_text().splitlines()
    assert rows_one[0] == rows_full[0] and rows_one[1] == rows_full[2]


def test_run_command_plant_and_rock_offset(tmp_path, monkeypatch):
    import breaker.cli.run as cli_run

    seen = {}

    def fake(boom, site, target, **kw):  # type: ignore[no-untyped-def]
        seen.update(kw)
        raise KeyboardInterrupt  # stop before running

    d = Drawer(parse_spec({"plant": {"hammer_mass_scale": [1.2, 1.2]}}), run_rng(0, 0))
    plant = tmp_path / "plant.urdf"
    plant.write_text(perturb_urdf(BOOM.description.xml, d), encoding="utf-8")
    monkeypatch.setattr(cli_run, "run_target", fake)
    status = main(["run", "--target", "23", "--quiet", "--plant", str(plant), "--rock-offset", "0.1", "-0.05", "0.2"])
    assert status == 130
    x, y = SITE.cell_center(23)
    rock = seen["rock"]
    assert (rock.x, rock.y, rock.top_z) == pytest.approx((x + 0.1, y - 0.05, SITE.rock_top_z_m + 0.2))
    hammer = seen["plant_boom"].model.inertias[seen["plant_boom"].model.njoints - 1].mass
    assert hammer == pytest.approx(1.2 * BOOM.model.inertias[BOOM.model.njoints - 1].mass)


def test_ctrl_c_on_the_local_engine_leaves_a_valid_partial_result(tmp_path):
    """SIGINT to the whole process group (as a terminal's Ctrl-C): a valid table and summary."""
    import csv
    import signal

    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "breaker.cli", "campaign", "--runs", "6", "--workers", "1", "--max-time", SHORT,
           "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120.0
        while not (out / "runs.csv").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)  # the first checkpoint (after one run) or the end
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode in (130, 1), err.decode()
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == len(rows) and 1 <= len(rows) <= 6
    assert [int(r["index"]) for r in rows] == sorted(int(r["index"]) for r in rows)
    print("exit", proc.returncode, "rows", len(rows))
    if proc.returncode == 130:
        assert summary["partial"] is True and "interrupted" in err.decode()
        assert "Traceback" not in err.decode()  # the workers ignore Ctrl-C; the client closes them
