"""``breaker identify LOG [--boom PATH] [--out DIR]``: identify inertials and friction from a log.

LOG is a CAN traffic log recorded by the CAN driver (``.blf``, ``.asc``, ``.log`` ...; decoded
with the boom's DBC) or an experiment log (``.npz``). With ``--simulate`` the excitation is
first designed and run on the simulator (over the virtual CAN bus when LOG has a CAN suffix)
and LOG is written, then identified. Writes ``<boom>_identified.urdf``,
``<boom>_friction.toml`` and a report into DIR.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from breaker.cli._args import positive
from breaker.errors import IdentificationError
from breaker.identification import FilterSettings, identify, prepare, write_results
from breaker.identification.excitation import ExcitationLimits, design_excitation
from breaker.identification.log import ExperimentLog
from breaker.model import Boom, boom_names, load_boom

NAME = "identify"
HELP = "identify a boom's inertial and friction parameters from a CAN or simulator log"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker identify``."""
    parser.add_argument("log", help="the log: CAN traffic (.blf/.asc/.log) or experiment (.npz)")
    parser.add_argument(
        "--boom",
        help=f"the prior model: a URDF path or a shipped boom ({', '.join(boom_names())}); "
        "default: the boom named in an .npz log",
    )
    parser.add_argument("--out", default="identified", help="output directory (default: identified)")
    parser.add_argument("--directional", action="store_true", help="separate friction for extension and retraction")
    parser.add_argument("--torque-difference", action="store_true", help="regress on tau_i - tau_{i+1} (thesis 2.2)")
    parser.add_argument("--cutoff", type=positive, default=FilterSettings.cutoff_hz, metavar="HZ", help="low-pass corner (Hz)")
    parser.add_argument(
        "--simulate",
        action="store_true",
        help="first run an optimised excitation on the simulator and record LOG (over virtual CAN for CAN suffixes)",
    )
    parser.add_argument("--periods", type=int, default=12, help="with --simulate: excitation periods (10 s each)")
    parser.add_argument("--seed", type=int, default=0, help="with --simulate: sensor noise seed")
    parser.add_argument(
        "--optimise", type=int, default=0, metavar="N",
        help="with --simulate: SLSQP iterations on the condition number (0: the scaled random start)",
    )


def _boom(arg: str | None, log: ExperimentLog | None) -> Boom:
    name = arg or (log.boom if log is not None else "")
    if not name:
        raise IdentificationError("option '--boom'", "is needed for this log (it names no boom)")
    return load_boom(name) if not name.endswith(".urdf") else Boom.from_urdf(name)


def simulate(boom: Boom, path: Path, periods: int, seed: int, optimise: int = 0) -> None:
    """Design an excitation, run it on the simulator and record ``path``."""
    from contextlib import nullcontext

    from breaker.identification.experiment import run_excitation
    from breaker.plants.can import virtual_can
    from breaker.plants.sim import Simulator

    design = design_excitation(
        boom, period=10.0, harmonics=5, points=40, maxiter=optimise, limits=ExcitationLimits(velocity_fraction=0.6, joint_margin=0.1)
    )
    q0 = design.trajectory.position(np.array([0.0]))[0]
    can = path.suffix != ".npz"
    sim = Simulator(boom, seed=seed, q0=q0)
    with sim, virtual_can(sim, log_path=str(path)) if can else nullcontext(sim) as plant:
        log = run_excitation(plant, design.trajectory, periods=periods, lead_in=2.0)
    if not can:
        log.save(path)
    print(f"excitation: condition number {design.condition_number:.4g}, {len(log)} samples recorded to {path}")


def run(args: argparse.Namespace) -> int:
    """Identify and write the results."""
    from breaker.identification.experiment import load_log  # layer 4 (plants): only when run

    path = Path(args.log)
    if args.simulate:
        existed = path.exists()
        try:
            simulate(_boom(args.boom, None), path, args.periods, args.seed, args.optimise)
        except BaseException:
            if not existed:  # no half-written log left behind
                path.unlink(missing_ok=True)
            raise
    pre = ExperimentLog.load(path) if path.suffix == ".npz" else None
    boom = _boom(args.boom, pre)
    log = pre if pre is not None else load_log(boom, path)
    data = prepare(boom, log, FilterSettings(cutoff_hz=args.cutoff))
    result = identify(boom, data, directional=args.directional, torque_difference=args.torque_difference)
    report = result.summary()
    print(report)
    for kind, p in _write_all_or_nothing(boom, result, Path(args.out), report).items():
        print(f"wrote {kind}: {p}")
    return 0


def _write_all_or_nothing(boom: Boom, result: Any, out: Path, report: str) -> dict[str, Path]:
    """The results written into a temporary folder beside ``out``, then moved into it: a
    failure part-way leaves no partial file in ``out``."""
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=parent, prefix=f".{out.name}-partial-") as tmp:
        written = write_results(boom, result.bodies, result.friction, tmp, report)
        out.mkdir(parents=True, exist_ok=True)
        for src in sorted(Path(tmp).rglob("*")):
            if src.is_file():
                dest = out / src.relative_to(tmp)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dest)
        return {kind: out / p.relative_to(tmp) for kind, p in written.items()}
