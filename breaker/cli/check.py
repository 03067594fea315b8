"""``breaker check PATH.urdf [--site FILE]``: validate everything any layer reads of a boom."""

from __future__ import annotations

import argparse

from breaker.model import Boom
from breaker.model.site import load_site
from breaker.runs.audit import audit

NAME = "check"
HELP = (
    "validate a boom URDF with everything any layer reads (hydraulics, DBC, gains, workspace, "
    "strokes over the joint box, the site with --site): one line, exit 0 or 1"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker check``."""
    parser.add_argument("urdf", help="path of the URDF file")
    parser.add_argument("--site", metavar="FILE", help="also check this site TOML against the boom")


def run(args: argparse.Namespace) -> int:
    """Validate; print one OK line."""
    boom = Boom.from_urdf(args.urdf)
    site = load_site(args.site) if args.site else None
    print(f"OK {args.urdf}: {audit(boom, site).summary()}")
    return 0
