"""``breaker demo``: the main job on the default boom (``make demo``)."""

from __future__ import annotations

import argparse

from breaker.cli.info import format_summary
from breaker.model import load_boom

NAME = "demo"
HELP = "run the main job on the reference boom"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker demo``."""
    parser.add_argument("--boom", default="x88_540r", help="shipped boom name or URDF path")


def run(args: argparse.Namespace) -> int:
    """Print the boom's summary at mid-range."""
    boom = load_boom(args.boom)
    print(format_summary(boom.summary()))
    return 0
