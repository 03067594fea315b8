"""Move the reference boom's tool tip over grid cells with the hammer vertical (QP IK).

Runs one 10 ms control cycle at a time, as a controller would, from standby to the thesis'
target cells at travel height, and checks each answer against the closed-form IK.

    .venv/bin/python examples/ik_vertical.py
"""

from __future__ import annotations

import math

import numpy as np

import breaker
from breaker.kinematics import ClosedFormIK, QpIK
from breaker.model import default_site


def main() -> None:
    """Drive to cells 11, 35, 15, 31, 23 and print where the tool ended up."""
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    ik = QpIK.vertical(boom, floor_z=site.floor_z_m)  # position + vertical axis + posture
    closed = ClosedFormIK(boom)
    q = np.array(site.standby_q)
    dt = 0.01
    for cell in (11, 35, 15, 31, 23):
        target = site.cell_target(cell)  # cell centre at travel height
        cycles = 0
        while cycles < 3000 and np.linalg.norm(boom.tool_position(q) - target) >= 1e-4:
            q = ik.step(q, dt, target).q_next
            cycles += 1
        tilt = math.degrees(math.acos(-boom.tool_axis(q)[2]))
        gap = np.abs(q - closed.solve(target)).max()
        print(
            f"cell {cell}: tool at {np.round(boom.tool_position(q), 4)} m after {cycles} cycles "
            f"({cycles * dt:.1f} s), hammer {tilt:.4f} deg off vertical, "
            f"closed form differs by {gap:.1e} rad"
        )


if __name__ == "__main__":
    main()
