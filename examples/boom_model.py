"""Load a boom, evaluate its model at a posture and print what holds it there.

Run: .venv/bin/python examples/boom_model.py [URDF]
"""

from __future__ import annotations

import sys

import numpy as np

import breaker


def main(urdf: str | None = None) -> None:
    boom = breaker.load_boom() if urdf is None else breaker.Boom.from_urdf(urdf)
    q = boom.neutral()
    s = boom.state(q)  # tool pose, Jacobians, G, M, strokes and J_c in one call
    print(boom)
    print("tool tip (m):", np.round(s.tool_position, 4), " pitch (rad):", round(s.pitch, 4))
    for act, c, f in zip(boom.actuators, s.strokes, np.linalg.solve(s.J_c.T, s.gravity), strict=True):
        print(f"  {act.name:<18} stroke {c:9.4f}  holding force {f:12.1f}")
    # chamber pressures that produce those forces, 20 bar on the unloaded side
    f = np.linalg.solve(s.J_c.T, s.gravity)
    low = 20e5
    p1 = np.where(f >= 0, (f + low * boom.area_2) / boom.area_1, low)
    p2 = np.where(f >= 0, low, (low * boom.area_1 - f) / boom.area_2)
    print("p1 (bar):", np.round(p1 / 1e5, 1), " p2 (bar):", np.round(p2 / 1e5, 1))

if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
