"""``breaker view``: the preview from the command line, posable, exported as standalone HTML."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from breaker import load_boom, urdf_path
from breaker.cli import main
from breaker.model import boom_names, default_site
from breaker.viz import Scene

ROOT = "/meshcat/breaker"


@pytest.mark.parametrize("name", boom_names())
def test_view_poses_the_boom_from_the_command_line(name: str, tmp_path: Path) -> None:
    boom = load_boom(name)
    q = 0.3 * boom.q_lower + 0.7 * boom.q_upper
    out = tmp_path / "scene.html"
    argv = ["view", "--boom", name, "--html", str(out), "--q", *[repr(float(v)) for v in q]]
    assert main(argv) == 0
    scene = Scene.from_static_html(out.read_text(encoding="utf-8"))
    # every visual sits where an independent FK (yourdfpy) puts it at the posture given
    robot = yourdfpy.URDF.load(str(urdf_path(name)), load_meshes=False, build_collision_scene_graph=False)
    robot.update_cfg(dict(zip(robot.actuated_joint_names, q, strict=True)))
    assert len(scene.under(f"{ROOT}/grid/cells/")) == len(default_site(name).cell_numbers())
    assert len(scene.under(f"{ROOT}/workspace/")) >= 2
    checked = 0
    for link, lk in robot.link_map.items():
        for k, visual in enumerate(lk.visuals):
            want = robot.get_transform(frame_to=link, frame_from=robot.base_link) @ visual.origin
            got = scene.world(f"{ROOT}/boom/{link}_{k}")
            np.testing.assert_allclose(got[:3, 3], want[:3, 3], atol=1e-9)
            checked += 1
    assert checked >= 4


def test_view_bad_posture_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", "--q", "0", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--q needs 4 values" in err
    lo = load_boom("x88_540r").q_lower
    assert main(["view", "--q", *[repr(float(v) - 1.0) for v in lo]]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "outside" in err
