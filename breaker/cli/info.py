"""``breaker info PATH.urdf [--json]``: a boom's model summary."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from breaker.cli._args import finite
from breaker.model import Boom

NAME = "info"
HELP = "print a boom's summary: joints, limits, actuators, strokes, holding forces"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker info``."""
    parser.add_argument("urdf", help="path of the URDF file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--q",
        type=finite,
        nargs="+",
        metavar="RAD",
        help="posture (rad, one per joint); default mid-range",
    )


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a human-readable table."""
    lines = [
        f"boom {summary['name']}  ({summary['path']}), moving mass {summary['mass_kg']:.0f} kg"
    ]
    lines.append(f"{'joint':<12}{'lower':>10}{'upper':>10}  rad   {'v_max':>7} rad/s")
    for j in summary["joints"]:
        lines.append(
            f"{j['name']:<12}{j['lower_rad']:>10.4f}{j['upper_rad']:>10.4f}        {j['velocity_rad_s']:>7.3f}"
        )
    posture = summary["posture"]
    lines.append("")
    w = max(18, 2 + max(len(a["name"]) for a in summary["actuators"]))
    lines.append(
        f"{'actuator':<{w}}{'kind':<9}{'joint':<9}{'stroke range':>20}{'A1':>10}{'A2':>10}"
        f"{'stroke':>10}{'hold force':>13}"
    )
    for k, a in enumerate(summary["actuators"]):
        unit = "m" if a["kind"] == "cylinder" else "rad"
        area = "m^2" if a["kind"] == "cylinder" else "m^3/rad"
        force = "N" if a["kind"] == "cylinder" else "N m"
        rng = f"{a['stroke_min']:.3f}..{a['stroke_max']:.3f} {unit}"
        lines.append(
            f"{a['name']:<{w}}{a['kind']:<9}{a['joint']:<9}{rng:>20}{a['area_1_m2']:>10.3g}"
            f"{a['area_2_m2']:>10.3g}{posture['strokes'][k]:>10.4f}{posture['holding_force'][k]:>11.4g} {force}"
            f"  ({area})"
        )
    lines.append("")
    q = np.array(posture["q_rad"])
    lines.append(f"posture q = {np.array2string(q, precision=4)} rad")
    lines.append(
        f"tool tip {np.array2string(np.array(posture['tool_position_m']), precision=4)} m, "
        f"pitch {posture['tool_pitch_rad']:.4f} rad"
    )
    lines.append(
        f"gravity torques G(q) = {np.array2string(np.array(posture['gravity_torque_nm']), precision=1)} N m"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the summary."""
    boom = Boom.from_urdf(args.urdf)
    q = None if args.q is None else np.array(args.q)
    if q is not None:
        if q.shape != (boom.nq,):
            raise ValueError(f"--q needs {boom.nq} values (one per joint), got {q.size}")
        boom.check_joint_limits(q)
    summary = boom.summary(q)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
