"""Which cells of the reference site can be worked with the hammer vertical; draw the region.

    .venv/bin/python examples/workspace_grid.py [out.png]

(The same as ``breaker workspace --plot out.png``.)
"""

from __future__ import annotations

import sys

import breaker
from breaker.kinematics.workspace import (
    cell_reachability,
    format_cell_table,
    plot_workspace,
    vertical_workspace,
)
from breaker.model import default_site


def main() -> None:
    """Print the table and write the figure."""
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    cells = cell_reachability(boom, site)
    print(format_cell_table(site, cells))
    out = sys.argv[1] if len(sys.argv) > 1 else "workspace_x88_540r.png"
    plot_workspace(vertical_workspace(boom, resolution=0.05), site, cells, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
