"""The operator page in a real browser (Debian's headless Chromium, driven by Playwright).

The page is served by the process that runs the rock-breaking sequence on the simulator, as
``breaker serve`` does; the simulator runs faster than real time here (the session's ``speed``).
Checks: the grid shows every cell with the unreachable ones disabled and their reasons; a click
on a cell and on Start runs the sequence, the history shows its states in order and the report
arrives; STOP in the middle of a move holds the boom (valves neutral, hammer off, boom still).
Screenshots of the page and the meshcat view go to ``artifacts/`` and must not be blank.

Needs ``/usr/bin/chromium`` (``make browser`` installs it); set ``BREAKER_SKIP_BROWSER=1`` to
skip these tests on a machine without it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from PIL import Image

from breaker import load_boom
from breaker.model import default_site
from breaker.plants.sim import Simulator
from breaker.viz import COLORS, Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import SequenceOperator, simulated_machine
from tests.web_support import Operator

CHROMIUM = "/usr/bin/chromium"
ARTIFACTS = Path(__file__).resolve().parent.parent / "artifacts"
FLAGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader",
]
BOOM = "x88_540r"
CELL = 35  # a thesis target (Fig. 4.2)

if not Path(CHROMIUM).exists():
    if os.environ.get("BREAKER_SKIP_BROWSER"):
        pytest.skip("no Chromium (BREAKER_SKIP_BROWSER set)", allow_module_level=True)
    raise RuntimeError(f"{CHROMIUM} is missing: run `make browser` (Debian's chromium package)")

from playwright.sync_api import Browser, Page, sync_playwright  # noqa: E402


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


class Served:
    """A simulated machine, its session, preview and page server."""

    def __init__(
        self,
        speed: float,
        cells: tuple[int, ...] = (CELL,),
        workspace: bool = False,
        audit_path: Path | None = None,
        heartbeat_s: float = 5.0,
    ):
        self.boom = load_boom(BOOM)
        self.site = default_site(BOOM)
        plant, backend = simulated_machine(self.boom, self.site, cells=cells, seed=3)
        assert isinstance(plant, Simulator)
        self.sim: Simulator = plant
        self.backend: SequenceOperator = backend
        self.preview = Preview(self.boom, q=np.array(self.site.rest_q))
        unreachable = [n for n, why in backend.reachability().items() if why]
        self.preview.show_site(self.site, unreachable=unreachable)
        if workspace:
            self.preview.show_site_workspace(self.site)
        self.preview.frame_all()
        self.session = Session(plant, backend, self.site, preview=self.preview, speed=speed)
        self.session.start_loop()
        self.server = OperatorServer(
            self.session, port=0, meshcat_url=self.preview.url, audit_path=audit_path, heartbeat_timeout_s=heartbeat_s
        )
        self.server.start()
        self.operator = Operator.of(self.server)

    def open(self, browser: Browser, query: str = "?view=0") -> Page:
        """A new browser page logged in to the server (the printed address, then ``query``)."""
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(self.server.login_url)
        if query:
            page.goto(self.server.url + query)
        page.wait_for_selector(f"#cell-{CELL}")
        return page

    def close(self) -> None:
        self.operator.close()
        self.server.close()
        self.session.close()


def confirm(page: Page, what: str) -> None:
    """Accept the page's confirmation dialog, which must say what will move."""
    page.wait_for_selector("#confirm[open]")
    assert what in (page.locator("#confirm-text").text_content() or "")
    page.click("#confirm-yes")


@pytest.fixture()
def fast() -> Iterator[Served]:
    # rocks on the thesis' targets (Fig. 4.2); the one on CELL is broken
    served = Served(speed=0.0, cells=(CELL, 11, 15, 31, 23), workspace=True)
    yield served
    served.close()
    assert served.sim.closed
    assert served.preview.vis.window.server_proc.poll() is not None


def _pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=float)


def _boom_fraction(pixels: np.ndarray) -> float:
    """Fraction of pixels with the boom's hue (any shading)."""
    boom_rgb = np.array([(COLORS["boom"] >> 16) & 255, (COLORS["boom"] >> 8) & 255, COLORS["boom"] & 255])
    hue = pixels / np.maximum(pixels.sum(axis=2, keepdims=True), 1.0)
    return float((np.linalg.norm(hue - boom_rgb / boom_rgb.sum(), axis=2) < 0.05).mean())


