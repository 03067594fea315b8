"""Median time of one QP IK control step: breaker's QpIK against pink, same URDF, same task.

The task, for both: tool tip to a grid cell (position), tool axis vertical (pink: a FrameTask
whose orientation cost acts only on the two axes normal to the tool axis, which is what our
AxisTask does), a weak posture task, joint position and velocity limits, dt = 10 ms. Ours also
enforces the cylinder stroke limits through J_c and a virtual floor (pink has neither), and
checks every step's end point exactly.

Each IK runs the same sequence of control cycles: the boom moving from standby toward cell 11
(the q of each cycle is the previous step's result), repeated. pink runs with each installed
QP solver and the fastest is the baseline. Then the QP backends of breaker are timed alone on
the QPs recorded from our run, with their constraint violation before our exact check.

Run: ``.venv/bin/python benchmarks/ik.py``
"""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import breaker
from breaker.kinematics import QpIK, available_backends, make_backend
from breaker.model import default_site, urdf_path

DT = 0.01
CYCLES = 300
REPEATS = 5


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


def main() -> None:
    """Print the medians and ratios."""
    warnings.simplefilter("ignore")  # qpsolvers' sparse-conversion notes for OSQP
    boom = breaker.load_boom("x88_540r")
    site = default_site("x88_540r")
    q0 = np.array(site.standby_q)
    target = site.cell_target(11, site.rock_top_z_m)

    # ---------------------------------------------------------------- ours
    ours: dict[str, float] = {}
    for name in ("daqp", "quadprog", "proxqp", "osqp"):
        if name not in available_backends():
            continue
        ik = QpIK.vertical(boom, floor_z=site.floor_z_m, solver=name)
        ik.position.set_target(target)  # type: ignore[union-attr]
        ours[name] = _median_us(lambda q, ik=ik: ik.step(q, DT).q_next, q0)
    default = QpIK.vertical(boom, floor_z=site.floor_z_m).backend.name

    # ---------------------------------------------------------------- pink
    import pink
    import qpsolvers
    from pink.tasks import FrameTask, PostureTask

    model = pin.buildModelFromUrdf(str(urdf_path("x88_540r")))
    data = model.createData()
    tool = "tool_tip"
    # target pose: the vertical pose at the target (closed form), so the task is consistent
    from breaker.kinematics import ClosedFormIK

    q_goal = ClosedFormIK(boom).solve(target)
    pin.framesForwardKinematics(model, data, q_goal)
    goal = data.oMf[model.getFrameId(tool)].copy()
    frame_task = FrameTask(
        tool, position_cost=1.0, orientation_cost=[0.0, 100.0, 100.0]
    )  # tool axis = local x
    frame_task.set_target(goal)
    posture = PostureTask(cost=1e-3)
    config = pink.Configuration(model, data, q0)
    posture.set_target(boom.neutral())
    pink_times: dict[str, float] = {}
    for solver in ("daqp", "quadprog", "proxqp", "osqp"):
        if solver not in qpsolvers.available_solvers:
            continue

        opts = {"polishing": False} if solver == "osqp" else {}

        def pink_step(q: np.ndarray, solver: str = solver, opts: dict = opts) -> np.ndarray:
            config.update(q)
            v = pink.solve_ik(
                config,
                [frame_task, posture],
                DT,
                solver=solver,
                damping=1e-8,
                safety_break=False,
                **opts,
            )
            return np.asarray(config.integrate(v, DT))

        pink_times[solver] = _median_us(pink_step, q0)
    pink_best = min(pink_times, key=pink_times.__getitem__)

    # ---------------------------------------------------------------- QP backends alone
    ik = QpIK.vertical(boom, floor_z=site.floor_z_m, solver="daqp")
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
    print(f"  {'pink ' + pink.__version__ + ' solve_ik':<34}{'median us':>10}")
    for name, t in pink_times.items():
        mark = "  <- fastest" if name == pink_best else ""
        print(f"  {'  solver ' + name:<34}{t:>10.1f}{mark}")
    t_ours, t_pink = ours[default], pink_times[pink_best]
    print(
        f"ratio ours/pink = {t_ours:.1f} / {t_pink:.1f} = {t_ours / t_pink:.3f}  "
        f"(target <= 0.5; ours {'under' if t_ours < 50 else 'OVER'} the 50 us target)"
    )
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
