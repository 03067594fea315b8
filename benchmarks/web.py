"""STOP latency of the operator page, from a real click with the 3-D view on, to the safe hold.

Run: .venv/bin/python benchmarks/web.py [--repeats N]

Headless Chromium (``/usr/bin/chromium``) opens the page with its meshcat view, starts a target,
and, while the boom moves, presses STOP with a real mouse click (Playwright's mouse, so the
browser's own input pipeline). Measured per press, on one clock (the machine's wall clock):

- press -> hold applied: from the button's ``pointerdown`` (the page's event timestamp) to the
  control loop entering the safe hold (the session's ``hold`` flag, polled every 0.5 ms);
- press -> page shows hold: to the page rendering the hold the server pushed.

Baseline in the same run: ``POST /api/stop`` straight from Python to the hold. Target: the
press -> hold median at or under 100 ms.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np
from _timing import median_us  # noqa: F401  (first: keeps benchmarks/can.py from shadowing python-can)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from breaker import load_boom
from breaker.model import default_site
from breaker.viz import Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import simulated_machine
from tests.web_support import Operator

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--enable-unsafe-swiftshader"]
BOOM, CELL = "x88_540r", 35


def _hold_time(session: Session, timeout: float = 10.0) -> float:
    """Wall time (s) at which the session enters the hold."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if session.status(since=1 << 62)["hold"]:
            return time.time()
        time.sleep(0.0005)
    raise RuntimeError("no hold within the timeout")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    boom, site = load_boom(BOOM), default_site(BOOM)
    sim, backend = simulated_machine(boom, site, cells=(CELL,), seed=3)
    preview = Preview(boom, q=np.array(site.rest_q))
    preview.show_site(site, unreachable=[n for n, why in backend.reachability().items() if why])
    preview.show_site_workspace(site)
    preview.frame_all()
    press_hold, press_page, press_server, api = [], [], [], []
    with (
        Session(sim, backend, site, preview=preview, speed=1.0) as session,
        OperatorServer(session, port=0, meshcat_url=preview.url) as server,
        sync_playwright() as pw,
    ):
        server.start()
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(server.login_url)
        page.wait_for_selector(f"#cell-{CELL}")
        page.frame_locator("#meshcat").locator("canvas").wait_for(timeout=30_000)
        page.evaluate(
            "() => { window.__press = null; window.__shown = null;"
            " document.getElementById('stop').addEventListener('pointerdown',"
            "   e => { window.__press = performance.timeOrigin + e.timeStamp; }, {capture: true});"
            " new MutationObserver(() => { if (document.getElementById('hold').textContent.startsWith('HOLD')"
            "   && window.__shown === null) { window.__shown = performance.timeOrigin + performance.now(); } })"
            " .observe(document.getElementById('hold'), {childList: true, characterData: true, subtree: true}); }"
        )
        operator = Operator.of(server)
        received: list[float] = []
        request_stop = session.request_stop

        def timed_stop(reason: str = "operator stop") -> None:
            received.append(time.time())
            request_stop(reason)

        session.request_stop = timed_stop  # type: ignore[method-assign]
        box = page.locator("#stop").bounding_box()
        assert box is not None
        for k in range(args.repeats):
            page.evaluate("() => { window.__press = null; window.__shown = null; }")
            page.click(f"#cell-{CELL}")
            page.click("#resume" if session.status()["hold"] else "#start")
            page.wait_for_selector("#confirm[open]")
            page.click("#confirm-yes")
            page.wait_for_function("() => document.getElementById('hold-badge').textContent === 'moving'")
            page.wait_for_timeout(1500)
            page.evaluate("() => { window.__press = null; window.__shown = null; }")
            received.clear()
            held: list[float] = []
            watcher = threading.Thread(target=lambda out=held: out.append(_hold_time(session)))
            watcher.start()
            page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            watcher.join()
            page.wait_for_function("() => window.__shown !== null")
            press = page.evaluate("() => window.__press") / 1000.0
            shown = page.evaluate("() => window.__shown") / 1000.0
            press_hold.append(held[0] - press)
            press_server.append(received[0] - press)
            press_page.append(shown - press)
            # the API baseline, from the hold: resume, move, stop from Python
            if k == 0:
                operator.post("resume", {"confirmed": True})
                time.sleep(1.5)
                for _ in range(3):
                    t0 = time.time()
                    operator.post("stop")
                    api.append(_hold_time(session) - t0)
                    operator.post("resume", {"confirmed": True})
                    time.sleep(1.0)
                operator.post("stop")
                _hold_time(session)
        operator.close()
        browser.close()
    ms = lambda xs: f"median {1e3 * statistics.median(xs):6.1f} ms, max {1e3 * max(xs):6.1f} ms"  # noqa: E731
    print(f"STOP with the 3-D view, {args.repeats} real clicks while the boom moves:")
    print(f"  press -> hold applied     {ms(press_hold)}")
    print(f"  press -> server has it    {ms(press_server)}")
    print(f"  press -> page shows hold  {ms(press_page)}")
    print(f"  baseline POST /api/stop -> hold applied: {ms(api)}")


if __name__ == "__main__":
    main()
