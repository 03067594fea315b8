"""Median time of one QP IK control step: breaker's QpIK against pink, same URDF, same task.

The task, for both: tool tip to a grid cell (position), tool axis vertical (pink: a FrameTask
whose orientation cost acts only on the two axes normal to the tool axis, which is what our
AxisTask does), a weak posture task, joint position and velocity limits, dt = 10 ms. Ours also
enforces the cylinder stroke limits through J_c and a virtual floor (pink has neither), and
checks every step's end point exactly.

Ours runs the fused step (the default, breaker/kinematics/fused_step.py) on each backend and,
as a second in-process baseline, the general code (``fused=False``) on the default backend.
Each IK runs the same sequence of control cycles: the boom moving from standby toward cell 11
(the q of each cycle is the previous step's result), repeated. pink runs with each installed
QP solver and the fastest is the baseline. Then the QP backends of breaker are timed alone on
the QPs recorded from our run, with their constraint violation before our exact check.

Run: ``.venv/bin/python benchmarks/ik.py``
"""

from __future__ import annotations

import logging
import statistics
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from _chains import chain_boom

import breaker
from breaker.kinematics import (
    ClosedFormIK,
    QpIK,
    available_backends,
    default_backend_name,
    make_backend,
)
from breaker.model import Boom, default_site, urdf_path

DT = 0.01
CYCLES = 300
REPEATS = 5
PINK_SOLVERS = ("daqp", "quadprog", "proxqp", "osqp")
#: Tool tip target of the chain booms (m).
CHAIN_TARGET = (3.0, 0.5, 0.8)


def _median_us(fn: Callable[[np.ndarray], np.ndarray], q0: np.ndarray) -> float:
    """Median wall time (us) of ``fn(q) -> q_next`` over REPEATS x CYCLES chained calls."""
    times = []
    for _ in range(REPEATS):
        q = q0.copy()
        for _ in range(CYCLES):
            t = time.perf_counter_ns()
            q = fn(q)
            times.append(time.perf_counter_ns() - t)
    return statistics.median(times) / 1e3


def _ours(
    boom: Boom, q0: np.ndarray, target: np.ndarray, floor_z: float, solvers: tuple[str, ...], fused: bool = True
) -> dict[str, float]:
    """Median step (us) of our QpIK on each backend (the fused step, or the general code)."""
    out: dict[str, float] = {}
    for name in solvers:
        if name not in available_backends():
            continue
        ik = QpIK.vertical(boom, floor_z=floor_z, solver=name, fused=fused)
        ik.position.set_target(target)  # type: ignore[union-attr]
        out[name] = _median_us(lambda q, ik=ik: ik.step(q, DT).q_next, q0)
    return out


def _pink(urdf: Path, q0: np.ndarray, q_goal: np.ndarray, q_posture: np.ndarray, solvers: tuple[str, ...]) -> dict[str, float]:
    """Median step (us) of pink's solve_ik on the same URDF and task, per QP solver."""
    import pink
    import qpsolvers
    from pink.tasks import FrameTask, PostureTask

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    tool = "tool_tip"
    # target pose: the vertical pose at the target, so the task is consistent
    pin.framesForwardKinematics(model, data, q_goal)
    goal = data.oMf[model.getFrameId(tool)].copy()
    frame_task = FrameTask(tool, position_cost=1.0, orientation_cost=[0.0, 100.0, 100.0])  # tool axis = local x
    frame_task.set_target(goal)
    posture = PostureTask(cost=1e-3)
    config = pink.Configuration(model, data, q0)
    posture.set_target(q_posture)
    out: dict[str, float] = {}
    for solver in solvers:
        if solver not in qpsolvers.available_solvers:
            continue
        opts = {"polishing": False} if solver == "osqp" else {}

        def pink_step(q: np.ndarray, solver: str = solver, opts: dict = opts) -> np.ndarray:
            config.update(q)
            v = pink.solve_ik(config, [frame_task, posture], DT, solver=solver, damping=1e-8, safety_break=False, **opts)
            return np.asarray(config.integrate(v, DT))

        try:
            out[solver] = _median_us(pink_step, q0)
        except pink.exceptions.NoSolutionFound:
            continue  # (a solver that fails on the run is not a baseline)
    return out


