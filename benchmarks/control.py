"""One full control cycle of the rock-breaking sequence beside the model calls it makes.

Run: .venv/bin/python benchmarks/control.py

The full cycle (``BreakingSequence.step``: state update, force estimate, impedance filter, IK,
actuator control) is timed on every cycle of a closed-loop run on the simulator (rest ->
target 23 -> standby); the simulator's own time is not counted. Its parts and the raw
Pinocchio calls are timed beside it in the same process. Target (issue 5): median under 200 us,
99th percentile under 1 ms.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from _timing import median_us  # before breaker: keeps benchmarks/can.py from shadowing python-can

import breaker
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence import BreakingSequence
from breaker.model.site import default_site
from breaker.plants.sim import Simulator
from breaker.runs.scenario import default_rock

W = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def bench(name: str, target: int = 23) -> None:
    """Time one boom and print its rows."""
    boom = breaker.load_boom(name)
    site = default_site(name)
    seq = BreakingSequence(boom, site, record=False)
    seq.start(target)
    cycle = []
    cpu = []
    samples = []
    with Simulator(boom, rocks=[default_rock(site, target)], q0=site.rest_q, seed=1) as sim:
        for _ in range(40000):
            s = sim.read()
            t0 = time.perf_counter()
            c0 = time.thread_time()
            cmd = seq.step(s)
            cpu.append(time.thread_time() - c0)
            cycle.append(time.perf_counter() - t0)
            if seq.phase.value in ("approach", "hammering"):
                samples.append(s)
            sim.write(cmd)
            sim.advance()
            res = seq.result
            if res is not None and res.standby_at is not None:
                break
    c = 1e6 * np.array(cycle)
    ct = 1e6 * np.array(cpu)

    # parts on a recorded sample in contact
    s = samples[len(samples) // 2]
    st = boom.state(s.q)
    x = np.array([*st.tool_position, st.pitch])
    e = np.zeros(len(boom.actuators))
    m, d, tool = boom.model, boom.data, boom.tool_frame
    parts = {
        "Boom.state": lambda: boom.state(s.q),
        "force estimate (Eq. 3.3)": lambda: seq.estimator.update(st, s.p1, s.p2),
        "impedance filter": lambda: seq.impedance.step(np.array([0.0, 0.0, 1e3])),
        "IK (closed form)": lambda: seq.ik.solve(x[:3], float(x[3]), float(s.q[0]), False),
        "actuator controller": lambda: seq.actuator.step(e, e, s.p1, s.p2),
    }
    qp = QpPoseSolver(boom, np.array(site.standby_q), 0.01, site.floor_z_m - 0.01)
    qp.reset(np.asarray(s.q, float))
    parts["IK (QP step, the fallback)"] = lambda: qp.solve(x[:3], -np.pi, 0.0, False)

    def raw() -> None:
        pin.computeFrameJacobian(m, d, s.q, tool, W)
        pin.crba(m, d, s.q)
        pin.computeGeneralizedGravity(m, d, s.q)

    raw_us = median_us(raw)
    med = float(np.median(c))
    print(f"{name}: full control cycle over {c.size} cycles of a run (target {target})")
    print(f"  median {med:8.1f} us   p99 {np.percentile(c, 99):8.1f} us   max {c.max():8.1f} us"
          f"   (target: median < 200 us, p99 < 1000 us)")
    print(f"  CPU time (thread_time, immune to preemption by other processes): median {np.median(ct):8.1f} us"
          f"   p99 {np.percentile(ct, 99):8.1f} us   max {ct.max():8.1f} us")
    print(f"  raw Pinocchio FK+Jacobian+CRBA+gravity {raw_us:8.1f} us   cycle / raw = {med / raw_us:5.1f}x")
    for label, fn in parts.items():
        print(f"  {label:<28}{median_us(fn):8.1f} us")
    print(f"  headroom in the 10 ms cycle: {10000.0 / med:.0f}x (median), {10000.0 / np.percentile(c, 99):.0f}x (p99)")


if __name__ == "__main__":
    for boom_name in ("x88_540r", "mc_compact"):
        bench(boom_name)
