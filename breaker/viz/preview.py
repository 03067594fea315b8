"""A meshcat preview of a boom, its cylinders, the grid and a run of the sequence.

The boom is drawn from its URDF's visual geometries (Pinocchio's visual model; primitives and
mesh files), each cylinder as a barrel on its base eye and a rod on its rod eye that slide into
each other as the stroke changes. Scene paths (under ``/meshcat/breaker``):

============================  ==========================================================
``boom/<geometry>``           URDF visuals (``<link>_<k>`` as Pinocchio names them)
``cylinders/<name>/barrel``   barrel from the base eye towards the rod eye
``cylinders/<name>/rod``      rod from the rod eye towards the base eye
``grid/cells/<id>``           one slab per grid cell; ``grid/labels/<id>`` its number
``rocks/<k>``                 rocks
``paths/<name>``              polylines: ``planned``, ``nominal``, ``modified``, ``tool``
``force/shaft``, ``head``     the estimated contact force as an arrow
``workspace/<k>``             the vertical-hammer workspace outline (:mod:`~breaker.viz.preview_workspace`)
``perception/cloud``          the latest scan's points (:mod:`~breaker.viz.perception_view`)
``perception/rocks/<track>``  its detections: a box of each rock's extents, its breaking point
============================  ==========================================================
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, ModelError, VizError
from breaker.model import Boom, Site
from breaker.viz.geometry import (
    COLORS,
    DEFAULT_GRAY,
    ROOT,
    Y_TO_Z,
    PlaneGeometry,
    polyline,
    rgba_to_int,
    segment_transform,
    translation,
)
from breaker.viz.meshcat_server import start_loopback_server
from breaker.viz.preview_workspace import WorkspaceDrawing
from breaker.viz.scene import Scene


class Preview(WorkspaceDrawing):
    """A meshcat scene of one boom, posable and updatable once per cycle.

    A context manager; :meth:`close` stops the meshcat server it started (and is safe twice).
    Safe to use from several threads (one lock guards the meshcat socket).

    Args:
        boom: The boom to draw.
        zmq_url: Connect to a running meshcat server instead of starting one.
        visualizer: Use this meshcat visualizer (its server is then not ours to stop).
        q: Initial pose (rad); the boom's mid-range by default.

    Raises:
        VizError: The meshcat server cannot be started or reached.
        ModelError: A visual geometry cannot be drawn (an unsupported shape or missing mesh).
    """

    def __init__(
        self,
        boom: Boom,
        *,
        zmq_url: str | None = None,
        visualizer: meshcat.Visualizer | None = None,
        q: np.ndarray | None = None,
    ):
        self.boom = boom
        self._own_server = visualizer is None and zmq_url is None
        self._closed = False
        if visualizer is None:
            proc = None
            try:
                if zmq_url is None:  # our own server, on loopback only (meshcat's binds every interface)
                    proc, zmq_url, _ = start_loopback_server()
                with contextlib.redirect_stdout(None):
                    visualizer = meshcat.Visualizer(zmq_url=zmq_url)
            except Exception as err:  # meshcat raises RuntimeError / zmq errors
                if proc is not None:
                    proc.kill()
                    proc.communicate()
                raise VizError(f"cannot start or reach the meshcat server ({zmq_url or 'new'}): {err}") from err
            if proc is not None:
                visualizer.window.server_proc = proc
        self.vis: meshcat.Visualizer = visualizer
        self._guard_socket()
        self.root = self.vis[ROOT]
        self.geom_model = pin.buildGeomFromUrdfString(boom.model, boom.description.xml, pin.GeometryType.VISUAL)
        self.geom_data = self.geom_model.createData()
        self._cells: dict[str, np.ndarray] = {}
        self._cell_pitch = 0.0
        self._cell_state: dict[str, str] = {}
        # the grizzly grid is the ground of interest: meshcat's own floor grid would hide it
        self.vis["/Grid"].set_property("visible", False)
        self._draw_boom()
        self._draw_cylinders()
        self.q = boom.neutral() if q is None else np.asarray(q, dtype=float)
        self.set_q(self.q)

    def _guard_socket(self) -> None:
        """One lock around the meshcat REQ socket: a live view drawn by a control loop can be
        read back (``scene()``) or drawn into from another thread."""
        window = self.vis.window
        if getattr(window, "_breaker_lock", None) is not None:
            return
        lock = threading.RLock()
        send, get_scene = window.send, window.get_scene

        def locked_send(command: Any) -> Any:
            with lock:
                return send(command)

        def locked_get_scene() -> Any:
            with lock:
                return get_scene()

        window.send = locked_send
        window.get_scene = locked_get_scene
        window._breaker_lock = lock

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        """The address of the meshcat page (``http://127.0.0.1:7000/static/``)."""
        return str(self.vis.url())

    @property
    def zmq_url(self) -> str:
        """The meshcat server's zmq address (for another process to draw into)."""
        return str(self.vis.window.zmq_url)

    def close(self) -> None:
        """Stop the meshcat server if this preview started it. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        window = self.vis.window
        with window._breaker_lock, contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
        proc = getattr(window, "server_proc", None)
        if self._own_server and proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()

    def __enter__(self) -> Preview:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise VizError("the preview is closed")

    def node(self, name: str) -> Any:
        """The meshcat node ``name`` under the preview's root (to draw into; see :mod:`breaker.viz.perception_view`).

        Raises:
            VizError: The preview is closed.
        """
        self._check_open()
        return self.root[name]

    # ------------------------------------------------------------------ reading back
    def static_html(self) -> str:
        """The scene as a standalone HTML page (meshcat's export)."""
        self._check_open()
        return str(self.vis.static_html())

    def scene(self) -> Scene:
        """The scene as the meshcat server holds it, decoded."""
        return Scene.from_static_html(self.static_html())

    # ------------------------------------------------------------------ the boom
    def _draw_boom(self) -> None:
        for geom in self.geom_model.geometryObjects:
            shape = geom.geometry
            kind = type(shape).__name__
            color = COLORS["boom"] if np.allclose(geom.meshColor, DEFAULT_GRAY) else rgba_to_int(geom.meshColor)
            material = mg.MeshLambertMaterial(color=color)
            obj: Any
            if kind == "Box":
                obj = mg.Box((2.0 * np.asarray(shape.halfSide)).tolist())
            elif kind in ("Cylinder", "Capsule"):
                obj = mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius))
            elif kind == "Sphere":
                obj = mg.Sphere(float(shape.radius))
            elif geom.meshPath and Path(geom.meshPath).is_file():
                obj = self._mesh(Path(geom.meshPath))
            else:
                raise ModelError(
                    f"visual '{geom.name}'", kind, "can be drawn only as box, cylinder, sphere, capsule or a mesh file"
                )
            self.root["boom"][geom.name].set_object(obj, material)

    @staticmethod
    def _mesh(path: Path) -> mg.MeshGeometry:
        suffix = path.suffix.lower()
        if suffix == ".stl":
            return mg.StlMeshGeometry.from_file(str(path))
        if suffix == ".obj":
            return mg.ObjMeshGeometry.from_file(str(path))
        if suffix == ".dae":
            return mg.DaeMeshGeometry.from_file(str(path))
        raise ModelError("mesh", str(path), "only .stl, .obj and .dae meshes can be drawn")

    def _draw_cylinders(self) -> None:
        for cyl in self.boom.cylinders:
            node = self.root["cylinders"][cyl.name]
            r_barrel = 0.5 * cyl.bore_m * 1.25
            node["barrel"].set_object(mg.Cylinder(1.0, r_barrel), mg.MeshLambertMaterial(color=COLORS["cylinder_barrel"]))
            node["rod"].set_object(mg.Cylinder(1.0, 0.5 * cyl.rod_m), mg.MeshLambertMaterial(color=COLORS["cylinder_rod"]))

    def cylinder_segments(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Where each cylinder's barrel and rod are drawn at ``q``.

        The barrel runs from the base eye for 95 % of the closed length, the rod from the rod
        eye for the rest of the longest length, so the two overlap at every stroke.

        Returns:
            Per cylinder name: (base eye, barrel end, rod eye, rod end), each (3,) in m.
        """
        boom = self.boom
        eyes = boom.eye_positions(np.asarray(q, dtype=float))  # a linkage's rod eye included
        out = {}
        for cyl in boom.cylinders:
            base, rod = eyes[cyl.name]
            length = float(np.linalg.norm(rod - base))
            u = (rod - base) / max(length, 1e-12)
            barrel_len = 0.95 * cyl.lower
            rod_len = cyl.upper - barrel_len + 0.05 * cyl.lower
            out[cyl.name] = (base, base + barrel_len * u, rod, rod - rod_len * u)
        return out

    def set_q(self, q: np.ndarray) -> None:
        """Pose the boom: link visuals and cylinders at joint positions ``q`` (rad).

        Raises:
            InvalidParameter: ``q`` has the wrong shape or is not finite.
        """
        self._check_open()
        q = np.asarray(q, dtype=float)
        if q.shape != (self.boom.nq,) or not np.all(np.isfinite(q)):
            raise InvalidParameter("q", q.tolist(), f"{self.boom.nq} finite joint angles (rad)")
        self.q = q.copy()
        boom = self.boom
        pin.forwardKinematics(boom.model, boom.data, q)
        pin.updateGeometryPlacements(boom.model, boom.data, self.geom_model, self.geom_data)
        for k, geom in enumerate(self.geom_model.geometryObjects):
            m = self.geom_data.oMg[k].homogeneous
            if type(geom.geometry).__name__ in ("Cylinder", "Capsule"):
                m = m @ Y_TO_Z
            elif geom.meshPath and Path(geom.meshPath).is_file():
                m = m @ np.diag([*np.asarray(geom.meshScale, dtype=float), 1.0])
            self.root["boom"][geom.name].set_transform(m)
        for name, (base, barrel_end, rod, rod_end) in self.cylinder_segments(q).items():
            node = self.root["cylinders"][name]
            node["barrel"].set_transform(segment_transform(base, barrel_end))
            node["rod"].set_transform(segment_transform(rod_end, rod))

    # ------------------------------------------------------------------ the site
    def show_grid(
        self,
        cells: Mapping[str, Sequence[float] | np.ndarray],
        pitch: float,
        *,
        unreachable: Iterable[str] = (),
        thickness: float = 0.05,
    ) -> None:
        """Draw the grid: one slab per cell, its top at the cell centre's height, and its number.

        Args:
            cells: Cell centres on the grid top (m) by cell id (``"11"`` .. ``"66"``).
            pitch: Cell pitch (m).
            unreachable: Ids of the cells drawn as unreachable.
            thickness: Slab thickness (m).

        Raises:
            VizError: ``pitch`` is not positive or a centre is not 3 finite numbers.
        """
        self._check_open()
        if not pitch > 0.0:
            raise VizError(f"grid pitch must be positive (m), got {pitch!r}")
        self.root["grid"].delete()
        self._cells = {}
        for cid, center in cells.items():
            c = np.asarray(center, dtype=float)
            if c.shape != (3,) or not np.all(np.isfinite(c)):
                raise VizError(f"grid cell {cid}: centre must be 3 finite numbers (m), got {center!r}")
            self._cells[str(cid)] = c
        self._cell_pitch = float(pitch)
        self._thickness = float(thickness)
        bad = {str(c) for c in unreachable}
        for cid, c in self._cells.items():
            self._cell_state[cid] = "cell_unreachable" if cid in bad else "cell"
            self._draw_cell(cid)
            label = self.root["grid"]["labels"][cid]
            texture = mg.GenericTexture({"type": "_text", "text": cid, "font_size": 140, "font_face": "sans-serif"})
            side = 0.8 * self._cell_pitch
            label.set_object(
                PlaneGeometry(side, side),
                mg.MeshBasicMaterial(color=0xFFFFFF, map=texture, transparent=True, opacity=1.0, side=0),
            )
            label.set_transform(translation(c + np.array([0.0, 0.0, 0.01])))

    def show_site(self, site: Site, *, unreachable: Iterable[str | int] = ()) -> None:
        """Draw a site's grid: every cell at the grid top, numbered as the site numbers them.

        Args:
            site: The site (grid geometry from its TOML file).
            unreachable: Cell numbers drawn as unreachable.
        """
        cells = {
            str(n): np.array([*site.cell_center(n), site.grid_top_z_m]) for n in site.cell_numbers()
        }
        self.show_grid(cells, site.cell_pitch_m, unreachable=[str(u) for u in unreachable])

    def _draw_cell(self, cid: str) -> None:
        c = self._cells[cid]
        side = 0.94 * self._cell_pitch
        node = self.root["grid"]["cells"][cid]
        node.set_object(
            mg.Box([side, side, self._thickness]), mg.MeshLambertMaterial(color=COLORS[self._cell_state[cid]])
        )
        node.set_transform(translation(c - np.array([0.0, 0.0, 0.5 * self._thickness])))

    def mark_cell(self, cid: str, state: str) -> None:
        """Colour one cell: ``"cell"`` (plain), ``"cell_selected"`` or ``"cell_unreachable"``.

        Raises:
            VizError: Unknown cell id or state.
        """
        self._check_open()
        key = {"cell": "cell", "selected": "cell_selected", "cell_selected": "cell_selected"}.get(state, state)
        if key == "unreachable":
            key = "cell_unreachable"
        if key not in ("cell", "cell_selected", "cell_unreachable"):
            raise VizError(f"cell state must be cell, selected or unreachable, got {state!r}")
        if cid not in self._cells:
            raise VizError(f"grid cell {cid!r} is not drawn; cells are {sorted(self._cells)}")
        self._cell_state[cid] = key
        self._draw_cell(cid)

    def show_rocks(self, rocks: Sequence[tuple[Sequence[float] | np.ndarray, float]]) -> None:
        """Draw rocks as spheres, replacing those drawn before.

        Args:
            rocks: (centre (m), radius (m)) per rock.
        """
        self._check_open()
        self.root["rocks"].delete()
        for k, (center, radius) in enumerate(rocks):
            node = self.root["rocks"][str(k)]
            node.set_object(mg.Sphere(float(radius)), mg.MeshLambertMaterial(color=COLORS["rock"]))
            node.set_transform(translation(np.asarray(center, dtype=float)))

    # ------------------------------------------------------------------ a run
    def show_path(self, name: str, points: np.ndarray | Sequence[Sequence[float]]) -> None:
        """Draw (or replace) a polyline: ``planned``, ``nominal``, ``modified``, ``tool`` or any.

        Args:
            name: The path's name (its colour comes from :data:`COLORS` where named there).
            points: Points (m), shape (N, 3), N >= 2.

        Raises:
            VizError: The points are not an (N >= 2, 3) array of finite numbers.
        """
        self._check_open()
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            raise VizError(f"path '{name}' needs an (N >= 2, 3) array of finite points (m), got shape {pts.shape}")
        self.root["paths"][name].set_object(polyline(pts, COLORS.get(name, 0x000000)))

    def show_references(self, nominal: np.ndarray, modified: np.ndarray) -> None:
        """Draw the nominal reference x0 and the impedance-modified reference x_ref (m, (N, 3))."""
        self.show_path("nominal", nominal)
        self.show_path("modified", modified)

    def show_force(self, origin: np.ndarray, force: np.ndarray, *, scale: float = 2e-5, min_force: float = 100.0) -> None:
        """Draw a force as an arrow whose tip touches ``origin`` (a push on the tool tip).

        Args:
            origin: Point of application (m), shape (3,).
            force: Force on the tool (N), shape (3,).
            scale: Arrow length per newton (m/N).
            min_force: Below this magnitude (N) the arrow is hidden.
        """
        self._check_open()
        f = np.asarray(force, dtype=float)
        o = np.asarray(origin, dtype=float)
        magnitude = float(np.linalg.norm(f))
        node = self.root["force"]
        if not np.isfinite(magnitude) or magnitude < min_force:
            node.set_property("visible", False)
            return
        if not getattr(self, "_force_drawn", False):
            node["shaft"].set_object(mg.Cylinder(1.0, 0.04), mg.MeshLambertMaterial(color=COLORS["force"]))
            node["head"].set_object(
                mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=0.1), mg.MeshLambertMaterial(color=COLORS["force"])
            )
            self._force_drawn = True
        node.set_property("visible", True)
        length = magnitude * scale
        u = f / magnitude
        tail = o - length * u
        head_len = min(0.25, 0.5 * length)
        neck = o - head_len * u
        node["shaft"].set_transform(segment_transform(tail, neck))
        node["head"].set_transform(segment_transform(neck, o))

    def look_at(self, target: np.ndarray, eye: np.ndarray) -> None:
        """Place meshcat's camera at ``eye`` looking at ``target`` (m, base frame, Z up)."""
        self._check_open()
        target = np.asarray(target, dtype=float)
        eye = np.asarray(eye, dtype=float)
        # meshcat's camera sits at "position" in the frame of /Cameras/default, which is rotated
        # so its Y is the world Z; the orbit controls look at that frame's origin.
        self.vis["/Cameras/default"].set_transform(translation(target))
        d = eye - target
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [float(d[0]), float(d[2]), float(-d[1])])

    def frame_all(self) -> None:
        """Aim the camera at the boom and the grid from the side and above."""
        pts = [self.boom.tool_position(self.q), np.zeros(3)]
        pts += [np.asarray(m.translation) for m in self.geom_data.oMg]
        pts += [b for segs in self.cylinder_segments(self.q).values() for b in segs]
        pts += list(self._cells.values())
        lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
        target = 0.5 * (lo + hi)
        span = float(np.max(hi - lo)) + 2.0
        eye = target + np.array([0.35, -1.0, 0.6]) * span * 0.95
        self.look_at(target, eye)

    def pitch_deg(self) -> float:
        """The drawn pose's tool pitch (deg), -180 is vertical (for captions)."""
        return math.degrees(self.boom.tool_pitch(self.q))