def growth() -> None:
    """Ours (default backend) against pink's fastest on chain booms of 4 to 10 joints."""
    print(f"growth with the joints: chain booms (benchmarks/_chains.py), neutral -> {CHAIN_TARGET} m, floor z = 0")
    print(f"  {'n':>3}{'ours us':>10}{'general us':>12}{'pink best us':>14}{'ratio':>8}   pink solver")
    default = default_backend_name()
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(4, 11):
            boom, urdf = chain_boom(n, Path(tmp))
            q0 = boom.neutral()
            target = np.array(CHAIN_TARGET)
            ours = _ours(boom, q0, target, 0.0, (default,))[default]
            general = _ours(boom, q0, target, 0.0, (default,), fused=False)[default]
            q_goal = QpIK.vertical(boom, floor_z=0.0).solve(target, q0).q
            pink_times = _pink(urdf, q0, q_goal, boom.neutral(), PINK_SOLVERS)
            if not pink_times:
                print(f"  {n:>3}{ours:>10.1f}   (every pink solver failed)")
                continue
            best = min(pink_times, key=pink_times.__getitem__)
            print(f"  {n:>3}{ours:>10.1f}{general:>12.1f}{pink_times[best]:>14.1f}{ours / pink_times[best]:>8.3f}   {best}")


def main() -> None:
    """Print the medians and ratios."""
    warnings.simplefilter("ignore")  # qpsolvers' sparse-conversion notes for OSQP
    logging.disable(logging.WARNING)  # pink's notes on its own limit overshoots (osqp)
    boom = breaker.load_boom("x88_540r")
    site = default_site("x88_540r")
    q0 = np.array(site.standby_q)
    target = site.cell_target(11, site.rock_top_z_m)

    ours = _ours(boom, q0, target, site.floor_z_m, ("daqp", "quadprog", "proxqp", "osqp"))
    general = _ours(boom, q0, target, site.floor_z_m, (default_backend_name(),), fused=False)
    default = default_backend_name()
    q_goal = ClosedFormIK(boom).solve(target)
    pink_times = _pink(urdf_path("x88_540r"), q0, q_goal, boom.neutral(), PINK_SOLVERS)
    pink_best = min(pink_times, key=pink_times.__getitem__)
    import pink

    # ---------------------------------------------------------------- QP backends alone
    # recorded on the general code, which hands every QP to backend.solve (the same QPs)
    ik = QpIK.vertical(boom, floor_z=site.floor_z_m, solver="daqp", fused=False)
    problems = []
    real_solve = ik.backend.solve

    def record(
        H: np.ndarray,
        c: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        lb: np.ndarray | None,
        ub: np.ndarray | None,
    ) -> np.ndarray | None:
        problems.append((H.copy(), c.copy(), G.copy(), h.copy(), lb, ub))
        return real_solve(H, c, G, h, lb, ub)

    ik.backend.solve = record  # type: ignore[method-assign]
    q = q0.copy()
    for _ in range(CYCLES):
        q = ik.step(q, DT, target).q_next
    backend_rows = []
    for name in ("daqp", "quadprog", "proxqp", "osqp", "qpsolvers:daqp", "qpsolvers:quadprog"):
        if name not in available_backends():
            continue
        be = make_backend(name)
        times = []
        worst = 0.0
        for _ in range(REPEATS):
            for H, c, G, h, lb, ub in problems:
                t = time.perf_counter_ns()
                x = be.solve(H, c, G, h, lb, ub)
                times.append(time.perf_counter_ns() - t)
                if x is not None:
                    worst = max(worst, float(np.max(G @ x - h)))
                    if lb is not None and ub is not None:
                        worst = max(worst, float(np.max(lb - x)), float(np.max(x - ub)))
        backend_rows.append((name, statistics.median(times) / 1e3, worst))

    # ---------------------------------------------------------------- report
    print(
        f"QP IK control step, boom x88_540r, dt {DT * 1e3:.0f} ms, {REPEATS} x {CYCLES} cycles standby -> cell 11"
    )
    print(f"  {'breaker QpIK (ours)':<34}{'median us':>10}")
    for name, t in ours.items():
        mark = "  <- default" if name == default else ""
        print(f"  {'  backend ' + name:<34}{t:>10.1f}{mark}")
    for name, t in general.items():
        print(f"  {'  backend ' + name + ', general code':<34}{t:>10.1f}  (fused=False)")
    print(f"  {'pink ' + pink.__version__ + ' solve_ik':<34}{'median us':>10}")
    for name, t in pink_times.items():
        mark = "  <- fastest" if name == pink_best else ""
        print(f"  {'  solver ' + name:<34}{t:>10.1f}{mark}")
    t_ours, t_pink = ours[default], pink_times[pink_best]
    print(f"ratio ours/pink = {t_ours:.1f} / {t_pink:.1f} = {t_ours / t_pink:.3f}  (target <= 0.35, issue 16)")
    print()
    n_box = 0 if problems[0][4] is None else problems[0][4].size
    print(
        f"QP backends alone on the {len(problems)} QPs of our run "
        f"({problems[0][2].shape[0]} rows + {n_box} variable bounds, n = {boom.nq}):"
    )
    print(f"  {'backend':<22}{'median us':>10}{'max violation':>16}")
    for name, t, worst in backend_rows:
        print(f"  {name:<22}{t:>10.2f}{worst:>16.2e}")


if __name__ == "__main__":
    main()
    print()
    growth()
