"""The vertical-hammer workspace drawn into the meshcat preview (a part of :class:`~breaker.viz.Preview`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from breaker.errors import VizError
from breaker.kinematics.workspace import VerticalWorkspace, vertical_workspace
from breaker.model import Boom, Site
from breaker.viz.geometry import COLORS, polyline


class WorkspaceDrawing:
    """The workspace methods of :class:`~breaker.viz.Preview` (its base class)."""

    boom: Boom
    root: Any

    def _check_open(self) -> None:
        raise NotImplementedError

    def show_workspace(self, outlines: Sequence[np.ndarray | Sequence[Sequence[float]]]) -> None:
        """Draw the vertical-hammer workspace as closed outlines (m, each (N, 3)).

        Raises:
            VizError: An outline is not an (N >= 3, 3) array of finite points.
        """
        self._check_open()
        self.root["workspace"].delete()
        for k, outline in enumerate(outlines):
            pts = np.asarray(outline, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 3 or not np.all(np.isfinite(pts)):
                raise VizError(f"workspace outline {k} needs (N >= 3, 3) finite points (m), got shape {pts.shape}")
            closed = np.vstack([pts, pts[:1]])
            self.root["workspace"][str(k)].set_object(polyline(closed, COLORS["workspace"]))

    def show_vertical_workspace(
        self, workspace: VerticalWorkspace, azimuths: Sequence[float], heights: Sequence[float] = ()
    ) -> None:
        """Draw the vertical-hammer workspace: its section at each azimuth, arcs at each height.

        The section is the outline of the reachable radial range per height (holes inside are
        not drawn); the arcs run over the span of ``azimuths`` at the inner and outer reach.

        Args:
            workspace: The sampled workspace (:func:`breaker.kinematics.workspace.vertical_workspace`).
            azimuths: Azimuths of the sections (rad, about base Z from +X).
            heights: Heights of the arcs (m).

        Raises:
            VizError: The workspace has no reachable point.
        """
        rows = [(float(z), workspace.r[m]) for z, m in zip(workspace.z, workspace.reachable, strict=True) if m.any()]
        if not rows:
            raise VizError(f"the vertical-hammer workspace of {workspace.boom} has no reachable point")
        inner = [(float(r.min()), z) for z, r in rows]
        outer = [(float(r.max()), z) for z, r in rows]
        section = inner + outer[::-1]
        outlines: list[np.ndarray] = []
        for a in azimuths:
            ca, sa = math.cos(a), math.sin(a)
            outlines.append(np.array([[r * ca, r * sa, z] for r, z in section]))
        if len(azimuths) >= 1:
            a0, a1 = float(min(azimuths)), float(max(azimuths))
            arc = np.linspace(a0, a1, 48)
            for h in heights:
                span = workspace.radial_range(float(h))
                if span is None:
                    continue
                r_in, r_out = span
                ring = [[r_out * math.cos(a), r_out * math.sin(a), h] for a in arc]
                ring += [[r_in * math.cos(a), r_in * math.sin(a), h] for a in arc[::-1]]
                outlines.append(np.array(ring))
        self.show_workspace(outlines)

    def show_site_workspace(self, site: Site, resolution: float = 0.08) -> VerticalWorkspace:
        """Sample the boom's vertical-hammer workspace and draw it over the site's grid.

        Sections at the grid's extreme azimuths, arcs at the rock top and the travel height.

        Args:
            site: The site.
            resolution: Sampling step of the workspace (m).

        Returns:
            The sampled workspace.
        """
        corners = site.outline()
        azimuths = [math.atan2(float(y), float(x)) for x, y in corners]
        workspace = vertical_workspace(self.boom, resolution=resolution, azimuth=0.5 * (min(azimuths) + max(azimuths)))
        self.show_vertical_workspace(workspace, [min(azimuths), max(azimuths)], [site.rock_top_z_m, site.travel_z_m])
        return workspace
