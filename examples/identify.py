"""Identify a boom on the simulator and show that the force estimate improves.

Run: .venv/bin/python examples/identify.py [x88_540r|mc_compact] [OUT_DIR]

1. Design a Fourier excitation inside the joint, stroke and velocity limits and above the grid.
2. Run it closed loop on the simulator (noisy encoders and pressure sensors).
3. Identify from the log, starting from a model whose masses and centres of mass are 20 % off.
4. Compare with the simulator's true parameters (its URDF), and run the control layer's
   force estimator with the wrong and the identified model on fresh runs with a known tool
   force: while moving, and held at random postures.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import breaker
from breaker.identification import (
    identify,
    perturbed_urdf,
    prepare,
    urdf_with_inertials,
    write_results,
)
from breaker.identification.excitation import ExcitationLimits, design_excitation
from breaker.identification.experiment import run_excitation
from breaker.identification.force_check import (
    check_force_estimates,
    check_force_estimates_moving,
    workspace_postures,
)
from breaker.model import Boom
from breaker.model.hydraulics import read_hydraulics
from breaker.plants.sim import Simulator


def main() -> None:
    """Excite, identify, compare."""
    name = sys.argv[1] if len(sys.argv) > 1 else "x88_540r"
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(tempfile.mkdtemp()) / "identified"
    true = breaker.load_boom(name)
    limits = ExcitationLimits(velocity_fraction=0.6, joint_margin=0.1)
    design = design_excitation(true, period=10.0, harmonics=5, points=40, maxiter=0, limits=limits)
    print(f"{name}: excitation condition number {design.condition_number:.4g}")
    traj = design.trajectory
    sim = Simulator(true, seed=1, q0=traj.position(np.array([0.0]))[0])
    with sim:
        log = run_excitation(sim, traj, periods=12, lead_in=2.0)
    print(f"simulated {log.time[-1] - log.time[0]:.0f} s, {len(log)} samples")

    prior = Boom.from_xml(perturbed_urdf(true, 1.2, 1.2))
    result = identify(prior, prepare(prior, log))
    print(result.summary())
    identified = Boom.from_xml(urdf_with_inertials(prior, result.bodies, result.friction))
    print("written:", {k: str(v) for k, v in write_results(prior, result.bodies, result.friction, out, result.summary()).items()})

    rng = np.random.default_rng(2)
    peak = np.zeros(true.nq)
    err = {"prior": np.zeros(true.nq), "identified": np.zeros(true.nq)}
    for q in rng.uniform(true.q_lower, true.q_upper, (300, true.nq)):
        g = true.gravity(q)
        peak = np.maximum(peak, np.abs(g))
        err["prior"] = np.maximum(err["prior"], np.abs(prior.gravity(q) - g))
        err["identified"] = np.maximum(err["identified"], np.abs(identified.gravity(q) - g))
    for k, e in err.items():
        print(f"gravity, worst error over the workspace / peak, {k:>10}: {np.array2string(100 * e / np.maximum(peak, 1.0), precision=2)} %")
    for est, act in zip(result.friction, read_hydraulics(true.description).actuators, strict=True):
        f = act.friction
        print(
            f"{est.actuator:<18} Coulomb {est.coulomb:9.4g} (true {f.coulomb:7.4g}, {100 * (est.coulomb / f.coulomb - 1):+5.1f} %)"
            f"  viscous {est.viscous:9.4g} (true {f.viscous:7.4g}, {100 * (est.viscous / f.viscous - 1):+5.1f} %)"
        )

    other = design_excitation(true, period=10.0, harmonics=5, points=40, maxiter=0, limits=limits, seed=5).trajectory
    moving = check_force_estimates_moving(
        true,
        {"prior": prior, "identified": identified, "identified+friction": identified, "true": true},
        other,
        np.array([0.0, 0.0, 20e3]),
        friction={"identified+friction": result.friction},
        seed=11,
    )
    held = check_force_estimates(
        true, {"prior": prior, "identified": identified, "true": true}, workspace_postures(true, 6, seed=3),
        [np.zeros(3), np.array([0.0, 0.0, 30e3])], seed=13,
    )
    for title, check in (("moving, 20 kN up on the tool", moving), ("held at 6 postures, 0 and 30 kN", held)):
        print(f"force estimate RMS error ({title}, {check.samples} samples):")
        for k in check.rms:
            print(f"  {k:<20} |F| {check.rms_norm[k]:8.0f} N   (Fx, Fy, Fz) {np.array2string(check.rms[k], precision=0)} N")


if __name__ == "__main__":
    main()
