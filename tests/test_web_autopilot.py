"""The autopilot on the operator page: approve / skip per automatic target, STOP, the 3-D view.

The autopilot runs behind the page (:class:`breaker.web.autopilot.AutopilotRunner`) on a seeded
pile; every target it chooses waits for the operator. Checks: nothing moves before an approval;
approve and skip follow the same rules as the page's other commands (session cookie, this
server's Origin, JSON, the session's CSRF token), and each decision's one-time ticket makes a
replayed request fail; STOP ends an approved attempt. In the real browser (Chromium) the page
shows the detections, the operator skips one target, approves the next and stops it; meshcat
screenshots of the scan and its detections go to ``artifacts/`` and must show the point cloud
and the detection markers in their colours.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from breaker import load_boom
from breaker.model import default_site
from breaker.plants.sim.depth_sensor import DepthSensor
from breaker.plants.sim.pile import random_pile
from breaker.viz import COLORS, Preview
from breaker.web import OperatorServer, Session
from breaker.web.autopilot import AutopilotRunner
from breaker.web.operator import simulated_machine
from tests.web_support import Operator

BOOM = "x88_540r"
PILE = 1  # three rocks too big to pass, each with a breaking point
ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"


class Served:
    """A pile, its autopilot with a 3-D view, an idle session and the page server (127.0.0.1)."""

    def __init__(self, tmp_path: Path, speed: float = 0.0):
        self.boom = load_boom(BOOM)
        self.site = default_site(BOOM)
        rocks = [p.rock for p in random_pile(self.site, PILE)]
        self.preview = Preview(self.boom)
        self.preview.show_site(self.site)
        self.preview.frame_all()
        plant, backend = simulated_machine(self.boom, self.site, cells=(), seed=PILE)
        self.session = Session(plant, backend, self.site, speed=1.0)
        self.session.start_loop()
        # the autopilot drives the session's plant (its rocks become the pile's)
        self.runner = AutopilotRunner(self.boom, self.site, rocks, DepthSensor(self.site, seed=PILE),
                                      preview=self.preview, seed=PILE, speed=speed, session=self.session)
        self.audit = tmp_path / "audit.log"
        self.server = OperatorServer(self.session, port=0, meshcat_url=self.preview.url, audit_path=self.audit,
                                     heartbeat_timeout_s=30.0, autopilot=self.runner)
        self.server.start()
        self.runner.start()
        self.operator = Operator.of(self.server)

    def wait(self, pred: Any, what: str, timeout: float = 240.0) -> dict[str, Any]:
        """The autopilot's state once ``pred`` holds (polled; bounded)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            state: dict[str, Any] = self.operator.get("autopilot").json()
            if pred(state):
                return state
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}: {self.operator.get('autopilot').json()}")

    def close(self) -> None:
        self.operator.close()
        self.server.close()
        self.runner.close()
        self.session.close()
        self.preview.close()


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[Served]:
    s = Served(tmp_path)
    yield s
    s.close()
    assert not s.runner._thread.is_alive()


def _pending(state: dict[str, Any]) -> bool:
    return state["pending"] is not None


def test_decisions_need_the_operators_session_and_are_made_once(served: Served) -> None:
    state = served.wait(_pending, "the first target")
    first = state["pending"]
    # nothing moves while the target waits
    time.sleep(1.0)
    again = served.operator.get("autopilot").json()
    assert again["pending"] == first and not again["moving"] and again["decisions"] == []
    body = {"track": first["track"], "ticket": first["ticket"], "confirmed": True}
    url = served.server.url.rstrip("/")
    op = served.operator
    # another client (no session cookie), even with the operator's CSRF token and Origin
    with httpx.Client(base_url=url, timeout=10) as other:
        assert other.get("/api/autopilot").status_code == 401
        r = other.post("/api/autopilot/approve", json=body, headers=op.headers)
        assert r.status_code == 401, r.text
    # missing, forged CSRF token; a foreign Origin (another site, another port on this host)
    r = op.client.post("/api/autopilot/approve", json=body, headers={"Origin": op.origin})
    assert r.status_code == 403 and "CSRF" in r.json()["detail"]
    r = op.client.post("/api/autopilot/approve", json=body, headers={"Origin": op.origin, "X-CSRF-Token": "x" * 43})
    assert r.status_code == 403
    for origin in ("http://evil.example", f"http://127.0.0.1:{served.server.port + 1}"):
        r = op.client.post("/api/autopilot/approve", json=body, headers={**op.headers, "Origin": origin})
        assert r.status_code == 403 and "Origin" in r.json()["detail"], origin
    # not JSON, not confirmed, a wrong ticket, another rock
    r = op.client.post("/api/autopilot/approve", content=b"track=1", headers={**op.headers, "Content-Type": "text/plain"})
    assert r.status_code == 415
    assert op.post("autopilot/approve", {**body, "confirmed": False}).status_code == 428
    assert op.post("autopilot/approve", {**body, "ticket": "forged"}).status_code == 409
    assert op.post("autopilot/approve", {**body, "track": first["track"] + 100}).status_code == 409
    still = op.get("autopilot").json()
    assert still["pending"] == first and still["decisions"] == [] and not still["moving"]
    # the operator skips it; the same request again is a replay
    skip = {"track": first["track"], "ticket": first["ticket"]}
    assert op.post("autopilot/skip", skip).status_code == 200
    replay = op.post("autopilot/skip", skip)
    assert replay.status_code == 409 and "already" in replay.json()["detail"]
    assert op.post("autopilot/approve", {**skip, "confirmed": True}).status_code == 409  # spent
    state = served.wait(lambda s: _pending(s) and s["pending"]["track"] != first["track"], "the next target")
    second = state["pending"]
    assert second["ticket"] != first["ticket"]
    rocks = {r["track"]: r["status"] for r in state["scan"]["rocks"]}
    assert rocks[first["track"]] == "skipped"
    # approve: the boom moves; a replay is refused; STOP ends the attempt and the autopilot
    approve = {"track": second["track"], "ticket": second["ticket"], "confirmed": True}
    assert op.post("autopilot/approve", approve).status_code == 200
    assert op.post("autopilot/approve", approve).status_code == 409
    served.wait(lambda s: s["moving"] or s["state"] != "moving", "the motion")
    assert op.post("stop", {"reason": "test stop"}).status_code == 200
    end = served.wait(lambda s: s["report"] is not None, "the autopilot's end", 120.0)
    summary = end["report"]["summary"]
    assert summary["stop_reason"] == "stopped by the operator", summary
    assert summary["motions"] == 1
    assert [d["answer"] for d in end["decisions"]] == ["skip", "approve"]
    skipped = next(r for r in end["report"]["rocks"] if r["track"] == first["track"])
    assert skipped["attempts"] == 0 and skipped["reason"] == "skipped by the operator"
    log = served.audit.read_text()
    assert "refused 403" in log and "refused 401" in log and "already made" in log
    assert f"autopilot approve rock {second['track']}: ok" in log or f"autopilot approve rock {second['track']}" in log


