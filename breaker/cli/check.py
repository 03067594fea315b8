"""``breaker check PATH.urdf``: validate a boom description."""

from __future__ import annotations

import argparse

from breaker.model import Boom

NAME = "check"
HELP = "validate a boom URDF and its breaker: metadata (one line, exit 0 or 1)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker check``."""
    parser.add_argument("urdf", help="path of the URDF file")


def run(args: argparse.Namespace) -> int:
    """Validate; print one OK line."""
    boom = Boom.from_urdf(args.urdf)
    print(
        f"OK {args.urdf}: boom '{boom.name}', {boom.nq} joints ({', '.join(boom.joint_names)}), "
        f"{len(boom.actuators)} actuators"
    )
    return 0
