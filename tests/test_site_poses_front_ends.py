"""Sites whose rest and standby are tool positions work in the front ends that start a
simulator from the site (the web operator's machine, ``sim-node``, ``serve``, ``view``)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.model.site import default_site, load_site, sites_dir
from breaker.web.operator import simulated_machine


def _tool_pose_site(name: str, tmp_path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """The shipped site with rest and standby rewritten as the tool tips of its joint poses."""
    boom = breaker.load_boom(name)
    shipped = default_site(name)
    rest = boom.tool_position(np.array(shipped.rest_q))
    standby = boom.tool_position(np.array(shipped.standby_q))
    text = (sites_dir() / f"{name}.toml").read_text()

    def xyz(p: np.ndarray) -> str:
        return f"[{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]"

    pitch = boom.tool_pitch(np.array(shipped.rest_q))
    text = re.sub(r"^rest_rad = .*$", f"rest_tool_m = {xyz(rest)}\nrest_pitch_rad = {pitch!r}", text, flags=re.M)
    text = re.sub(r"^standby_rad = .*$", f"standby_tool_m = {xyz(standby)}", text, flags=re.M)
    path = tmp_path / "site.toml"
    path.write_text(text)
    return path, rest, standby


@pytest.mark.parametrize("name", ["ql_twin", "x88_540r"])
def test_the_operator_machine_starts_at_a_rest_given_as_a_tool_position(name: str, tmp_path: Path) -> None:
    path, rest, _ = _tool_pose_site(name, tmp_path)
    site = load_site(path)
    assert site.rest_q == ()
    boom = breaker.load_boom(name)
    sim, _operator = simulated_machine(boom, site, cells=(35,))
    with sim:
        assert boom.tool_position(sim.truth.q) == pytest.approx(rest, abs=1e-6)