def test_without_approval_nothing_moves(tmp_path: Path) -> None:
    """An autopilot that requires approval and has no one to give it stops unmoved."""
    from breaker.control.sequence import BreakingSequence
    from breaker.runs.autopilot import AutopilotConfig, run_autopilot

    boom, site = load_boom(BOOM), default_site(BOOM)
    rocks = [p.rock for p in random_pile(site, PILE)]
    asked: list[int] = []

    def never(proposal: Any) -> str:
        asked.append(proposal.track)
        return "timed out"  # not an approval

    for gate in (None, never):
        res = run_autopilot(boom, site, rocks, DepthSensor(site, seed=PILE), seed=PILE,
                            config=AutopilotConfig(require_approval=True), gate=gate)
        assert res.motions == 0 and res.broken == 0
        np.testing.assert_allclose(res.final_q, BreakingSequence(boom, site).standby_q)  # still at standby
        assert "approv" in res.stop_reason
    assert len(asked) == 1


# ---------------------------------------------------------------------------------- browser
def _colour_fraction(pixels: np.ndarray, color: int, tol: float = 40.0) -> float:
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], dtype=float)
    return float((np.linalg.norm(pixels - rgb, axis=2) < tol).mean())


def test_page_skip_approve_stop_and_the_3d_view(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    from tests.test_web_page import CHROMIUM, FLAGS, _pixels, confirm  # skips without Chromium

    ARTIFACTS.mkdir(exist_ok=True)
    served = Served(tmp_path)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 900})
                page.goto(served.server.login_url)
                page.wait_for_selector("#autopilot:not([hidden])")
                page.wait_for_selector("#ap-approve:not([disabled])", timeout=240_000)
                first = page.locator("#ap-pending").get_attribute("data-track")
                assert first
                statuses = page.eval_on_selector_all("#ap-rocks li", "els => els.map(e => e.dataset.status)")
                assert "pending" not in statuses and statuses.count("too_big") >= 2, statuses
                # the 3-D view: the scan and the detections, the target waiting in its colour
                frame = page.frame_locator("#meshcat").locator("canvas")
                frame.wait_for(timeout=30_000)
                page.wait_for_timeout(2000)
                page.locator("#meshcat").screenshot(path=str(ARTIFACTS / "autopilot_page_view.png"))
                view = browser.new_page(viewport={"width": 1000, "height": 700})
                served.preview.look_at(np.array([*served.site.grid_center_m, served.site.grid_top_z_m]),
                                       np.array([*served.site.grid_center_m, served.site.grid_top_z_m])
                                       + np.array([-2.5, -3.5, 3.5]))
                view.goto(served.preview.url)
                view.wait_for_selector("canvas")
                view.wait_for_timeout(2000)
                view.screenshot(path=str(ARTIFACTS / "autopilot_scan_detections.png"))
                view.close()
                for name in ("autopilot_scan_detections.png", "autopilot_page_view.png"):
                    px = _pixels(ARTIFACTS / name)
                    assert px.std() > 10.0, name
                    assert _colour_fraction(px, COLORS["cloud"]) > 0.003, name
                    assert _colour_fraction(px, COLORS["detection_pending"], 30.0) > 0.0003, name
                    assert _colour_fraction(px, COLORS["detection_too_big"], 30.0) > 0.0003, name
                # skip the first target, approve the next, stop it
                page.click("#ap-skip")
                page.wait_for_function(
                    "t => { const p = document.getElementById('ap-pending'); return p.dataset.track && p.dataset.track !== t; }",
                    arg=first, timeout=240_000)
                page.wait_for_selector("#ap-approve:not([disabled])")
                page.click("#ap-approve")
                confirm(page, "lower the hammer")
                served.wait(lambda s: s["moving"] or s["report"] is not None, "the motion")
                page.locator("#stop").dispatch_event("pointerdown")
                served.wait(lambda s: s["report"] is not None, "the autopilot's end", 120.0)
                page.wait_for_function("() => document.getElementById('ap-state').textContent.startsWith('stopped')")
                page.screenshot(path=str(ARTIFACTS / "autopilot_page.png"), full_page=True)
                page.close()
            finally:
                browser.close()
        assert served.runner.result is not None
        assert served.runner.result.stop_reason == "stopped by the operator"
        assert served.runner.result.motions == 1
    finally:
        served.close()
