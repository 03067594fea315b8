"""The operator page from Python: the sequence on the simulator, served on localhost.

What ``breaker serve`` does, spelled out: a simulated machine (rocks on the thesis' targets),
the sequence in front of it, a meshcat preview, the session's control loop, and the page.
Run: ``python examples/preview_operator_page.py`` and open the printed address; click a cell
and Start. Ctrl-C stops (valves neutral, hammer off) and closes everything.
"""

from __future__ import annotations

import contextlib

import numpy as np

from breaker import load_boom
from breaker.model import default_site
from breaker.viz import Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import simulated_machine


def main() -> None:
    boom = load_boom("x88_540r")
    site = default_site(boom.name)
    plant, backend = simulated_machine(boom, site, cells=(11, 35, 15, 31, 23))
    preview = Preview(boom, q=np.array(site.rest_q))
    preview.show_site(site, unreachable=[n for n, why in backend.reachability().items() if why])
    preview.frame_all()
    with (
        Session(plant, backend, site, preview=preview, speed=1.0) as session,
        OperatorServer(session, port=8000, meshcat_url=preview.url) as server,
        contextlib.suppress(KeyboardInterrupt),
    ):
        print(f"operator page: {server.url}  (meshcat: {preview.url})")
        server.serve_forever()


if __name__ == "__main__":
    main()