def _history(page: Page) -> list[dict[str, str]]:
    items: list[dict[str, str]] = page.eval_on_selector_all(
        "#history li", "els => els.map(e => ({kind: e.dataset.kind, text: e.dataset.text}))"
    )
    return items


def test_grid_buttons_show_reachability(fast: Served, browser: Browser) -> None:
    page = fast.open(browser)
    assert page.locator("#meshcat").get_attribute("src") == "about:blank"
    reach = fast.backend.reachability()
    assert len(reach) == fast.site.rows * fast.site.columns == 36
    buttons = {
        int(b["cell"]): b
        for b in page.eval_on_selector_all(
            "#grid button",
            "els => els.map(e => ({cell: e.dataset.cell, text: e.textContent, disabled: e.disabled,"
            " title: e.title}))",
        )
    }
    assert set(buttons) == set(reach)
    for n, why in reach.items():
        assert buttons[n]["text"] == str(n)
        assert buttons[n]["disabled"] == (why is not None)
        if why is not None:
            assert why in buttons[n]["title"]
    assert any(why for why in reach.values()), "the shipped site has cells out of reach"
    # the page's layout: row 1 nearest the operator (bottom), columns left to right
    box11 = page.locator("#cell-11").bounding_box()
    box61 = page.locator("#cell-61").bounding_box()
    box16 = page.locator("#cell-16").bounding_box()
    assert box11 and box61 and box16
    assert box61["y"] < box11["y"] and box16["x"] > box11["x"]
    page.close()


def test_unreachable_cell_is_refused_before_the_boom_moves(fast: Served) -> None:
    bad = next(n for n, why in fast.backend.reachability().items() if why)
    q0 = np.array(fast.session.status()["q"])
    response = fast.operator.post("start", {"cell": bad, "confirmed": True})
    assert response.status_code == 409
    assert f"cell {bad}" in response.json()["detail"] and "outside" in response.json()["detail"]
    missing = fast.operator.post("start", {"cell": 77, "confirmed": True})
    assert missing.status_code == 409 and "no cell 77" in missing.json()["detail"]
    time.sleep(0.3)
    status = fast.session.status()
    assert status["state"] == "rest" and not status["busy"]
    assert np.max(np.abs(np.array(status["q"]) - q0)) < 1e-3


def _wait_state(page: Page, state: str, timeout_ms: float) -> None:
    page.wait_for_function(
        "s => document.getElementById('seq-state').textContent === s", arg=state, timeout=timeout_ms
    )


