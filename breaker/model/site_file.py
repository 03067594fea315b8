"""The TOML layout of a site file and its parsing into :class:`~breaker.model.site.Site` fields.

The file format is described in :mod:`breaker.model.site`; this module knows only the layout
(tables, keys, kinds) and turns a TOML mapping into checked field values, naming the dotted key
at fault.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from breaker.errors import SiteError

# TOML layout: section -> key -> (Site field, kind). kind: "float", "int", "str", "xy", "xyz", "ij", "q".
LAYOUT: dict[str, dict[str, tuple[str, str]]] = {
    "": {"name": ("name", "str"), "boom": ("boom", "str")},
    "grid": {
        "center_m": ("grid_center_m", "xy"),
        "yaw_rad": ("grid_yaw_rad", "float"),
        "cell_pitch_m": ("cell_pitch_m", "float"),
        "rows": ("rows", "int"),
        "columns": ("columns", "int"),
        "top_z_m": ("grid_top_z_m", "float"),
        "bar_width_m": ("grid_bar_width_m", "float"),
    },
    "rock": {"top_height_m": ("rock_top_height_m", "float")},
    "motion": {
        "clearance_m": ("clearance_m", "float"),
        "floor_margin_m": ("floor_margin_m", "float"),
        "approach_speed_m_s": ("approach_speed_m_s", "float"),
        "travel_speed_m_s": ("travel_speed_m_s", "float"),
    },
    "hammer": {
        "feed_force_n": ("feed_force_n", "float"),
        "time_limit_s": ("hammer_time_limit_s", "float"),
    },
    "sensor": {
        "position_m": ("sensor_position_m", "xyz"),
        "look_at_m": ("sensor_look_at_m", "xyz"),
        "fov_rad": ("sensor_fov_rad", "xy"),
        "resolution": ("sensor_resolution", "ij"),
        "rate_hz": ("sensor_rate_hz", "float"),
        "range_noise_m": ("sensor_range_noise_m", "float"),
        "dropout_probability": ("sensor_dropout_probability", "float"),
        "max_range_m": ("sensor_max_range_m", "float"),
    },
    "poses": {
        "rest_rad": ("rest_q", "q"),
        "standby_rad": ("standby_q", "q"),
        "rest_tool_m": ("rest_tool_m", "xyz"),
        "standby_tool_m": ("standby_tool_m", "xyz"),
        "rest_pitch_rad": ("rest_pitch_rad", "float"),
        "standby_pitch_rad": ("standby_pitch_rad", "float"),
    },
}
#: A pose is given either as joint angles or as a tool position (the IK converts it).
POSE_KEYS = {"rest_q": "rest_tool_m", "standby_q": "standby_tool_m"}
OPTIONAL = {
    "rest_q",
    "standby_q",
    "rest_tool_m",
    "standby_tool_m",
    "rest_pitch_rad",
    "standby_pitch_rad",
    "grid_yaw_rad",
    "rows",
    "columns",
    "grid_top_z_m",
    "approach_speed_m_s",
    "travel_speed_m_s",
    "grid_bar_width_m",
    *(fld for fld, _ in LAYOUT["sensor"].values()),
}
KEY_OF = {
    fld: (f"{sec}.{key}" if sec else key)
    for sec, keys in LAYOUT.items()
    for key, (fld, _) in keys.items()
}


def read_toml(path: str | Path) -> dict[str, Any]:
    """The parsed TOML of a site file.

    Raises:
        SiteError: The file is missing, unreadable or not TOML.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError as err:
        raise SiteError("file", str(path), "no such file", str(path)) from err
    except tomllib.TOMLDecodeError as err:
        raise SiteError("file", str(path), f"not valid TOML: {err}", str(path)) from err
    except UnicodeDecodeError as err:
        raise SiteError("file", str(path), f"not a text (UTF-8) TOML file: byte {err.start}", str(path)) from err
    except OSError as err:
        raise SiteError("file", str(path), f"cannot be read: {err.strerror}", str(path)) from err
    return data


def site_fields(data: Mapping[str, Any], path: str | None = None) -> dict[str, Any]:
    """The :class:`~breaker.model.site.Site` field values of parsed TOML (nested tables).

    Raises:
        SiteError: A key is missing, unknown or of the wrong type; both or neither form of a pose.
    """
    values: dict[str, Any] = {}
    for key, item in data.items():
        if isinstance(item, Mapping):
            if key not in LAYOUT or key == "":
                raise SiteError(
                    key,
                    dict(item),
                    f"unknown table; valid: {', '.join(s for s in LAYOUT if s)}",
                    path,
                )
            table = LAYOUT[key]
            for sub, value in item.items():
                if sub not in table:
                    raise SiteError(
                        f"{key}.{sub}", value, f"unknown key; valid: {', '.join(table)}", path
                    )
                fld, kind = table[sub]
                values[fld] = _convert(f"{key}.{sub}", value, kind, path)
        elif key in LAYOUT[""]:
            fld, kind = LAYOUT[""][key]
            values[fld] = _convert(key, item, kind, path)
        else:
            valid = [*LAYOUT[""], *(s for s in LAYOUT if s)]
            raise SiteError(key, item, f"unknown key; valid: {', '.join(valid)}", path)
    for fld, key in KEY_OF.items():
        if fld not in values and fld not in OPTIONAL:
            raise SiteError(key, None, "is required", path)
    for fld, tool in POSE_KEYS.items():
        if (fld in values) == (tool in values):
            raise SiteError(
                KEY_OF[fld], values.get(fld), f"give either {KEY_OF[fld]} or {KEY_OF[tool]}, not both or neither", path
            )
        values.setdefault(fld, ())
    return values


def _convert(key: str, value: Any, kind: str, path: str | None) -> Any:
    def number(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise SiteError(key, value, "must be a number", path)
        return float(v)

    if kind == "str":
        if not isinstance(value, str):
            raise SiteError(key, value, "must be a string", path)
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise SiteError(key, value, "must be an integer", path)
        return value
    if kind == "float":
        return number(value)
    if not isinstance(value, list):
        raise SiteError(key, value, "must be a list of numbers", path)
    if kind == "xy" and len(value) != 2:
        raise SiteError(key, value, "must be a list of two numbers [x, y] (m)", path)
    if kind == "ij":
        if len(value) != 2 or any(isinstance(v, bool) or not isinstance(v, int) for v in value):
            raise SiteError(key, value, "must be a list of two integers", path)
        return tuple(value)
    if kind == "xyz" and len(value) != 3:
        raise SiteError(key, value, "must be a list of three numbers [x, y, z] (m)", path)
    return tuple(number(v) for v in value)
