"""One full control cycle of the rock-breaking sequence beside the model calls it makes.

Run: .venv/bin/python benchmarks/control.py

The full cycle (``BreakingSequence.step``: state update, force estimate, impedance filter, IK,
actuator control) is timed on every cycle of a closed-loop run on the simulator (rest ->
target 23 -> standby); the simulator's own time is not counted. The default sequence (the QP
IK in the loop, its fused step) runs alternately with the same QP IK on its general code
(``fused=False``, the state before issue 16's fused kernels) and the closed-form IK as baselines. Its parts and the raw
Pinocchio calls are timed beside it in the same process. Target (issue 16): median <= 100 us,
99th percentile <= 300 us with the QP IK. On a shared machine the plain percentiles mostly
measure the load; the least CPU time of each cycle over the (identical) runs is printed beside
them as the code's own tail.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from _timing import median_us  # before breaker: keeps benchmarks/can.py from shadowing python-can

import breaker
from breaker.control.qp_pose_solver import QpPoseSolver
from breaker.control.sequence import BreakingSequence
from breaker.control.sequence.assembly import PoseSolver, default_ik
from breaker.control.sequence.config import SequenceConfig
from breaker.kinematics import ClosedFormIK
from breaker.model.site import Site, default_site
from breaker.plants.sim import Simulator
from breaker.runs.scenario import default_rock

W = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def run_cycles(boom: breaker.Boom, site: Site, target: int, ik: PoseSolver | None) -> tuple[np.ndarray, np.ndarray, list, BreakingSequence, list[str]]:
    """Wall and CPU time (us) of every cycle of one closed-loop run, the samples in contact, the
    sequence and each cycle's phase ("a -> b" where the cycle entered a phase)."""
    seq = BreakingSequence(boom, site, record=False, ik=ik)
    seq.start(target)
    cycle = []
    cpu = []
    samples = []
    phases = []
    with Simulator(boom, rocks=[default_rock(site, target)], q0=site.rest_q, seed=1) as sim:
        for _ in range(40000):
            s = sim.read()
            before = seq.phase.value
            t0 = time.perf_counter()
            c0 = time.thread_time()
            cmd = seq.step(s)
            cpu.append(time.thread_time() - c0)
            cycle.append(time.perf_counter() - t0)
            after = seq.phase.value
            phases.append(after if after == before else f"{before} -> {after}")
            if seq.phase.value in ("approach", "hammering"):
                samples.append(s)
            sim.write(cmd)
            sim.advance()
            res = seq.result
            if res is not None and res.standby_at is not None:
                break
    return 1e6 * np.array(cycle), 1e6 * np.array(cpu), samples, seq, phases


