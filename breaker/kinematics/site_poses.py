"""A site's rest and standby given as tool positions, converted to joint angles by the IK."""

from __future__ import annotations

import dataclasses

import numpy as np

from breaker.errors import ModelError, SiteError, UnreachableTarget
from breaker.kinematics.closed_form import ClosedFormIK
from breaker.model import Boom
from breaker.model.site import Site

_POSES = (("standby_q", "standby_tool_m", "standby_pitch_rad"), ("rest_q", "rest_tool_m", "rest_pitch_rad"))


def resolve_poses(site: Site, boom: Boom) -> Site:
    """The site with every pose given as a tool position turned into joint angles for ``boom``.

    The closed-form IK is used where the boom fits it, else the QP IK (converged from the
    middle of the joint box); the solution must lie inside the joint and stroke limits. A site
    whose poses are joint angles is returned unchanged.

    Raises:
        SiteError: A position is out of reach (naming the key, the reason and the distance).
    """
    todo = [p for p in _POSES if getattr(site, p[1]) is not None and len(getattr(site, p[0])) == 0]
    if not todo:
        return site
    try:
        closed: ClosedFormIK | None = ClosedFormIK(boom)
    except ModelError:
        closed = None
    changes: dict[str, tuple[float, ...]] = {}
    for fld, tool, pitch_fld in todo:
        p = np.asarray(getattr(site, tool), float)
        pitch = float(getattr(site, pitch_fld))
        try:
            q = closed.solve(p, pitch) if closed is not None else _by_qp(boom, p, pitch)
        except UnreachableTarget as err:
            key = f"poses.{tool.removesuffix('_m')}_m"
            raise SiteError(key, p.tolist(), f"unreachable for boom {boom.name!r}: {err.reason}", site.path) from err
        changes[fld] = tuple(round(float(x), 9) for x in q)
    return dataclasses.replace(
        site, standby_q=changes.get("standby_q", site.standby_q), rest_q=changes.get("rest_q", site.rest_q)
    )


def _by_qp(boom: Boom, p: np.ndarray, pitch: float) -> np.ndarray:
    from breaker.kinematics.qp_ik import QpIK

    if abs(pitch + np.pi) > 1e-9:
        raise UnreachableTarget(p.tolist(), "the QP IK converts vertical-hammer poses only (pitch -pi)")
    qp = QpIK.vertical(boom)
    for seed in (boom.neutral(), 0.25 * (3 * boom.q_lower + boom.q_upper), 0.25 * (boom.q_lower + 3 * boom.q_upper)):
        res = qp.solve(p, seed, tolerance=1e-6)
        if res.reached:
            return np.asarray(res.q, float)
    raise UnreachableTarget(p.tolist(), "the QP IK did not converge inside the limits")
