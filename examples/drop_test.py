"""Drop the boom into its oil: valves closed, chambers starting at tank pressure.

The boom starts at a posture with every chamber at tank pressure, so nothing holds it; it falls
until the trapped oil is compressed enough to carry it, and rings at its hydraulic natural
frequencies while friction damps the ringing. The script plots the chamber pressures and the
tool-tip height to a PNG.

    .venv/bin/python examples/drop_test.py --boom x88_540r --out drop_test.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import breaker
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--boom", default="x88_540r", help="boom name or URDF path")
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated time (s)")
    parser.add_argument("--out", default="drop_test.png", help="PNG to write")
    args = parser.parse_args()

    boom = breaker.load_boom(args.boom)
    with Simulator(boom, SimConfig(), q0=boom.neutral(), initial_pressures="tank") as sim:
        sim.write(Command(np.zeros(len(boom.actuators)), enable=True))  # every spool neutral
        times, p1, p2, height = [], [], [], []
        for _ in range(round(args.seconds / sim.control_period)):
            sim.advance()
            truth = sim.truth
            times.append(truth.time)
            p1.append(truth.p1 / 1e5)
            p2.append(truth.p2 / 1e5)
            height.append(truth.tool_position[2])
        sample = sim.read()

    t = np.array(times)
    fig, (ax_p, ax_z) = plt.subplots(2, 1, sharex=True, figsize=(9, 7))
    for k, name in enumerate(boom.actuator_names):
        line = ax_p.plot(t, np.array(p1)[:, k], label=f"{name} A")[0]
        ax_p.plot(t, np.array(p2)[:, k], "--", color=line.get_color(), label=f"{name} B")
    ax_p.set_ylabel("chamber pressure (bar)")
    ax_p.legend(ncol=2, fontsize="small")
    ax_p.set_title(f"{boom.name}: drop with valves closed from tank pressure")
    ax_z.plot(t, 1e3 * (np.array(height) - height[0]))
    ax_z.set_ylabel("tool tip height change (mm)")
    ax_z.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    hold = boom.actuator_forces(sample.q, boom.gravity(sample.q))
    print(f"wrote {args.out}; tool sank {1e3 * (height[0] - height[-1]):.1f} mm")
    for k, name in enumerate(boom.actuator_names):
        print(
            f"  {name:<17} p_A {sample.p1[k] / 1e5:7.1f} bar  p_B {sample.p2[k] / 1e5:7.1f} bar  "
            f"holding force J_c^-T G {hold[k]:10.0f}"
        )


if __name__ == "__main__":
    main()
