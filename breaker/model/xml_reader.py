"""The shared helpers of the URDF readers: the extension's namespace and checked attribute parsing."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from breaker.errors import ModelError

#: XML namespace of the extension elements.
NAMESPACE = "https://github.com/breaker-boom/breaker/urdf/1"
NS = f"{{{NAMESPACE}}}"

MOVABLE = ("revolute", "continuous", "prismatic")


class XmlReader:
    """Reads numbers and vectors from URDF elements, failing with the element and the value."""

    def __init__(self, root: ET.Element, text: str, path: str | None):
        self.root = root
        self.text = text
        self.path = path

    def fail(self, element: str, value: object, reason: str) -> ModelError:
        return ModelError(element, value, reason, self.path)

    def number(
        self, el: ET.Element, attr: str, element: str, default: float | None = None
    ) -> float:
        raw = el.get(attr)
        if raw is None:
            if default is not None:
                return default
            raise self.fail(element, None, f"attribute '{attr}' is missing")
        try:
            value = float(raw)
        except ValueError as err:
            raise self.fail(element, raw, f"attribute '{attr}' must be a number") from err
        if not math.isfinite(value):
            raise self.fail(element, raw, f"attribute '{attr}' must be finite")
        return value

    def vector(
        self, el: ET.Element, attr: str, element: str, default: str | None = None
    ) -> tuple[float, float, float]:
        raw = el.get(attr, default)
        if raw is None:
            raise self.fail(element, None, f"attribute '{attr}' is missing")
        try:
            parts = [float(x) for x in raw.split()]
        except ValueError as err:
            raise self.fail(element, raw, f"attribute '{attr}' must be three numbers") from err
        if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
            raise self.fail(element, raw, f"attribute '{attr}' must be three finite numbers")
        return (parts[0], parts[1], parts[2])
