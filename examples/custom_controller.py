"""A controller of your own against the Controller API: lift the hammer 20 cm and put it back.

Anything with ``step(sample) -> Command`` is a controller; ``run_loop`` closes the loop with any
plant (here the simulator; the CAN driver is another plant with the same interface). The pieces
of ``breaker.control`` (trajectories, actuator control, deadband compensation) and the IK of
``breaker.kinematics`` are used on their own.

Run: .venv/bin/python examples/custom_controller.py
"""

from __future__ import annotations

import numpy as np

from breaker import load_boom
from breaker.control import ActuatorController, FilteredPGains, Quintic
from breaker.control.deadband import compensation_for
from breaker.kinematics import VERTICAL_PITCH, ClosedFormIK
from breaker.model import Boom, default_site
from breaker.plants import run_loop
from breaker.plants.sim import Simulator
from breaker.signals import Command, SensorSample


class LiftAndLower:
    """Up 0.2 m along Z in 4 s, hold 2 s, back down in 4 s, hammer vertical throughout."""

    def __init__(self, boom: Boom, q_start: np.ndarray, dt: float = 0.01):
        self.boom = boom
        self.ik = ClosedFormIK(boom)
        gains = FilteredPGains.for_actuators(len(boom.actuators))  # thesis Table 4.1
        self.actuators = ActuatorController(gains, compensation_for(boom), dt)
        start = boom.tool_position(q_start)
        top = start + np.array([0.0, 0.0, 0.2])
        self.legs = [Quintic(start, top, 4.0, 0.0), Quintic(top, top, 2.0, 4.0), Quintic(top, start, 4.0, 6.0)]
        self.q_ref = np.array(q_start, float)

    def step(self, sample: SensorSample) -> Command:
        if sample.fault is not None:
            return Command.neutral(len(self.boom.actuators))
        leg = next((g for g in self.legs if sample.time < g.t_end), self.legs[-1])
        x, xd, _ = leg.sample(sample.time)
        self.q_ref = self.ik.solve(x, VERTICAL_PITCH, float(self.q_ref[0]))
        s = self.boom.state(sample.q)
        qd_ref = np.linalg.solve(s.J_task, np.array([*xd, 0.0]))
        spool = self.actuators.step(s.J_c @ (self.q_ref - sample.q), s.J_c @ qd_ref, sample.p1, sample.p2)
        return Command(spool)


def main() -> None:
    boom = load_boom("x88_540r")
    site = default_site("x88_540r")
    q0 = np.array(site.standby_q)
    controller = LiftAndLower(boom, q0)
    with Simulator(boom, q0=q0, seed=0) as sim:
        record = run_loop(sim, controller, cycles=1100)
        z = [boom.tool_position(s.q)[2] for s in record.samples]
        error = np.linalg.norm(sim.truth.tool_position - boom.tool_position(q0))
    print(f"tool height: start {z[0]:.3f} m, top {max(z):.3f} m, end {z[-1]:.3f} m; final error {1000 * error:.1f} mm")


if __name__ == "__main__":
    main()
