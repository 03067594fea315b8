"""``breaker workspace [--boom NAME|PATH] [--site FILE.toml] [--plot FILE.png]``.

Prints which grid cells the boom reaches with the hammer vertical (inside joint and stroke
limits) and, with ``--plot``, draws the vertical-hammer region with the grid.
"""

from __future__ import annotations

import argparse

from breaker.cli._args import positive
from breaker.errors import UnknownName
from breaker.kinematics.site_poses import resolve_poses
from breaker.kinematics.workspace import (
    cell_reachability,
    format_cell_table,
    plot_workspace,
    vertical_workspace,
)
from breaker.model import DEFAULT_BOOM, load_boom
from breaker.model.site import default_site, load_site

NAME = "workspace"
HELP = "print the grid cells reachable with the hammer vertical; draw the region (--plot)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker workspace``."""
    parser.add_argument(
        "--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path (default: %(default)s)"
    )
    parser.add_argument(
        "--site", help="site TOML file (default: the shipped site of a shipped boom)"
    )
    parser.add_argument(
        "--plot", metavar="FILE.png", help="draw the region and the grid into this image"
    )
    parser.add_argument(
        "--resolution",
        type=positive,
        default=0.05,
        metavar="M",
        help="grid spacing of the drawn region (m)",
    )


def run(args: argparse.Namespace) -> int:
    """Print the table; draw if asked."""
    boom = load_boom(args.boom)
    if args.site is not None:
        site = load_site(args.site)
    else:
        try:
            site = default_site(boom.name)
        except UnknownName as err:
            raise UnknownName(
                "site (give one with --site FILE.toml) for boom", boom.name, err.choices
            ) from err
    site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
    site.check_boom(boom)
    cells = cell_reachability(boom, site)
    print(f"boom {boom.name!r} ({boom.description.path})")
    print(format_cell_table(site, cells))
    if args.plot:
        if not args.resolution > 0.0:
            raise ValueError(f"--resolution must be > 0 m, got {args.resolution}")
        ws = vertical_workspace(boom, resolution=args.resolution)
        plot_workspace(ws, site, cells, args.plot)
        print(f"drew the workspace into {args.plot}")
    return 0
