"""Preview a boom in meshcat: pose it, draw its grid and workspace, and sweep the lift joint.

Run: ``python examples/preview.py [URDF or shipped boom name]`` and open the printed address.
"""

from __future__ import annotations

import signal
import sys
import time

import numpy as np

from breaker import load_boom
from breaker.model import default_site
from breaker.viz import Preview


def _terminate(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)  # leave the with block: the meshcat server stops


def main(boom_name: str = "x88_540r", seconds: float = 20.0) -> None:
    signal.signal(signal.SIGTERM, _terminate)
    boom = load_boom(boom_name)
    site = default_site(boom.name)
    with Preview(boom, q=np.array(site.standby_q)) as preview:
        preview.show_site(site)
        preview.show_site_workspace(site)
        preview.frame_all()
        print(f"meshcat preview of {boom.name}: {preview.url}")
        # sweep the lift joint: the cylinders stretch between their eyes
        lift = boom.joint_names.index("lift") if "lift" in boom.joint_names else 1
        q = np.array(site.standby_q)
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            s = 0.5 + 0.5 * np.sin(time.monotonic() - t0)
            q[lift] = boom.q_lower[lift] + s * (boom.q_upper[lift] - boom.q_lower[lift])
            preview.set_q(q)
            time.sleep(0.05)


if __name__ == "__main__":
    main(*sys.argv[1:2])
