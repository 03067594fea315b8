"""The meshcat preview: the scene the meshcat server holds, checked against independent FK.

The reference for every placement is yourdfpy's forward kinematics of the same URDF file (an
engine independent of Pinocchio), and the thesis' law of cosines (Eq. 2.3) for cylinder
lengths, with the triangle sides measured from the URDF's eye coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
import yourdfpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from breaker import load_boom, urdf_path
from breaker.errors import InvalidParameter, UnknownName, VizError
from breaker.model import Boom, boom_names, default_site
from breaker.viz import COLORS, Preview
from tests.conftest import MAX_JOINTS, within_limits

BOOMS = boom_names()
ROOT = "/meshcat/breaker"
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


@pytest.fixture(scope="module", params=BOOMS)
def setup(request: pytest.FixtureRequest) -> Iterator[tuple[Boom, Preview, yourdfpy.URDF]]:
    boom = load_boom(request.param)
    robot = yourdfpy.URDF.load(
        str(urdf_path(request.param)), build_scene_graph=True, load_meshes=False,
        build_collision_scene_graph=False, load_collision_meshes=False,
    )
    with Preview(boom) as preview:
        yield boom, preview, robot
    proc = preview.vis.window.server_proc
    assert proc.poll() is not None, "the meshcat server outlived the preview"


def _q_in_limits(boom: Boom, u: list[float]) -> np.ndarray:
    return within_limits(boom, np.array(u))


def _yourdfpy_link(robot: yourdfpy.URDF, q: np.ndarray, link: str) -> np.ndarray:
    """The link's world transform from yourdfpy's parse of the URDF, chained here joint by joint
    (Rodrigues' formula), without yourdfpy's scene graph: its transform cache once handed back a
    neighbouring configuration's pose (3.5e-9 m off) while hypothesis shrank an example."""
    angle = dict(zip(robot.actuated_joint_names, q, strict=True))
    by_child = {j.child: j for j in robot.joint_map.values()}
    chain = []
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].parent
    t = np.eye(4)
    for joint in reversed(chain):
        motion = np.eye(4)
        x = float(angle.get(joint.name, 0.0))
        if joint.type in ("revolute", "continuous"):
            k = np.asarray(joint.axis, dtype=float) / np.linalg.norm(joint.axis)
            kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            motion[:3, :3] = np.eye(3) + np.sin(x) * kx + (1.0 - np.cos(x)) * kx @ kx
        elif joint.type == "prismatic":
            motion[:3, 3] = x * np.asarray(joint.axis, dtype=float)
        t = t @ np.asarray(joint.origin, dtype=float) @ motion
    return t


unit = st.lists(st.floats(0.0, 1.0), min_size=MAX_JOINTS, max_size=MAX_JOINTS)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(u=unit)
def test_link_visuals_follow_independent_fk(setup: tuple[Boom, Preview, yourdfpy.URDF], u: list[float]) -> None:
    boom, preview, robot = setup
    q = _q_in_limits(boom, u)
    preview.set_q(q)
    scene = preview.scene()
    visuals = scene.under(f"{ROOT}/boom/")
    expected_names = {f"{link}_{k}" for link, lk in robot.link_map.items() for k in range(len(lk.visuals))}
    assert {p.rsplit("/", 1)[1] for p in visuals} == expected_names
    for link, lk in robot.link_map.items():
        for k, visual in enumerate(lk.visuals):
            path = f"{ROOT}/boom/{link}_{k}"
            want = _yourdfpy_link(robot, q, link) @ visual.origin
            geometry = scene[path].geometry
            assert geometry is not None
            if visual.geometry.cylinder is not None:
                want = want @ _Y_TO_Z
                assert geometry["type"] == "CylinderGeometry"
                assert geometry["height"] == pytest.approx(visual.geometry.cylinder.length)
                assert geometry["radiusTop"] == pytest.approx(visual.geometry.cylinder.radius)
            elif visual.geometry.box is not None:
                assert geometry["type"] == "BoxGeometry"
                size = [geometry["width"], geometry["height"], geometry["depth"]]
                np.testing.assert_allclose(size, visual.geometry.box.size)
            np.testing.assert_allclose(scene.world(path), want, atol=1e-9)


def _eye_world(robot: yourdfpy.URDF, q: np.ndarray, link: str, xyz: tuple[float, float, float]) -> np.ndarray:
    return (_yourdfpy_link(robot, q, link) @ np.array([*xyz, 1.0]))[:3]


