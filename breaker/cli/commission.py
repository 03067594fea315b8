"""``breaker commission --boom B (--plant PLANT.urdf | --can) --out DIR``: commission a boom.

Runs the guided, bounded experiment of :mod:`breaker.runs.commission` (rest pressures, each
valve's overlap and flow gain per direction, gravity, friction and pressure sensor offsets) on
the simulator of ``--plant`` (over the virtual CAN bus with ``--can``), or with ``--can`` alone
on the machine behind ``--interface``/``--channel``. Writes ``<boom>_commissioned.urdf``,
``commission.json`` and ``commission.txt`` into DIR. Refuses, in one line and exit 1, a boom
not in a safe start pose or a value outside physics; any implausible sample stops it with the
valves neutral.
"""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from typing import Any

import numpy as np

from breaker.cli._args import finite
from breaker.errors import InvalidParameter
from breaker.model import DEFAULT_BOOM, load_boom

NAME = "commission"
HELP = "commission a boom: sensor offsets, valve overlaps and flow gains, gravity and friction; a calibrated URDF"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker commission``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path (the nominal model)")
    parser.add_argument("--site", metavar="FILE", help="site TOML (grid height); the shipped site of the boom by default")
    parser.add_argument("--plant", metavar="PLANT.urdf", help="commission the simulator of this URDF (a perturbed or real-plant boom)")
    parser.add_argument("--can", action="store_true", help="over CAN: with --plant the simulator on the virtual bus, else the machine")
    parser.add_argument("--interface", default="socketcan", help="with --can alone: python-can interface")
    parser.add_argument("--channel", default="can0", help="with --can alone: interface channel")
    parser.add_argument("--start-q", type=finite, nargs="+", metavar="RAD",
                        help="with --plant: the simulator's start pose (rad); a safe one by default")
    parser.add_argument("--seed", type=int, default=0, help="with --plant: sensor noise seed")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")


def run(args: argparse.Namespace) -> int:
    """Commission, print the report, write the files; exit 0 when every step passed."""
    from breaker.cli.run import boom_and_site
    from breaker.plants.can import CanConfig, CanPlant, virtual_can
    from breaker.plants.sim import SimConfig, Simulator
    from breaker.runs.commission import commission, start_pose
    from breaker.runs.commission_report import report_data, report_text, write_outputs

    boom, site = boom_and_site(args.boom, args.site)
    if args.plant is None and not args.can:
        raise InvalidParameter("--plant/--can", None, "one of --plant PLANT.urdf (simulator) or --can (the machine)")
    if args.start_q is not None and args.plant is None:
        raise InvalidParameter("--start-q", args.start_q, "only with --plant (the machine starts where it stands)")
    plant_cm: Any
    if args.plant is not None:
        plant_boom = load_boom(args.plant)
        if plant_boom.nq != boom.nq or len(plant_boom.actuators) != len(boom.actuators):
            raise InvalidParameter("--plant", args.plant, f"a boom with the controller's {boom.nq} joints and actuators")
        q0 = start_pose(boom) if args.start_q is None else np.array(args.start_q, float)
        if q0.shape != (boom.nq,):
            raise InvalidParameter("--start-q", args.start_q, f"{boom.nq} joint angles (rad)")
        sim = Simulator(plant_boom, SimConfig(grid_top_z=site.grid_top_z_m), q0=q0, seed=args.seed)
        plant_cm = (sim, virtual_can(sim) if args.can else nullcontext(sim))
    else:
        driver = CanPlant(boom, CanConfig(interface=args.interface, channel=args.channel))
        plant_cm = (driver, nullcontext(driver))
    owner, context = plant_cm
    with owner, context as plant:
        result = commission(plant, boom, site.grid_top_z_m, progress=lambda step: print(f"commission: {step}", flush=True))
    print(report_text(report_data(result)))
    for kind, path in write_outputs(result, args.out).items():
        print(f"wrote {kind}: {path}")
    return 0