def test_click_a_cell_and_the_sequence_breaks_the_rock(fast: Served, browser: Browser) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page = fast.open(browser)  # the 3-D view is loaded below, after the run
    assert page.locator("#start").is_disabled()  # nothing selected yet
    page.wait_for_function("() => document.getElementById('start-reason').textContent === 'select a cell'")
    page.click(f"#cell-{CELL}")
    assert "selected" in (page.locator(f"#cell-{CELL}").get_attribute("class") or "")
    page.click("#start")
    confirm(page, f"move above cell {CELL}")
    page.wait_for_selector("#report td[data-key=completed]", timeout=120_000)
    _wait_state(page, "standby", 30_000)
    report_cells: dict[str, str] = page.eval_on_selector_all(
        "#report td", "els => Object.fromEntries(els.map(e => [e.dataset.key, e.textContent]))"
    )
    assert report_cells["completed"] == "true", report_cells
    assert report_cells["outcome"] == "broken"
    assert report_cells["grid_impacts"] == "0"
    history = _history(page)
    states = [h["text"] for h in history if h["kind"] == "state"]
    want = ["rest", "unfold", "standby", "move_above", "settle", "approach", "hammering", "stop",
            "retract", "return", "standby"]
    assert states == want, states
    kinds = [(h["kind"], h["text"]) for h in history]
    # the hammer runs only in the hammering phase (reported by the plant one cycle late at most)
    # and is off again before the retract
    hammer = [i for i, (k, _) in enumerate(kinds) if k == "hammer"]
    assert hammer and kinds[hammer[0]] == ("hammer", "on") and kinds[hammer[-1]] == ("hammer", "off")
    assert kinds.index(("state", "hammering")) < hammer[0]
    assert hammer[-1] < kinds.index(("state", "retract"))
    assert kinds.index(("operator", f"start on cell {CELL}")) < kinds.index(("state", "unfold"))
    assert any(k == "report" for k, _ in kinds)
    # the server's own record agrees with what the page shows
    truth = fast.sim.truth
    assert truth.rocks[0].broken and truth.grid_impacts == 0
    assert not any(r.broken for r in truth.rocks[1:])
    assert page.locator("#hammer").text_content() == "off"
    # the 3-D scene: the planned path to the cell, the tool's trace down onto the rock, the
    # references, and the rocks still lying (the broken one is gone)
    time.sleep(0.3)  # one preview update after the last state
    scene = fast.preview.scene()
    root = "/meshcat/breaker"
    planned = scene[f"{root}/paths/planned"].points()
    np.testing.assert_allclose(planned[-1], fast.site.cell_target(CELL, fast.site.rock_top_z_m), atol=1e-5)
    trace = scene[f"{root}/paths/tool"].points()
    low = trace[np.argmin(trace[:, 2])]
    np.testing.assert_allclose(low[:2], fast.site.cell_center(CELL), atol=0.05)
    assert low[2] < fast.site.rock_top_z_m
    assert f"{root}/paths/nominal" in scene and f"{root}/paths/modified" in scene
    assert len(scene.under(f"{root}/rocks/")) == len(truth.rocks) - 1
    # a page opened now (with the 3-D view) recovers the whole history and the report
    page.goto(fast.server.url)
    page.wait_for_selector("#report td[data-key=completed]", timeout=20_000)
    page.wait_for_function("n => document.querySelectorAll('#history li').length >= n", arg=len(history))
    assert _history(page)[: len(history)] == history
    # the embedded meshcat view, and the same view on its own
    frame = page.frame_locator("#meshcat").locator("canvas")
    frame.wait_for(timeout=20_000)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(ARTIFACTS / "operator_page.png"), full_page=True)
    page.locator("#meshcat").screenshot(path=str(ARTIFACTS / "operator_page_view.png"))
    view = browser.new_page(viewport={"width": 1000, "height": 700})
    view.goto(fast.preview.url)
    view.wait_for_selector("canvas")
    view.wait_for_timeout(1500)
    view.screenshot(path=str(ARTIFACTS / "meshcat_view.png"))
    view.close()
    page.close()
    shot = _pixels(ARTIFACTS / "operator_page.png")
    assert shot.std() > 20.0
    for name in ("meshcat_view.png", "operator_page_view.png"):
        view_px = _pixels(ARTIFACTS / name)
        assert view_px.std() > 10.0, name
        # the boom itself is on the picture: pixels near its colour (lit, so allow for shading)
        assert _boom_fraction(view_px) > 0.005, f"{name}: boom-coloured pixels {_boom_fraction(view_px):.4f}"


def test_stop_mid_motion_holds_the_boom(browser: Browser) -> None:
    served = Served(speed=6.0)
    try:
        page = served.open(browser)
        page.click(f"#cell-{CELL}")
        page.click("#start")
        confirm(page, f"cell {CELL}")
        _wait_state(page, "move_above", 60_000)
        page.wait_for_timeout(400)
        v_before = float(np.linalg.norm(served.sim.truth.v))
        assert v_before > 1e-3, "the boom should be moving when stopped"
        page.click("#stop")
        _wait_state(page, "hold", 10_000)
        t_stop = served.sim.truth.time
        while served.sim.truth.time < t_stop + 1.0:
            time.sleep(0.05)
        tool_a = served.sim.truth.tool_position.copy()
        while served.sim.truth.time < t_stop + 3.0:
            time.sleep(0.05)
        truth = served.sim.truth
        command = served.sim.last_command
        assert not command.enable and not command.hammer_on and not np.any(command.spool)
        assert not truth.hammer_on
        assert np.linalg.norm(truth.tool_position - tool_a) < 0.01  # held: under 1 cm in 2 s
        assert float(np.linalg.norm(truth.v)) < 0.02
        status: dict[str, Any] = served.session.status()
        assert status["state"] == "hold" and status["hold"] and not status["busy"]
        history = _history(page)
        assert ("operator", "stop: operator stop") in [(h["kind"], h["text"]) for h in history]
        assert page.locator("#hammer").text_content() == "off"
        # stop stays reachable: a second press is accepted
        assert served.operator.post("stop").status_code == 200
        # start is refused in the hold, on the page (disabled, with the reason) and by the server
        assert page.locator("#start").is_disabled()
        assert "safe hold" in (page.locator("#start-reason").text_content() or "")
        assert "SAFE HOLD" in (page.locator("#hold-badge").text_content() or "")
        refused = served.operator.post("start", {"cell": CELL, "confirmed": True})
        assert refused.status_code == 409 and "hold" in refused.json()["detail"]
        # a move cancelled in its confirmation moves nothing
        page.click("#rest")
        page.wait_for_selector("#confirm[open]")
        page.click("#confirm-no")
        page.wait_for_timeout(300)
        assert served.session.status()["hold"]
        # return to rest leaves the hold: the boom returns to standby and folds to rest
        page.click("#rest")
        confirm(page, "fold to its rest pose")
        page.wait_for_function(
            "() => [...document.querySelectorAll('#history li')].some(e => e.dataset.text === 'rest'"
            " && e.dataset.kind === 'state' && e !== document.querySelector('#history li'))",
            timeout=60_000,
        )
        after = _history(page)
        i_rest = [(h["kind"], h["text"]) for h in after].index(("operator", "return to rest"))
        later = [(h["kind"], h["text"]) for h in after[i_rest:]]
        assert ("state", "return") in later and ("state", "fold") in later
        assert not any(kind == "fault" for kind, _ in later), later
        page.close()
    finally:
        served.close()