def bench(name: str, target: int = 23, runs: int = 3) -> None:
    """Time one boom and print its rows: the default sequence (QP IK) against the closed-form IK
    as the baseline, alternating runs in the same process."""
    boom = breaker.load_boom(name)
    site = default_site(name)
    rows: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {
        "QP IK (default)": [], "QP IK, general code": [], "closed form (baseline)": []
    }  # fmt: skip
    seq = None
    samples: list = []
    default = default_ik(boom, site, SequenceConfig())
    assert isinstance(default, QpPoseSolver)
    floor = None if default.qp.floor is None else default.qp.floor.z_min
    for _ in range(runs):
        c, ct, samples, seq, phases = run_cycles(boom, site, target, None)
        rows["QP IK (default)"].append((c, ct))
        general = QpPoseSolver(boom, default.q_start, default.dt, floor, seed=default.seed, fused=False)
        c, ct, *_ = run_cycles(boom, site, target, general)
        rows["QP IK, general code"].append((c, ct))
        c, ct, *_ = run_cycles(boom, site, target, ClosedFormIK(boom))
        rows["closed form (baseline)"].append((c, ct))
    assert seq is not None
    print(f"{name}: full control cycle (BreakingSequence.step), {runs} alternating runs rest -> target {target} -> standby")
    print("  target: median <= 100 us, p99 <= 300 us with the QP IK in the loop (issue 16)")
    print(f"  {'IK':<24}{'cycles':>7}{'median us':>10}{'p99 us':>9}{'CPU median':>11}{'CPU p99':>9}")
    for label, results in rows.items():
        for c, ct in results:
            print(f"  {label:<24}{c.size:>7}{np.median(c):>10.1f}{np.percentile(c, 99):>9.1f}"
                  f"{np.median(ct):>11.1f}{np.percentile(ct, 99):>9.1f}")
    # the runs repeat the same cycles (same seed): a cycle's least CPU time over the runs is its
    # own cost without the preemptions and cache evictions of a shared machine (its tail is the
    # code's own, not the load's)
    print(f"  {'least CPU of each cycle over the runs':<40}{'median':>8}{'p99':>8}{'p99.9':>8}{'max':>8}")
    for label, results in rows.items():
        if len({ct.size for _, ct in results}) == 1:
            least = np.min(np.stack([ct for _, ct in results]), axis=0)
            print(f"  {label:<40}{np.median(least):>8.1f}{np.percentile(least, 99):>8.1f}"
                  f"{np.percentile(least, 99.9):>8.1f}{least.max():>8.0f}")
    # the worst cycles of the default: the phase entries that plan a move
    default_runs = rows["QP IK (default)"]
    if len({ct.size for _, ct in default_runs}) == 1:
        least = np.min(np.stack([ct for _, ct in default_runs]), axis=0)
        worst = np.argsort(least)[::-1][:5]
        print(f"  max cycle (least CPU over the runs) {least.max():.0f} us; the five worst: "
              + ", ".join(f"{least[k]:.0f} us ({phases[k]})" for k in worst))
        entries = [k for k, ph in enumerate(phases) if "->" in ph]
        print("  phase entries: " + ", ".join(f"{phases[k]} {least[k]:.0f} us" for k in entries))
    qp = [float(np.median(ct)) for _, ct in rows["QP IK (default)"]]
    gen = [float(np.median(ct)) for _, ct in rows["QP IK, general code"]]
    cf = [float(np.median(ct)) for _, ct in rows["closed form (baseline)"]]
    print(f"  CPU median ratio QP / closed form: {' '.join(f'{a / b:.2f}' for a, b in zip(qp, cf, strict=True))}")
    print(f"  CPU median ratio QP / QP general code: {' '.join(f'{a / b:.2f}' for a, b in zip(qp, gen, strict=True))}")

    # parts on a recorded sample in contact
    s = samples[len(samples) // 2]
    st = boom.state(s.q)
    x = np.array([*st.tool_position, st.pitch])
    e = np.zeros(len(boom.actuators))
    m, d, tool = boom.model, boom.data, boom.tool_frame
    closed = ClosedFormIK(boom)
    tracking = QpPoseSolver(boom, np.array(site.standby_q), 0.01, site.floor_z_m - 0.01)
    q_track = np.asarray(s.q, float)
    offset = np.array([0.0, 0.0, -1e-4])  # a descent of 10 mm/s: the tracking step has work to do

    def track() -> None:
        tracking.reset(q_track)
        tracking.solve(x[:3] + offset, -np.pi, 0.0, False)

    parts = {
        "Boom.state": lambda: boom.state(s.q),
        "force estimate (Eq. 3.3)": lambda: seq.estimator.update(st, s.p1, s.p2),
        "impedance filter": lambda: seq.impedance.step(np.array([0.0, 0.0, 1e3])),
        "IK (QP tracking step)": track,
        "IK (closed form)": lambda: closed.solve(x[:3], float(x[3]), float(s.q[0]), False),
        "actuator controller": lambda: seq.actuator.step(e, e, s.p1, s.p2),
    }

    def raw() -> None:
        pin.computeFrameJacobian(m, d, s.q, tool, W)
        pin.crba(m, d, s.q)
        pin.computeGeneralizedGravity(m, d, s.q)

    print(f"  raw Pinocchio FK+Jacobian+CRBA+gravity {median_us(raw):8.1f} us")
    for label, fn in parts.items():
        print(f"  {label:<28}{median_us(fn):8.1f} us")


if __name__ == "__main__":
    for boom_name in ("x88_540r", "mc_compact"):
        bench(boom_name)
