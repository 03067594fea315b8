"""Point clouds: one depth scan as data, and its PLY file (the standard Stanford format).

A :class:`PointCloud` holds the returned points in the boom's base frame (m), the number of rays
the scan sent (so a scan that returned little is told from a scene with little in it), the scan
time and the sensor's position. :func:`write_ply` writes it as PLY (``binary_little_endian`` by
default, or ``ascii``), three ``float`` properties ``x y z``; the ray count, time and sensor
position travel as ``comment`` lines any PLY reader skips. :func:`read_ply` reads both encodings
(vertex ``x y z`` as float or double; other vertex properties and elements are skipped only when
they come after the vertices).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from breaker.errors import InvalidParameter, PerceptionError


@dataclass(frozen=True, eq=False)
class PointCloud:
    """One depth scan.

    Attributes:
        points: Returned points, base frame (m), shape (N, 3), read-only.
        rays: Rays the scan sent (>= N): the fraction returned is ``N / rays``.
        time_s: Time of the scan (s).
        sensor_position_m: The sensor's optical centre, base frame (m), shape (3,).
    """

    points: np.ndarray
    rays: int
    time_s: float = 0.0
    sensor_position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        p = np.array(self.points, dtype=float).reshape(-1, 3)
        s = np.array(self.sensor_position_m, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise InvalidParameter("PointCloud.points", "non-finite", "finite points (m), shape (N, 3)")
        if isinstance(self.rays, bool) or not isinstance(self.rays, int) or self.rays < len(p):
            raise InvalidParameter("PointCloud.rays", self.rays, f"an integer >= the points ({len(p)})")
        if not math.isfinite(self.time_s) or not np.all(np.isfinite(s)):
            raise InvalidParameter("PointCloud.time_s", self.time_s, "a finite time (s) and sensor position (m)")
        for name, arr in (("points", p), ("sensor_position_m", s)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def return_fraction(self) -> float:
        """Fraction of the rays that returned a point (0 for a scan of no rays)."""
        return len(self.points) / self.rays if self.rays else 0.0


def write_ply(cloud: PointCloud, path: str | Path, *, binary: bool = True) -> Path:
    """Write a cloud as a PLY file (binary little-endian float32, or ASCII).

    Returns:
        The path written.

    Raises:
        PerceptionError: The file cannot be written.
    """
    path = Path(path)
    s = cloud.sensor_position_m
    header = "\n".join(
        [
            "ply",
            f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
            "comment breaker depth scan, base frame, metres",
            f"comment rays {cloud.rays}",
            f"comment time_s {float(cloud.time_s)!r}",
            f"comment sensor_position_m {float(s[0])!r} {float(s[1])!r} {float(s[2])!r}",
            f"element vertex {len(cloud.points)}",
            "property float x",
            "property float y",
            "property float z",
            "end_header",
        ]
    ) + "\n"
    try:
        with path.open("wb") as fh:
            fh.write(header.encode("ascii"))
            if binary:
                fh.write(cloud.points.astype("<f4").tobytes())
            else:
                np.savetxt(fh, cloud.points.astype(np.float32), fmt="%.7g")
    except OSError as err:
        raise PerceptionError("ply file", str(path), f"cannot be written: {err.strerror}") from err
    return path


_TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1", "uint8": "u1",
          "char": "i1", "int8": "i1", "ushort": "u2", "uint16": "u2", "short": "i2", "int16": "i2",
          "uint": "u4", "uint32": "u4", "int": "i4", "int32": "i4"}


def read_ply(path: str | Path) -> PointCloud:
    """Read a PLY point cloud (ASCII or binary little/big endian): its vertices' ``x y z``.

    Without a ``comment rays N`` line the ray count is the number of points.

    Raises:
        PerceptionError: No such file, or not a PLY point cloud this reader understands.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise PerceptionError("ply file", str(path), f"cannot be read: {err.strerror}") from err
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply") or end < 0:
        raise PerceptionError("ply file", str(path), "not a PLY file (no 'ply' ... 'end_header')")
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    body = data[end + len("end_header\n"):]
    fmt, count, props, meta, in_vertex, first = "", -1, [], {}, False, True
    for line in lines[1:]:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "comment" and len(words) >= 3:
            meta[words[1]] = words[2:]
        elif words[0] == "element":
            in_vertex = words[1] == "vertex"
            if in_vertex:
                if not first:
                    raise PerceptionError("ply file", str(path), "the vertex element must come first")
                count = int(words[2])
            first = False
        elif words[0] == "property" and in_vertex:
            if words[1] == "list" or words[1] not in _TYPES:
                raise PerceptionError("ply file", str(path), f"unsupported vertex property {line!r}")
            props.append((words[2], _TYPES[words[1]]))
    names = [n for n, _ in props]
    if count < 0 or not {"x", "y", "z"} <= set(names):
        raise PerceptionError("ply file", str(path), "needs an element vertex with properties x, y, z")
    try:
        if fmt == "ascii":
            rows = body.decode("ascii").split("\n")[:count]
            table = np.array([r.split()[: len(names)] for r in rows], dtype=float).reshape(count, len(names))
            pts = table[:, [names.index(a) for a in "xyz"]]
        elif fmt in ("binary_little_endian", "binary_big_endian"):
            order = "<" if fmt == "binary_little_endian" else ">"
            dtype = np.dtype([(n, order + t) for n, t in props])
            rec = np.frombuffer(body, dtype=dtype, count=count)
            pts = np.column_stack([rec[a].astype(float) for a in "xyz"])
        else:
            raise PerceptionError("ply file", str(path), f"unknown format {fmt!r}")
        rays = int(meta["rays"][0]) if "rays" in meta else count
        time_s = float(meta["time_s"][0]) if "time_s" in meta else 0.0
        sensor = np.array([float(v) for v in meta["sensor_position_m"]]) if "sensor_position_m" in meta else np.zeros(3)
    except (ValueError, IndexError) as err:
        raise PerceptionError("ply file", str(path), f"body does not match its header ({err})") from err
    return PointCloud(pts, rays, time_s, sensor)