def _triangle_at_zero(
    robot: yourdfpy.URDF, boom: Boom, joint_name: str, base_spec: object
) -> tuple[float, float, float, float]:
    """Sides a, b (perpendicular to the joint axis), axial offset and angle at q = 0."""
    spec = base_spec
    q0 = np.zeros(boom.nq)
    joint = robot.joint_map[joint_name]
    child = _yourdfpy_link(robot, q0, joint.child)
    pivot, n = child[:3, 3], child[:3, :3] @ np.asarray(joint.axis, dtype=float)
    vb = _eye_world(robot, q0, spec.base_eye.link, spec.base_eye.xyz) - pivot  # type: ignore[attr-defined]
    vr = _eye_world(robot, q0, spec.rod_eye.link, spec.rod_eye.xyz) - pivot  # type: ignore[attr-defined]
    vb_p, vr_p = vb - (vb @ n) * n, vr - (vr @ n) * n
    theta0 = math.atan2(float(n @ np.cross(vb_p, vr_p)), float(vb_p @ vr_p))
    return float(np.linalg.norm(vb_p)), float(np.linalg.norm(vr_p)), float((vr - vb) @ n), theta0


def _segment(scene_matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    half = 0.5 * scene_matrix[:3, 1]
    center = scene_matrix[:3, 3]
    return center - half, center + half


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(u=unit)
def test_cylinders_span_their_eyes_and_stretch(setup: tuple[Boom, Preview, yourdfpy.URDF], u: list[float]) -> None:
    boom, preview, robot = setup
    q = _q_in_limits(boom, u)
    preview.set_q(q)
    scene = preview.scene()
    assert boom.cylinders
    for spec in boom.description.actuators:
        if spec.kind != "cylinder":
            continue
        assert spec.base_eye is not None
        base = _eye_world(robot, q, spec.base_eye.link, spec.base_eye.xyz)
        b0, b1 = _segment(scene.world(f"{ROOT}/cylinders/{spec.name}/barrel"))
        r0, r1 = _segment(scene.world(f"{ROOT}/cylinders/{spec.name}/rod"))
        np.testing.assert_allclose(b0, base, atol=1e-9)
        if spec.linkage is not None:  # the rod eye closes the four-bar: rocker and coupler lengths
            lk = spec.linkage
            joint = next(j for j in boom.description.joints if j.name == spec.joint)
            pivot = _eye_world(robot, q, joint.parent, lk.rocker_pivot)
            pin_ = _eye_world(robot, q, joint.child, lk.coupler_pin)
            assert np.linalg.norm(r1 - pivot) == pytest.approx(lk.rocker_length, abs=1e-9)
            assert np.linalg.norm(r1 - pin_) == pytest.approx(lk.coupler_length, abs=1e-9)
            assert spec.length_min_m - 1e-6 <= np.linalg.norm(r1 - b0) <= spec.length_max_m + 1e-6
            continue
        assert spec.rod_eye is not None
        rod = _eye_world(robot, q, spec.rod_eye.link, spec.rod_eye.xyz)
        np.testing.assert_allclose(r1, rod, atol=1e-9)
        axis = (rod - base) / np.linalg.norm(rod - base)
        # barrel and rod lie on the eye line, the rod's inner end inside the barrel
        for p in (b1, r0):
            assert np.linalg.norm(np.cross(p - base, axis)) < 1e-9
        assert (r0 - base) @ axis < (b1 - base) @ axis
        # eye-to-eye length: the thesis' law of cosines (Eq. 2.3), c^2 = a^2 + b^2 - 2ab cos(theta),
        # theta = theta_0 + q_joint, with a, b and theta_0 measured once at q = 0 from the URDF
        j = boom.joint_names.index(spec.joint)
        a, b, dz, theta0 = _triangle_at_zero(robot, boom, spec.joint, base_spec=spec)
        # compared as c^2: near a stretched-out triangle (theta near 0) the square root amplifies
        # the rounding of the cancellation a^2 + b^2 - 2ab cos, whose scale is a^2 + b^2
        c2 = a * a + b * b - 2 * a * b * math.cos(theta0 + q[j]) + dz * dz
        assert float(np.sum((r1 - b0) ** 2)) == pytest.approx(c2, abs=1e-12 * (a * a + b * b + dz * dz))
        c = float(np.linalg.norm(r1 - b0))
        assert spec.length_min_m - 1e-6 <= c <= spec.length_max_m + 1e-6


def test_cylinder_drawing_changes_length_with_the_joint(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    boom, preview, _ = setup
    cyl = boom.cylinders[0]
    lengths = []
    for frac in (0.05, 0.95):
        q = boom.neutral()
        q[cyl.index] = boom.q_lower[cyl.index] + frac * (boom.q_upper[cyl.index] - boom.q_lower[cyl.index])
        preview.set_q(q)
        scene = preview.scene()
        b0, _ = _segment(scene.world(f"{ROOT}/cylinders/{cyl.name}/barrel"))
        _, r1 = _segment(scene.world(f"{ROOT}/cylinders/{cyl.name}/rod"))
        lengths.append(float(np.linalg.norm(r1 - b0)))
    assert abs(lengths[1] - lengths[0]) > 0.5 * (cyl.upper - cyl.lower)


def test_site_grid_cells_labels_and_colours(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    boom, preview, _ = setup
    site = default_site(boom.name)
    preview.show_site(site, unreachable=[16, "61"])
    scene = preview.scene()
    cells = scene.under(f"{ROOT}/grid/cells/")
    labels = scene.under(f"{ROOT}/grid/labels/")
    ids = {str(n) for n in site.cell_numbers()}
    assert len(ids) == 36
    assert {p.rsplit("/", 1)[1] for p in cells} == ids
    assert {p.rsplit("/", 1)[1] for p in labels} == ids
    for cid in ids:
        x, y = site.cell_center(cid)
        m = scene.world(f"{ROOT}/grid/cells/{cid}")
        node = scene[f"{ROOT}/grid/cells/{cid}"]
        assert node.geometry is not None
        top = m[2, 3] + 0.5 * node.geometry["depth"]
        np.testing.assert_allclose([m[0, 3], m[1, 3], top], [x, y, site.grid_top_z_m], atol=1e-12)
        label = scene[f"{ROOT}/grid/labels/{cid}"]
        assert label.object is not None
        texture = label.object["textures"][0]
        assert texture["type"] == "_text" and texture["text"] == cid
        colour = node.material["color"] if node.material else None
        want = COLORS["cell_unreachable"] if cid in ("16", "61") else COLORS["cell"]
        assert colour == want
    # the numbering: cell 11 is nearest the boom along the row direction, 61 the farthest
    r11 = np.hypot(*site.cell_center(11))
    r61 = np.hypot(*site.cell_center(61))
    assert r61 > r11
    preview.mark_cell("35", "selected")
    assert preview.scene()[f"{ROOT}/grid/cells/35"].material["color"] == COLORS["cell_selected"]  # type: ignore[index]
    with pytest.raises(VizError, match="cells are"):
        preview.mark_cell("77", "selected")
    with pytest.raises(UnknownName):
        site.cell_center(77)


def test_paths_rocks_force_and_workspace(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    _, preview, _ = setup
    rng = np.random.default_rng(7)
    planned = rng.uniform(-3, 3, size=(25, 3))
    nominal = rng.uniform(-3, 3, size=(10, 3))
    modified = nominal + 0.05
    preview.show_path("planned", planned)
    preview.show_references(nominal, modified)
    preview.show_rocks([(np.array([3.0, 0.5, 0.2]), 0.3), (np.array([3.5, -0.5, 0.15]), 0.2)])
    origin = np.array([3.0, 0.2, 0.4])
    force = np.array([1000.0, -2000.0, 30000.0])
    preview.show_force(origin, force, scale=2e-5)
    outline = np.array([[2.0, -2.0, 0.0], [5.0, -2.0, 0.0], [5.0, 2.0, 0.0], [2.0, 2.0, 0.0]])
    preview.show_workspace([outline])
    scene = preview.scene()
    np.testing.assert_allclose(scene[f"{ROOT}/paths/planned"].points(), planned, atol=1e-5)
    np.testing.assert_allclose(scene[f"{ROOT}/paths/nominal"].points(), nominal, atol=1e-5)
    np.testing.assert_allclose(scene[f"{ROOT}/paths/modified"].points(), modified, atol=1e-5)
    assert scene[f"{ROOT}/paths/modified"].kind == "Line"
    rocks = scene.under(f"{ROOT}/rocks/")
    assert len(rocks) == 2
    assert scene[f"{ROOT}/rocks/1"].geometry["radius"] == pytest.approx(0.2)  # type: ignore[index]
    np.testing.assert_allclose(scene.world(f"{ROOT}/rocks/0")[:3, 3], [3.0, 0.5, 0.2])
    # the arrow: tail to tip along the force, tip on the point of application, length |F| scale
    tail, shaft_end = _segment(scene.world(f"{ROOT}/force/shaft"))
    neck, tip = _segment(scene.world(f"{ROOT}/force/head"))
    np.testing.assert_allclose(shaft_end, neck, atol=1e-9)
    np.testing.assert_allclose(tip, origin, atol=1e-9)
    np.testing.assert_allclose(tip - tail, force * 2e-5, atol=1e-9)
    assert scene.visible(f"{ROOT}/force/shaft")
    preview.show_force(origin, np.zeros(3))
    assert not preview.scene().visible(f"{ROOT}/force/shaft")
    ws = scene[f"{ROOT}/workspace/0"].points()
    np.testing.assert_allclose(ws, np.vstack([outline, outline[:1]]), atol=1e-6)


def test_bad_input_names_what_is_wrong(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    boom, preview, _ = setup
    with pytest.raises(InvalidParameter, match="finite joint angles"):
        preview.set_q(np.zeros(boom.nq + 1))
    with pytest.raises(InvalidParameter, match="finite joint angles"):
        preview.set_q(np.full(boom.nq, np.nan))
    with pytest.raises(VizError, match="pitch must be positive"):
        preview.show_grid({"11": [0.0, 0.0, 0.0]}, 0.0)
    with pytest.raises(VizError, match="cell 11"):
        preview.show_grid({"11": [0.0, 0.0]}, 0.5)
    with pytest.raises(VizError, match="N >= 2"):
        preview.show_path("planned", np.zeros((1, 3)))
    with pytest.raises(VizError, match="outline 0"):
        preview.show_workspace([np.zeros((2, 3))])


def test_close_is_safe_twice_and_stops_the_server() -> None:
    preview = Preview(load_boom("mc_compact"))
    proc = preview.vis.window.server_proc
    assert proc.poll() is None
    assert preview.url.startswith("http://127.0.0.1:")
    preview.close()
    preview.close()
    assert proc.poll() is not None
    with pytest.raises(VizError, match="closed"):
        preview.set_q(preview.boom.neutral())


def test_vertical_workspace_outline_from_a_known_region(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    from breaker.kinematics.workspace import VerticalWorkspace

    _, preview, _ = setup
    r = np.linspace(0.0, 6.0, 61)
    z = np.linspace(-1.0, 2.0, 31)
    rr, zz = np.meshgrid(r, z)
    # an annulus section 2 m <= r <= 5 m for -0.5 m <= z <= 1.5 m
    mask = (rr >= 2.0 - 1e-9) & (rr <= 5.0 + 1e-9) & (zz >= -0.5 - 1e-9) & (zz <= 1.5 + 1e-9)
    ws = VerticalWorkspace("synthetic", 0.0, r, z, mask)
    preview.show_vertical_workspace(ws, [-0.3, 0.4], [0.5])
    scene = preview.scene()
    sections = [scene[f"{ROOT}/workspace/{k}"].points() for k in (0, 1)]
    for a, pts in zip((-0.3, 0.4), sections, strict=True):
        radial = np.hypot(pts[:, 0], pts[:, 1])
        np.testing.assert_allclose(np.arctan2(pts[:, 1], pts[:, 0]), a, atol=1e-6)
        assert radial.min() == pytest.approx(2.0, abs=1e-5) and radial.max() == pytest.approx(5.0, abs=1e-5)
        assert pts[:, 2].min() == pytest.approx(-0.5, abs=1e-5) and pts[:, 2].max() == pytest.approx(1.5, abs=1e-5)
    arc = scene[f"{ROOT}/workspace/2"].points()
    np.testing.assert_allclose(arc[:, 2], 0.5, atol=1e-6)
    radial = np.hypot(arc[:, 0], arc[:, 1])
    assert set(np.round(radial, 4)) == {2.0, 5.0}
    angles = np.arctan2(arc[:, 1], arc[:, 0])
    assert angles.min() == pytest.approx(-0.3, abs=1e-5) and angles.max() == pytest.approx(0.4, abs=1e-5)
    with pytest.raises(VizError, match="no reachable point"):
        preview.show_vertical_workspace(VerticalWorkspace("empty", 0.0, r, z, np.zeros_like(mask)), [0.0])


def test_preview_is_safe_from_several_threads(setup: tuple[Boom, Preview, yourdfpy.URDF]) -> None:
    import threading

    boom, preview, _ = setup
    errors: list[BaseException] = []
    stop = threading.Event()

    def pose() -> None:
        k = 0
        try:
            while not stop.is_set():
                k += 1
                preview.set_q(_q_in_limits(boom, [0.5 + 0.4 * math.sin(0.1 * k + i) for i in range(boom.nq)]))
        except BaseException as err:  # pragma: no cover - reported below
            errors.append(err)

    thread = threading.Thread(target=pose)
    thread.start()
    try:
        for _ in range(20):
            assert len(preview.scene().under(f"{ROOT}/boom/")) > 0
    finally:
        stop.set()
        thread.join()
    assert not errors, errors