def test_breaker_serve_prints_the_address_and_serves(tmp_path: Path) -> None:
    audit = tmp_path / "audit.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "breaker.cli", "serve", "--port", "0", "--no-view", "--speed", "0",
         "--audit-log", str(audit)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.startswith("operator page: http://127.0.0.1:") and "/login?token=" in line, line
        login = line.split(": ", 1)[1].strip()
        url = login.split("login?")[0]
        # without the printed token: nothing but the refusal
        assert httpx.get(url + "api/config", timeout=10).status_code == 401
        assert httpx.get(url, timeout=10).status_code == 401
        with Operator.from_login_url(login) as operator:
            config = operator.get("config").json()
            assert config["boom"] == BOOM and len(config["cells"]) == 36 and config["meshcat_url"] is None
            assert "<button id=\"stop\"" in operator.client.get("/").text
            assert operator.post("stop", {"reason": "test"}).status_code == 200
    finally:
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=20)
        err = proc.stderr.read() if proc.stderr else ""
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    # Ctrl-C ends the server; the CLI reports it in one line with the usual status 130
    assert rc == 130 and "Traceback" not in err and "interrupted" in err, err
    actions = [json.loads(line) for line in audit.read_text().splitlines()]
    assert [(a["action"], a["result"]) for a in actions] == [("login", "ok"), ("stop: test", "ok")]


def test_breaker_serve_bad_site_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from breaker.cli import main

    assert main(["serve", "--site", "/nonexistent.toml", "--no-view"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err
    assert main(["serve", "--rocks", "77", "--no-view"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "77" in err and "11" in err


def test_breaker_serve_over_the_can_driver(tmp_path: Path) -> None:
    """The same page and sequence with the boom behind the CAN driver (virtual bus, simulated
    nodes): the run completes and its bus traffic is a log that replays."""
    from breaker.plants.can import LogReplayPlant

    log = tmp_path / "serve.blf"
    proc = subprocess.Popen(
        [sys.executable, "-m", "breaker.cli", "serve", "--port", "0", "--no-view", "--speed", "0",
         "--rocks", str(CELL), "--can-log", str(log), "--audit-log", str(tmp_path / "audit.jsonl"),
         "--heartbeat-timeout", "600"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.startswith("operator page: "), line
        operator = Operator.from_login_url(line.split(": ", 1)[1].strip())
        lines = [proc.stdout.readline() if proc.stdout else "" for _ in range(2)]
        assert lines[1].startswith("plant: CanPlant"), lines
        assert operator.post("start", {"cell": CELL, "confirmed": True}).status_code == 200
        deadline = time.monotonic() + 120
        status: dict[str, Any] = {}
        while time.monotonic() < deadline:
            status = operator.status()
            if status["report"] and status["state"] == "standby":
                break
            time.sleep(0.2)
        assert status["report"] and status["report"]["completed"] is True, status
        assert status["report"]["grid_impacts"] == 0
        states = [e["text"] for e in status["events"] if e["kind"] == "state"]
        assert states[:3] == ["rest", "unfold", "standby"] and "hammering" in states
    finally:
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    assert rc == 130
    boom = load_boom(BOOM)
    with LogReplayPlant(boom, log) as replay:
        assert not replay.finished
        first = replay.read()
        np.testing.assert_allclose(first.q, default_site(BOOM).rest_q, atol=1e-3)
