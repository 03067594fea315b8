"""Full model update (Boom.state) beside the raw Pinocchio calls it needs.

Run: .venv/bin/python benchmarks/model.py

Prints the median time per update for each shipped boom, the raw-call baselines measured in the
same run, and the ratios. Target (issue 16): within 3x of the raw calls it makes ("raw
(fast)"). Then the same on chain booms of 4 to 10 joints (benchmarks/_chains.py).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from _chains import chain_boom
from _timing import interleaved_us

import breaker
from breaker.model import Boom

W = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def bench(name: str, boom: Boom | None = None) -> None:
    """Time one boom and print its row."""
    boom = breaker.load_boom(name) if boom is None else boom
    m, d = boom.model, boom.data
    rng = np.random.default_rng(0)
    qs = boom.q_lower + rng.uniform(0, 1, (64, boom.nq)) * (boom.q_upper - boom.q_lower)
    it = iter(np.tile(qs, (10_000, 1)))
    eyes = [f for c in boom.cylinders for f in (c.base_frame, c.rod_frame)]
    tool = boom.tool_frame

    def update() -> object:
        return boom.state(next(it))

    def raw_fast() -> None:
        # what Boom.state calls: one frame Jacobian pass (FK included), CRBA, gravity
        q = next(it)
        pin.computeFrameJacobian(m, d, q, tool, W)
        pin.crba(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)

    def raw_eyes() -> None:
        # the general path: all joint Jacobians, frame placements, tool + every eye
        q = next(it)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        pin.getFrameJacobian(m, d, tool, W)
        for f in eyes:
            pin.getFrameJacobian(m, d, f, W)
        pin.crba(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)

    def general() -> object:
        # the general path (no compiled kernel): the baseline of the compiled update
        laws, boom._state_laws = boom._state_laws, None
        try:
            return boom.state(next(it))
        finally:
            boom._state_laws = laws

    t = interleaved_us({"state": update, "fast": raw_fast, "eyes": raw_eyes, "general": general})
    t_state, t_fast, t_eyes, t_general = t["state"], t["fast"], t["eyes"], t["general"]
    laws = boom._state_laws
    print(
        f"{name:<12}{t_state:>12.2f}{t_fast:>12.2f}{t_state / t_fast:>8.2f}"
        f"{t_eyes:>12.2f}{t_state / t_eyes:>8.2f}{t_general:>10.2f}{t_general / t_fast:>8.2f}"
        f"{'  <= 3 ' + ('met' if t_state / t_fast <= 3.0 else 'NOT MET')}"
        f"{'' if laws is not None else '   (no compiled path)'}"
    )


def main() -> None:
    print("Boom.state beside the raw Pinocchio calls it makes; target (issue 16): ratio (raw (fast)) <= 3")
    print(
        f"{'boom':<12}{'Boom.state':>12}{'raw (fast)':>12}{'ratio':>8}{'raw (eyes)':>12}{'ratio':>8}"
        f"{'general':>10}{'ratio':>8}   us, median; general: Boom.state without its compiled kernel"
    )
    for name in breaker.model.boom_names():
        bench(name)
    print("growth with the joints (chain booms, motors only: no eye frames)")
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(4, 11):
            bench(f"chain{n}", chain_boom(n, Path(tmp))[0])


if __name__ == "__main__":
    main()
