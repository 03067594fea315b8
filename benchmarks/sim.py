"""Real-time factor of the hydraulic simulator on a 60 s closed-valve-command scenario.

For each boom: the simulator (fast path and, as a baseline, the general matrix path) runs 60 s
of simulated time with every spool commanded to neutral, sensors on (and, for information, the
tool held on a rock with the hammer on: the contact path); beside it, in the same
process, the raw Pinocchio ABA calls that the same number of physics steps need. Medians of a
few repeats; the real-time factor from wall time and, beside it, from CPU time (less sensitive to
other processes on a shared machine; its median and its best repeat, the least inflated by the
load). Then the growth with the joints (chain booms of 4 to 10
joints). Run: ``.venv/bin/python benchmarks/sim.py``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _chains import chain_boom
from _timing import interleaved_us

import breaker
from breaker.model import boom_names
from breaker.model.resources import urdf_dir
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.plants.sim import circuit_kernels as kern
from breaker.plants.sim.circuit import Circuit
from breaker.plants.sim.integrator import FastIntegrator
from breaker.signals import Command

SIM_TIME = 60.0
REPEATS = 3


def run_sim(
    boom: breaker.Boom, config: SimConfig, seconds: float, on_rock: bool = False
) -> tuple[float, float, int, bool]:
    """Wall and CPU time (s) of ``seconds`` of closed-valve simulation, the steps taken and
    whether the fast path ran (a boom whose ``J_c`` is not diagonal takes the general one).

    With ``on_rock`` the tool is pushed onto an unbreakable rock with the hammer on (the
    contact path of every step).
    """
    rocks = []
    if on_rock:
        x, y, z = boom.tool_position(boom.neutral())
        rocks = [Rock(float(x), float(y), float(z) - 0.002, break_time=1e9)]
    sim = Simulator(boom, config=config, seed=1, initial_pressures="tank", rocks=rocks)
    if on_rock:
        sim.set_tool_force([0.0, 0.0, -3.0e4])
    command = Command(np.zeros(len(boom.actuators)), hammer_on=on_rock, enable=True)
    cycles = round(seconds / sim.control_period)
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(cycles):
        sim.read()
        sim.write(command)
        sim.advance()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    steps = round(sim.time / sim.physics_step)
    fast_taken = isinstance(sim._integrator, FastIntegrator)
    sim.close()
    return wall, cpu, steps, fast_taken


def run_aba(boom: breaker.Boom, steps: int) -> float:
    """Wall time (s) of ``steps`` raw ABA calls on the boom's model."""
    model = pin.Model(boom.model)
    data = model.createData()
    q = boom.neutral()
    v = np.full(boom.nq, 0.01)
    tau = boom.gravity(q)
    start = time.perf_counter()
    for _ in range(steps):
        pin.aba(model, data, q, v, tau)
    return time.perf_counter() - start


def main() -> None:
    print(f"hydraulic simulator, {SIM_TIME:.0f} s closed-valve scenario, median of {REPEATS}")
    header = (
        f"{'boom':<11} {'path':<8} {'step ms':>7} {'steps':>6} {'wall s':>7} {'x real time':>11} "
        f"{'(CPU)':>7} {'(CPU best)':>10} {'ABA wall s':>10} {'ABA share':>9}  target (CPU median)"
    )
    print("targets (issue 16): >= 100x real time (CPU) on the fast and the general path, >= 40x on rock")
    print(header)
    print("(* the boom's J_c is not diagonal: the general path ran)")
    # the shipped booms (the real-boom physics off) and the thesis plant (hoses, notches,
    # per-direction gains, backlash, command delay on)
    plants = {name: urdf_dir() / f"{name}.urdf" for name in boom_names()}
    plants["thesis_boom"] = urdf_dir() / "plants" / "thesis_boom.urdf"
    for name, path in plants.items():
        boom = breaker.Boom.from_urdf(path)
        for label, fast, on_rock in (("fast", True, False), ("general", False, False), ("on rock", True, True)):
            config = SimConfig(fast_path=fast)
            seconds = SIM_TIME if fast and not on_rock else SIM_TIME / 6.0
            runs = [run_sim(boom, config, seconds, on_rock) for _ in range(REPEATS)]
            wall = statistics.median(r[0] for r in runs) * SIM_TIME / seconds
            cpu = statistics.median(r[1] for r in runs) * SIM_TIME / seconds
            best = min(r[1] for r in runs) * SIM_TIME / seconds  # the least load-inflated repeat
            steps = round(runs[0][2] * SIM_TIME / seconds)
            aba = statistics.median(run_aba(boom, steps) for _ in range(REPEATS))
            if fast and not runs[0][3]:
                label += "*"
            target = 40.0 if on_rock else 100.0
            verdict = "met" if SIM_TIME / cpu >= target else "NOT MET"
            print(
                f"{name:<11} {label:<8} {config.physics_step * 1e3:7.2f} {steps:6d} {wall:7.3f} "
                f"{SIM_TIME / wall:11.1f} {SIM_TIME / cpu:7.1f} {SIM_TIME / best:10.1f} {aba:10.3f} {aba / wall:9.1%}"
                f"  >= {target:.0f} {verdict}"
            )


