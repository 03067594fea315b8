"""Identification timings: the regressor per sample against RNEA in the same process, and one
full identification (WLS + consistent barrier solve) against the plain least squares it starts
from, on the same synthetic data.

Run: .venv/bin/python benchmarks/identification.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pinocchio as pin

import breaker
from breaker.identification import identify, perturbed_urdf, prepare
from breaker.identification.base_parameters import base_parameters
from breaker.identification.excitation import design_excitation
from breaker.identification.regressor import full_regressor
from breaker.identification.synthetic import synthetic_log
from breaker.model import Boom

try:
    from _timing import median_us
except ImportError:  # run from the repository root
    from benchmarks._timing import median_us


def _median_s(fn, repeat: int = 5) -> float:  # type: ignore[no-untyped-def]
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main() -> None:
    """Print medians and ratios."""
    for name in ("x88_540r", "mc_compact"):
        b = breaker.load_boom(name)
        q, v, a = b.neutral(), 0.1 * b.v_max, 0.1 * np.ones(b.nq)
        t_rnea = median_us(lambda: pin.rnea(b.model, b.data, q, v, a))  # noqa: B023
        t_reg = median_us(lambda: pin.computeJointTorqueRegressor(b.model, b.data, q, v, a))  # noqa: B023
        t_full = median_us(lambda: full_regressor(b, q[None], v[None], a[None]), batches=50, batch=20)  # noqa: B023
        print(f"{name}: rnea {t_rnea:.2f} us, torque regressor {t_reg:.2f} us ({t_reg / t_rnea:.1f} x), "
              f"regressor + friction block (Python) {t_full:.1f} us ({t_full / t_rnea:.0f} x)")
        base = base_parameters(b)
        traj = design_excitation(b, period=10.0, harmonics=5, points=40, maxiter=0, base=base).trajectory
        log = synthetic_log(b, lambda t: (traj.position(t), traj.velocity(t), traj.acceleration(t)), 120.0)  # noqa: B023
        prior = Boom.from_xml(perturbed_urdf(b, 1.2, 1.2))
        data = prepare(prior, log)
        t_prep = _median_s(lambda: prepare(prior, log), 3)  # noqa: B023
        t_id = _median_s(lambda: identify(prior, data, base=base))  # noqa: B023
        t_ls = _median_s(lambda: np.linalg.lstsq(base.reduce(full_regressor(prior, data.q, data.v, data.a, jc=data.jc)[data.row_mask]), data.tau[data.row_mask], rcond=None))  # noqa: B023
        print(f"  120 s log ({len(log)} samples): prepare {t_prep:.2f} s, identify {t_id:.2f} s, "
              f"plain least squares on the same rows {t_ls:.2f} s (identify / LS = {t_id / t_ls:.1f})")


if __name__ == "__main__":
    main()
