"""Reading back what a meshcat server holds: its scene as plain data.

The meshcat server keeps the scene tree so that a browser that connects late sees everything.
Its static HTML export carries that tree as msgpack-encoded drawing commands; this module
decodes them, so tests (and users) can check the scene content without a browser.
"""

from __future__ import annotations

import base64
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import umsgpack

from breaker.errors import VizError

_COMMAND = re.compile(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)")


@dataclass
class SceneNode:
    """One path of the scene tree.

    Attributes:
        path: The node's path, e.g. ``"/meshcat/breaker/boom/boom_0"``.
        object: The three.js object JSON (``metadata``, ``geometries``, ``materials``,
            ``object``), or None where the node has no object of its own.
        matrix: The node's own 4 x 4 transform relative to its parent (identity if unset).
        properties: Properties set on the node, by name.
    """

    path: str
    object: dict[str, Any] | None = None
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    properties: dict[str, Any] = field(default_factory=dict)

    @property
    def geometry(self) -> dict[str, Any] | None:
        """The object's first geometry JSON (``type`` is e.g. ``"BoxGeometry"``)."""
        if self.object is None or not self.object.get("geometries"):
            return None
        geometry: dict[str, Any] = self.object["geometries"][0]
        return geometry

    @property
    def material(self) -> dict[str, Any] | None:
        """The object's first material JSON."""
        if self.object is None or not self.object.get("materials"):
            return None
        material: dict[str, Any] = self.object["materials"][0]
        return material

    @property
    def kind(self) -> str | None:
        """The three.js object type (``"Mesh"``, ``"Line"``, ...)."""
        if self.object is None:
            return None
        return str(self.object["object"]["type"])

    @property
    def intrinsic(self) -> np.ndarray:
        """The object's own matrix (applied inside the node's transform)."""
        if self.object is None:
            return np.eye(4)
        return np.array(self.object["object"]["matrix"], dtype=float).reshape(4, 4).T

    def points(self) -> np.ndarray:
        """Vertex positions of a points/line geometry in the node frame, shape (N, 3).

        Raises:
            VizError: The node's geometry has no vertex buffer.
        """
        geometry = self.geometry
        if geometry is None or "data" not in geometry:
            raise VizError(f"scene node {self.path} has no vertex buffer")
        position = geometry["data"]["attributes"]["position"]
        raw = position["array"]
        if isinstance(raw, umsgpack.Ext):
            raw = raw.data
        values = np.frombuffer(bytes(raw), dtype=np.float32).astype(float)
        return values.reshape(-1, int(position["itemSize"]))


class Scene(Mapping[str, SceneNode]):
    """A decoded meshcat scene: nodes by path, with world transforms.

    Args:
        nodes: The nodes by path.
    """

    def __init__(self, nodes: dict[str, SceneNode]):
        self._nodes = nodes

    @classmethod
    def from_static_html(cls, html: str) -> Scene:
        """Decode the drawing commands embedded in meshcat's static HTML export."""
        nodes: dict[str, SceneNode] = {}
        for blob in _COMMAND.findall(html):
            cmd = umsgpack.unpackb(base64.b64decode(blob))
            path = str(cmd.get("path", ""))
            node = nodes.setdefault(path, SceneNode(path))
            kind = cmd["type"]
            if kind == "set_object":
                node.object = cmd["object"]
            elif kind == "set_transform":
                node.matrix = np.array(cmd["matrix"], dtype=float).reshape(4, 4).T
            elif kind == "set_property":
                node.properties[str(cmd["property"])] = cmd["value"]
        return cls(nodes)

    def __getitem__(self, path: str) -> SceneNode:
        return self._nodes[path]

    def __iter__(self) -> Iterator[str]:
        return iter(self._nodes)

    def __len__(self) -> int:
        return len(self._nodes)

    def under(self, prefix: str) -> dict[str, SceneNode]:
        """Nodes with an object whose path starts with ``prefix``."""
        return {p: n for p, n in self._nodes.items() if p.startswith(prefix) and n.object is not None}

    def world(self, path: str) -> np.ndarray:
        """World transform of the node at ``path`` (product along its ancestors), 4 x 4."""
        parts = [p for p in path.split("/") if p]
        transform = np.eye(4)
        for k in range(1, len(parts) + 1):
            node = self._nodes.get("/" + "/".join(parts[:k]))
            if node is not None:
                transform = transform @ node.matrix
        return transform

    def visible(self, path: str) -> bool:
        """False if this node or an ancestor has ``visible`` set false."""
        parts = [p for p in path.split("/") if p]
        for k in range(1, len(parts) + 1):
            node = self._nodes.get("/" + "/".join(parts[:k]))
            if node is not None and node.properties.get("visible") is False:
                return False
        return True
