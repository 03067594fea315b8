"""``<breaker:impedance axis=... mass damping stiffness/>``: the target admittance in the URDF,
written by ``breaker tune --write``, read by the sequence's assembly and by ``breaker check``.

References: the thesis' design law (3.2.2) for the written numbers, ``m_d = (k_d + k_s) / w^2``,
``b_d + b_e = 2 zeta sqrt(m_d (k_d + k_s))`` with ``k_s`` the rock in series with the oil
columns at the grid centre (computed here from the boom's own tool compliance), and a round trip
(what is written is what the sequence would have designed).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.cli import main
from breaker.control.impedance import TargetImpedance
from breaker.control.sequence.assembly import assemble
from breaker.control.sequence.config import SequenceConfig
from breaker.control.stability import tool_compliance
from breaker.errors import ModelError
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model.impedance_params import read_impedance
from breaker.model.site import default_site
from breaker.runs.audit import audit
from tests.conftest import urdf_file

NAME = "mc_compact"


def _with(text: str, *elements: str) -> str:
    end = text.rindex("</robot>")
    return text[:end] + "".join(f"  {e}\n" for e in elements) + text[end:]


def _copy(tmp: Path) -> Path:
    src = urdf_file(NAME)
    for f in src.parent.iterdir():
        if f.suffix in (".dbc", ".eds"):
            shutil.copy(f, tmp)
    path = tmp / f"{NAME}.urdf"
    shutil.copy(src, path)
    return path


def test_tune_writes_the_impedance_the_sequence_designs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _copy(tmp_path)
    site = default_site(NAME)
    boom = breaker.Boom.from_urdf(str(path))
    cfg = SequenceConfig(check_stability=False)
    before = assemble(boom, site, cfg)
    assert main(["tune", str(path), "--site", str(Path(breaker.__file__).parent.parent / "sites" / f"{NAME}.toml"), "--write"]) == 0
    assert "breaker:impedance" in capsys.readouterr().out
    written = breaker.Boom.from_urdf(str(path))
    z = read_impedance(written.description)["z"]
    assert (z.mass, z.damping, z.stiffness) == (before.impedance_z.mass, before.impedance_z.damping, before.impedance_z.stiffness)
    # the thesis' law against the boom's own oil columns in series with the rock
    q = before.ik.solve(np.array([*site.grid_center_m, site.rock_top_z_m]), VERTICAL_PITCH, float(site.standby_q[0]), True)
    k_s = 1.0 / (1.0 / cfg.environment_stiffness + float(tool_compliance(boom, q)[2, 2]))
    k = cfg.impedance_stiffness + k_s
    assert z.stiffness == cfg.impedance_stiffness
    assert math.sqrt(k / z.mass) == pytest.approx(cfg.impedance_frequency, rel=1e-12)
    assert (z.damping + cfg.environment_damping) / (2.0 * math.sqrt(z.mass * k)) == pytest.approx(cfg.impedance_damping_ratio, rel=1e-12)
    # read back by the sequence: the same impedance, and check passes the file
    after = assemble(written, site, cfg)
    assert after.impedance_z == before.impedance_z
    assert audit(written).boom.name == NAME
    # written twice: one element, not two
    assert main(["tune", str(path), "--write"]) == 0
    assert path.read_text().count("<breaker:impedance") == 1


def test_the_sequence_reads_every_axis_the_urdf_gives() -> None:
    text = _with(
        urdf_file(NAME).read_text(),
        '<breaker:impedance axis="z" mass="2000" damping="3.0e5" stiffness="1.5e6"/>',
        '<breaker:impedance axis="x" mass="500" damping="4.0e4" stiffness="8.0e5"/>',
    )
    boom = breaker.Boom.from_xml(text)
    parts = assemble(boom, default_site(NAME), SequenceConfig(check_stability=False))
    assert parts.impedance_z == TargetImpedance(2000.0, 3.0e5, 1.5e6)
    assert parts.impedance.axes[0] == TargetImpedance(500.0, 4.0e4, 8.0e5)
    assert parts.impedance.axes[1] is None


@pytest.mark.parametrize(
    ("element", "match"),
    [
        ('<breaker:impedance mass="1" damping="1" stiffness="1"/>', r"breaker:impedance: needs axis"),
        ('<breaker:impedance axis="w" mass="1" damping="1" stiffness="1"/>', r"needs axis.*'w'"),
        ('<breaker:impedance axis="z" mass="-1" damping="1" stiffness="1"/>', r"axis 'z'.*mass must be a positive"),
        ('<breaker:impedance axis="z" mass="nan" damping="1" stiffness="1"/>', r"axis 'z'.*mass must be a positive"),
        ('<breaker:impedance axis="z" mass="1" damping="abc" stiffness="1"/>', r"axis 'z'.*damping must be a number"),
        ('<breaker:impedance axis="z" mass="1" damping="1"/>', r"axis 'z'.*'stiffness' is missing"),
        ('<breaker:impedance axis="z" mass="1" damping="1" stifness="1"/>', r"axis 'z'.*unknown attribute"),
    ],
)
def test_a_bad_impedance_element_is_refused_in_one_line(element: str, match: str, tmp_path: Path) -> None:
    path = _copy(tmp_path)
    path.write_text(_with(path.read_text(), element))
    with pytest.raises(ModelError, match=match) as err:
        audit(breaker.Boom.from_urdf(str(path)))
    assert "\n" not in str(err.value)


def test_an_axis_given_twice_is_refused() -> None:
    e = '<breaker:impedance axis="y" mass="1" damping="1" stiffness="1"/>'
    with pytest.raises(ModelError, match=r"axis 'y'.*more than once"):
        read_impedance(breaker.Boom.from_xml(_with(urdf_file(NAME).read_text(), e, e)).description)