def _time_circuit(c: Circuit, fast: bool, forces_in: list[np.ndarray], settle_in: list[np.ndarray]) -> dict[str, float]:
    """us per call of forces + settle, compiled and Python, interleaved (the state copied per call)."""
    p, x, xd, u, a, b, d = settle_in

    def compiled() -> None:
        kern.forces(c.K, c.R, c.W, *forces_in, c.tau, c.armature, fast)
        kern.settle(c.K, c.R, c.W, p.copy(), x.copy(), xd.copy(), u, a, b, d, fast)

    lists = [v.tolist() for v in forces_in]

    def python() -> None:
        c.forces(*lists)
        c.settle(p.tolist(), x.tolist(), xd.tolist(), u.tolist(), a.tolist(), b.tolist(), d.tolist())

    return interleaved_us({"compiled": compiled, "python": python}, batches=60)


def circuit_kernels() -> None:
    """The circuit's step (forces, then settle) compiled beside its Python reference kernels
    (``Circuit.forces``/``Circuit.settle``) on the state of a moving run, interleaved in the same
    process. (The reference now reads and writes the array-backed work rows, which makes it
    slower than the list-based code main ran before the compiled kernels: about 8 us there.)"""
    print("circuit step (forces + settle), us per physics step: compiled beside the Python reference")
    print(f"{'boom':<11} {'path':<8} {'compiled':>8} {'Python':>8} {'ratio':>6}")
    for name in ("x88_540r", "thesis_boom", "ql_twin"):
        boom = breaker.Boom.from_urdf(urdf_dir() / ("plants" if name == "thesis_boom" else "") / f"{name}.urdf")
        for fast in (True, False):
            sim = Simulator(boom, config=SimConfig(fast_path=fast), seed=1)
            if fast and not isinstance(sim._integrator, FastIntegrator):
                continue
            u = np.resize([0.4, -0.3, 0.5, -0.2, 0.3], len(boom.actuators))
            for _ in range(20):
                sim.write(Command(u, enable=True))
                sim.advance()
            c, st, m = sim.circuit, sim._state, sim.circuit.m
            if fast:
                forces_in = [st.x.copy(), st.p.copy(), st.q.copy(), st.v.copy(), st.v.copy()]
                settle_in = [st.p, st.x, st.xd, st.u.copy(), np.zeros(boom.nq), st.q.copy(), st.v.copy()]
            else:
                c_mid, jc = boom.strokes_and_jacobian(st.q)
                forces_in = [st.x.copy(), st.p.copy(), c_mid, jc @ st.v, boom.strokes_closed_form(st.q)]
                settle_in = [st.p, st.x, st.xd, st.u.copy(), np.zeros(m), np.zeros(m), np.zeros(m)]
            t = _time_circuit(c, fast, forces_in, settle_in)
            label = "fast" if fast else "general"
            print(f"{name:<11} {label:<8} {t['compiled']:8.2f} {t['python']:8.2f} {t['compiled'] / t['python']:6.2f}")
            sim.close()


def growth() -> None:
    """The real-time factor (CPU) on chain booms of 4 to 10 joints (motors only, so both paths
    apply), 10 s of closed-valve simulation each, median of REPEATS."""
    seconds = SIM_TIME / 6.0
    print(f"growth with the joints: chain booms (benchmarks/_chains.py), {seconds:.0f} s, x real time from CPU time")
    print(f"{'joints':>6} {'fast':>7} {'general':>8} {'ABA share (fast)':>17}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(4, 11):
            boom = chain_boom(n, Path(tmp))[0]
            row = []
            for fast in (True, False):
                runs = [run_sim(boom, SimConfig(fast_path=fast), seconds) for _ in range(REPEATS)]
                row.append((statistics.median(r[1] for r in runs), statistics.median(r[0] for r in runs), runs[0][2]))
            aba = statistics.median(run_aba(boom, row[0][2]) for _ in range(REPEATS))
            print(f"{n:>6} {seconds / row[0][0]:7.1f} {seconds / row[1][0]:8.1f} {aba / row[0][1]:17.1%}")


if __name__ == "__main__":
    main()
    circuit_kernels()
    growth()
