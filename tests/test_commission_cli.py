"""``breaker commission`` on the command line: a perturbed plant commissioned end to end (files,
values against the plant's truth), a bad start pose refused in one line, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import breaker
from breaker.cli import main
from breaker.model import Boom
from breaker.runs.envelope import Drawer, load_spec, run_rng
from breaker.runs.perturb import perturb_urdf

WIDE = Path(__file__).resolve().parents[1] / "campaigns" / "wide.toml"
URDF = str(Path(breaker.urdf_path("x88_540r")))


@pytest.fixture(scope="module")
def plant_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("plant") / "plant.urdf"
    d = Drawer(load_spec(str(WIDE)), run_rng(11, 0))
    path.write_text(perturb_urdf(breaker.load_boom("x88_540r").description.xml, d), encoding="utf-8")
    return path


def test_commission_writes_a_calibrated_urdf_and_a_report_true_to_the_plant(
    plant_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["commission", "--plant", str(plant_file), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "overlap" in text and "wrote urdf" in text
    data = json.loads((out / "commission.json").read_text())
    assert (out / "commission.txt").read_text().startswith("commissioning of x88_540r")
    truth = Boom.from_urdf(str(plant_file)).hydraulics
    for v in data["valves"]:
        valve = truth.actuator(v["actuator"]).valve
        ext = v["direction"] == "extend"
        assert v["overlap"] == pytest.approx(valve.overlap_extend if ext else valve.overlap_retract, abs=0.01)
        true_flow = valve.nominal_flow * (valve.flow_gain_extend if ext else valve.flow_gain_retract)
        assert v["flow_m3_s"] == pytest.approx(true_flow, rel=0.06)
        assert v["overlap_std"] >= 0.0 and v["flow_std_m3_s"] >= 0.0
    calibrated = Boom.from_urdf(str(out / "x88_540r_commissioned.urdf"))
    assert main(["check", str(out / "x88_540r_commissioned.urdf")]) == 0
    assert calibrated.nq == 4


def test_a_bad_start_pose_is_refused_in_one_line(plant_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rest = ["1.570796", "1.70", "-2.30", "-1.70"]  # the transport pose: the lift joint near its limit
    status = main(["commission", "--plant", str(plant_file), "--start-q", *rest, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status == 1
    assert len(err.splitlines()) == 1
    assert "start pose" in err and "joint 'lift' at 1.7" in err and "[0.5852, 1.627]" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "status", "needle"),
    [
        (["commission", "--out", "x"], 1, "--plant"),
        (["commission", "--plant", URDF, "--start-q", "0", "1", "--out", "x"], 1, "joint angles"),
        (["commission", "--plant", URDF, "--start-q", "nan", "1", "1", "1", "--out", "x"], 2, "finite"),
        (["commission", "--plant", "missing.urdf", "--out", "x"], 1, "missing.urdf"),
        (["commission", "--can", "--start-q", "0", "0", "0", "0", "--out", "x"], 1, "--start-q"),
        (["commission", "--plant", URDF], 2, "--out"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(
    argv: list[str], status: int, needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        got = main(argv)
    except SystemExit as exc:  # argparse errors exit 2
        got = int(exc.code or 0)
    err = capsys.readouterr().err.strip()
    assert got == status
    assert needle in err and "Traceback" not in err
    assert len(err.splitlines()) <= 2  # argparse: usage line + the error line
