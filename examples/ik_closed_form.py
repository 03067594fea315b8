"""The thesis' closed-form IK (section 2.1.1) on both shipped booms.

Prints the planar-arm geometry read from each URDF and the joint angles that put the hammer
vertically over a point; shows the error raised for a point out of reach.

    .venv/bin/python examples/ik_closed_form.py
"""

from __future__ import annotations

import numpy as np

import breaker
from breaker.errors import UnreachableTarget
from breaker.kinematics import ClosedFormIK


def main() -> None:
    """Solve a few targets on each boom."""
    for name in ("x88_540r", "mc_compact"):
        boom = breaker.load_boom(name)
        ik = ClosedFormIK(boom)
        g = ik.geometry
        print(
            f"{name}: d1 {g.d1:.3f}, L1 {g.L1:.3f}, L2 {g.L2:.3f}, L3 {g.L3:.3f}, L4 {g.L4:.3f}, L6 {g.L6:.3f} m"
        )
        for target in ([2.0, 0.5, 0.3], [1.5, -1.0, 0.8]):
            q = ik.solve(np.array(target))
            print(
                f"  tool at {target} m, vertical: q = {np.round(q, 4)} rad, FK {np.round(boom.tool_position(q), 6)}"
            )
        try:
            ik.solve(np.array([9.0, 0.0, 0.3]))
        except UnreachableTarget as err:
            print(f"  {err}; nearest {np.round(err.nearest, 3) if err.nearest else None}")


if __name__ == "__main__":
    main()
