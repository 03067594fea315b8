"""The operator page refuses whoever is not the operator, and fails safe.

An attacker on the same machine: a page served from another port of 127.0.0.1, opened in the
operator's own browser (127.0.0.1 on any port is the *same site* for cookies), sends every
state-changing request it can (a text/plain form POST, fetch with and without credentials), with
the operator logged in beside it, with a stolen session cookie, and with none: nothing changes
state. Also: the Host allow-list (DNS rebinding), bind addresses of the page and the 3-D view,
body and string limits (4xx, never 5xx), one target at a time, operator presence (heartbeat loss
while the boom moves -> safe hold), STOP from a real click with the 3-D view (latency printed,
not asserted), and a bounded fuzz of the HTTP API.

Browser tests need ``/usr/bin/chromium`` as tests/test_web_page.py does.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from breaker import load_boom
from breaker.errors import ServerError
from breaker.model import default_site
from breaker.viz import Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import simulated_machine
from breaker.web.security import COOKIE
from tests.web_support import Operator

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--enable-unsafe-swiftshader"]
BOOM, CELL = "x88_540r", 35
WRITES = {
    "start": {"cell": CELL, "confirmed": True},
    "stop": {"reason": "attacker"},
    "resume": {"confirmed": True},
    "rest": {"confirmed": True},
    "heartbeat": {},
}


class Machine:
    """The simulated boom, its session and page server (no 3-D view unless asked)."""

    def __init__(self, tmp: Path, *, speed: float = 1.0, heartbeat_s: float = 30.0, view: bool = False):
        boom, self.site = load_boom(BOOM), default_site(BOOM)
        self.sim, self.backend = simulated_machine(boom, self.site, cells=(CELL,), seed=3)
        self.preview = Preview(boom, q=np.array(self.site.rest_q)) if view else None
        self.session = Session(self.sim, self.backend, self.site, preview=self.preview, speed=speed)
        self.session.start_loop()
        self.audit = tmp / "audit.jsonl"
        self.server = OperatorServer(
            self.session, port=0, audit_path=self.audit, heartbeat_timeout_s=heartbeat_s,
            meshcat_url=None if self.preview is None else self.preview.url,
        )
        self.server.start()
        self.operator = Operator.of(self.server)

    def actions(self) -> list[dict[str, str]]:
        return [json.loads(line) for line in self.audit.read_text().splitlines()]

    def fingerprint(self) -> tuple[Any, ...]:
        """What an accepted request would change: state, hold, busy, target, operator events."""
        s = self.session.status()
        ops = tuple(e["text"] for e in s["events"] if e["kind"] == "operator")
        return s["state"], s["hold"], s["busy"], s["target"], ops

    def close(self) -> None:
        self.operator.close()
        self.server.close()
        self.session.close()


@pytest.fixture()
def machine(tmp_path: Path) -> Iterator[Machine]:
    m = Machine(tmp_path)
    yield m
    m.close()


# ---------------------------------------------------------------------------- without a browser
def test_host_header_must_name_the_server(machine: Machine) -> None:
    op = machine.operator
    for host in ("evil.example", f"evil.example:{machine.server.port}", "127.0.0.1:1", "", "x" * 300):
        for method, path in (("GET", "/"), ("GET", "/api/status"), ("POST", "/api/stop"), ("GET", "/login")):
            r = op.client.request(method, path, headers={**op.headers, "Host": host}, json={})
            assert r.status_code == 421, (host, path, r.status_code)
    assert not machine.session.status()["hold"]
    for host in ("127.0.0.1", "localhost"):
        assert op.client.get("/api/status", headers={"Host": f"{host}:{machine.server.port}"}).status_code == 200


def test_every_state_change_needs_session_origin_json_and_csrf(machine: Machine) -> None:
    op, url = machine.operator, machine.server.url
    before = machine.fingerprint()
    cookie = {COOKIE: op.client.cookies[COOKIE]}
    cases = {
        "no cookie": dict(headers=op.headers, cookies={}),
        "forged cookie": dict(headers=op.headers, cookies={COOKIE: "A" * 43}),
        "no origin": dict(headers={"X-CSRF-Token": op.csrf}, cookies=cookie),
        "other port": dict(headers={**op.headers, "Origin": "http://127.0.0.1:1"}, cookies=cookie),
        "null origin": dict(headers={**op.headers, "Origin": "null"}, cookies=cookie),
        "no csrf": dict(headers={"Origin": op.origin}, cookies=cookie),
        "wrong csrf": dict(headers={**op.headers, "X-CSRF-Token": op.csrf[:-1] + "x"}, cookies=cookie),
    }
    refused = 0
    for name, kw in cases.items():
        for path, body in WRITES.items():
            with httpx.Client(base_url=url, cookies=kw["cookies"], timeout=10) as c:
                r = c.post("/api/" + path, json=body, headers=kw["headers"])
            assert r.status_code in (401, 403), (name, path, r.status_code, r.text)
            refused += 1
        # a text/plain form body with every right header is refused too
        with httpx.Client(base_url=url, cookies=cookie, timeout=10) as c:
            r = c.post("/api/stop", content=b"reason=x", headers={**op.headers, "Content-Type": "text/plain"})
        assert r.status_code == 415
    assert machine.fingerprint() == before
    assert sum(a["result"].startswith("refused") for a in machine.actions()) >= refused
    for path in ("/", "/api/status", "/api/config", "/api/events"):
        assert httpx.get(url + path.lstrip("/"), timeout=10).status_code == 401
    assert httpx.get(url + "login", params={"token": "guess" * 5}, timeout=10).status_code == 403
    print(f"\nrefused without a full operator session: {refused} of {refused} requests")


def test_a_cookie_from_login_is_httponly_strict_and_new(machine: Machine) -> None:
    with httpx.Client(base_url=machine.server.url, timeout=10, cookies={COOKIE: "fixated"}) as c:
        r = c.get("/login", params={"token": machine.server.policy.token})
    header = r.headers["set-cookie"]
    assert "HttpOnly" in header and "SameSite=Strict" in header and "fixated" not in header
    assert r.headers["location"] == "/" and r.headers["referrer-policy"] == "no-referrer"


def test_bodies_and_strings_are_limited_and_bad_values_are_4xx(machine: Machine) -> None:
    op = machine.operator
    h = {**op.headers, "Content-Type": "application/json"}
    # a declared length over the limit is refused before a byte of the body is read: the 413
    # goes out while the client is still sending 20 MiB, so over TCP the client may see the
    # connection closed instead of the reply (a race of the transport, found by CI); either is
    # the refusal, and the server goes on answering
    try:
        big = op.client.post("/api/stop", content=b'{"reason": "' + b"x" * (20 << 20) + b'"}', headers=h)
        assert big.status_code == 413
    except (httpx.RemoteProtocolError, httpx.WriteError, httpx.ReadError):
        pass
    mib = op.post("stop", {"reason": "x" * (1 << 20)})
    assert mib.status_code == 413
    chunked = op.client.post("/api/stop", content=iter([b"x" * 1024] * 2048), headers=h)  # no length
    assert chunked.status_code == 413
    long = op.post("stop", {"reason": "x" * 201})
    assert long.status_code == 422 and "200" in long.json()["detail"]
    for raw in (b'{"cell": 1e400}', b'{"cell": NaN}', b'{"cell": -Infinity}', b'{"cell": 35.5}',
                b'{"cell": "35"}', b'{"cell": ' + b"9" * 5000 + b"}", b"[" * 5000, b"{", b"\xff\xfe",
                b'{"cell": 35, "confirmed": true, "extra": 1}', b'{"cell": 99999, "confirmed": true}'):
        r = op.client.post("/api/start", content=raw, headers=h)
        assert 400 <= r.status_code < 500, (raw[:40], r.status_code, r.text)
    assert op.get("status?since=abc").status_code == 422
    # an unconfirmed start moves nothing: 428, with what would move
    r = op.post("start", {"cell": CELL})
    assert r.status_code == 428 and "confirm" in r.json()["detail"]
    s = machine.session.status()
    assert s["state"] == "rest" and not s["busy"]


def test_one_target_at_a_time(machine: Machine) -> None:
    op = machine.operator
    assert op.post("start", {"cell": CELL, "confirmed": True}).status_code == 200
    again = op.post("start", {"cell": CELL, "confirmed": True})
    assert again.status_code == 409 and "busy" in again.json()["detail"]
    assert op.post("stop").status_code == 200
    _until(lambda: machine.session.status()["hold"])
    refused = op.post("start", {"cell": CELL, "confirmed": True})
    assert refused.status_code == 409 and "hold" in refused.json()["detail"]
    assert op.post("resume", {"confirmed": True}).status_code == 200
    actions = [(a["action"], a["result"][:7]) for a in machine.actions()]
    assert ("start on cell 35", "ok") in actions and ("start on cell 35", "refused") in actions
    assert ("resume", "ok") in actions


def test_heartbeat_loss_while_moving_holds(tmp_path: Path) -> None:
    m = Machine(tmp_path, heartbeat_s=0.5)
    try:
        op = m.operator
        assert op.post("start", {"cell": CELL, "confirmed": True}).status_code == 200
        for _ in range(15):  # 1.5 s of heartbeats: three timeouts, still moving
            time.sleep(0.1)
            op.post("heartbeat")
        s = m.session.status()
        assert s["busy"] and not s["hold"], s
        last = time.monotonic()  # no more heartbeats from here
        _until(lambda: m.session.status()["hold"], timeout=10)
        held = time.monotonic()
        events = [e["text"] for e in m.session.status()["events"]]
        assert any("operator presence lost" in t for t in events), events
        assert not m.sim.last_command.enable and not m.sim.last_command.hammer_on
        assert any(a["action"] == "presence watch" for a in m.actions())
        print(f"\nheartbeat loss -> hold: {1e3 * (held - last):.0f} ms (timeout 500 ms)")
        # idle, no heartbeat needed: no further hold after resume and return
    finally:
        m.close()


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as /proc/net shows them) with a listening TCP socket on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            addr, state = fields[1], fields[3]
            if state == "0A" and int(addr.rsplit(":", 1)[1], 16) == port:
                out.append(addr.rsplit(":", 1)[0])
    return out


LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000"}


def test_page_and_3d_view_listen_on_loopback_only(tmp_path: Path) -> None:
    m = Machine(tmp_path, view=True)
    try:
        assert m.preview is not None
        page = _listening(m.server.port)
        view = _listening(int(m.preview.url.split(":")[2].split("/")[0]))
        zmq = _listening(int(m.preview.zmq_url.rsplit(":", 1)[1]))
        assert page and view and zmq
        assert set(page) <= LOOPBACK_HEX and set(view) <= LOOPBACK_HEX and set(zmq) <= LOOPBACK_HEX, (page, view, zmq)
        # the page frames the view under the other loopback name (its own renderer process)
        cfg = m.operator.get("config").json()
        assert cfg["meshcat_url"].startswith("http://localhost:")
    finally:
        m.close()


def test_beyond_loopback_needs_tls(machine: Machine, tmp_path: Path) -> None:
    try:
        import cryptography  # noqa: F401
    except ImportError:
        with pytest.raises(ServerError, match="needs TLS"):
            OperatorServer(machine.session, host="0.0.0.0", port=0)
    with pytest.raises(ServerError, match="both a certificate and its key"):
        OperatorServer(machine.session, port=0, certfile=tmp_path / "c.pem")
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("no openssl to make a test certificate")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        [openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(cert),
         "-days", "1", "-subj", "/CN=127.0.0.1"], check=True, capture_output=True,
    )
    with OperatorServer(machine.session, port=0, certfile=cert, keyfile=key) as tls:
        tls.start()
        assert tls.url.startswith("https://127.0.0.1:")
        with httpx.Client(verify=False, timeout=10) as c:
            r = c.get(tls.login_url)
            assert r.status_code == 303 and "Secure" in r.headers["set-cookie"]


# ---------------------------------------------------------------------------- HTTP API fuzz
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    path=st.sampled_from([*WRITES, "status", "config", "events?since=-1", "nope"]),
    body=st.one_of(
        st.binary(max_size=300),
        st.recursive(
            st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=40),
            lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
            max_leaves=12,
        ).map(lambda v: json.dumps(v).encode()),
    ),
    ctype=st.sampled_from(["application/json", "text/plain", "application/x-www-form-urlencoded", ""]),
    auth=st.booleans(),
)
def test_fuzz_the_http_api_never_5xx(machine: Machine, path: str, body: bytes, ctype: str, auth: bool) -> None:
    op = machine.operator
    headers = {"Content-Type": ctype, **(op.headers if auth else {"Origin": "http://127.0.0.1:1"})}
    with httpx.Client(base_url=machine.server.url, cookies=op.client.cookies if auth else None, timeout=10) as c:
        if path.startswith("events"):
            return  # a stream: covered by the page tests
        r = c.post("/api/" + path, content=body, headers=headers)
    assert r.status_code < 500, (path, body[:60], r.status_code, r.text)
    if not auth:
        assert r.status_code in (401, 403, 404, 405, 415), r.status_code
    if path != "stop":  # whatever it was, the boom did not start on an unconfirmed or foreign request
        s = machine.session.status()
        assert not s["busy"] or s["hold"] or (auth and r.status_code == 200)


def _until(cond: Any, timeout: float = 30.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("condition not met in time")
        time.sleep(0.005)


# ---------------------------------------------------------------------------- in a real browser
ATTACK = """
async ({target, writes, stolen}) => {
  if (stolen) { document.cookie = "breaker_session=" + stolen + "; path=/"; }
  const out = [];
  const settle = (p) => Promise.race([p, new Promise((r) => setTimeout(r, 3000))]);
  for (const [path, body] of Object.entries(writes)) {
    const url = target + "api/" + path;
    // a form POST, text/plain, into a hidden frame: a "simple" request, no preflight
    const sink = document.createElement("iframe");
    sink.name = "sink-" + path;
    document.body.appendChild(sink);
    const loaded = new Promise((r) => { sink.onload = r; });
    const form = document.createElement("form");
    form.method = "POST"; form.action = url; form.enctype = "text/plain"; form.target = sink.name;
    const input = document.createElement("input");
    const text = JSON.stringify(body);
    input.name = text.slice(0, -1) + ', "x": "'; input.value = '"}';
    form.appendChild(input); document.body.appendChild(form); form.submit();
    await settle(loaded);
    out.push([path, "form", "sent"]);
    for (const [mode, credentials, type] of [["no-cors", "include", "text/plain"],
        ["cors", "include", "application/json"], ["cors", "omit", "application/json"],
        ["cors", "include", "text/plain"]]) {
      try {
        const r = await fetch(url, {method: "POST", mode, credentials, body: text,
                                    headers: {"Content-Type": type, ...(mode === "cors" && type === "application/json" ? {"X-CSRF-Token": "guess"} : {})}});
        out.push([path, mode + "/" + credentials + "/" + type, r.type === "opaque" ? "sent (opaque)" : r.status]);
      } catch (e) { out.push([path, mode + "/" + credentials + "/" + type, "blocked by the browser"]); }
    }
  }
  try { await fetch(target + "api/status", {credentials: "include"}); out.push(["status", "read", "READ"]); }
  catch (e) { out.push(["status", "read", "blocked by the browser"]); }
  return out;
}
"""


class _AttackerPage(BaseHTTPRequestHandler):
    def do_GET(self) -> None:
        body = b"<!DOCTYPE html><title>cat pictures</title><p>nothing to see</p>"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture()
def attacker() -> Iterator[str]:
    server = ThreadingHTTPServer(("127.0.0.1", 0), _AttackerPage)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not Path(CHROMIUM).exists():
        pytest.skip("no Chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


def test_a_page_on_another_port_changes_nothing(machine: Machine, attacker: str, browser: Any) -> None:
    """The issue's attack, in the operator's browser: every write refused or blocked, in both
    the idle state (a stop would hold) and the hold (a rest or resume would move the boom)."""
    target = machine.server.url
    operator = browser.new_context()
    page = operator.new_page()
    page.goto(machine.server.login_url)
    page.wait_for_selector(f"#cell-{CELL}")
    stolen = next(c["value"] for c in operator.cookies() if c["name"] == COOKIE)
    results: list[list[Any]] = []
    for phase in ("idle", "hold"):
        if phase == "hold":
            assert machine.operator.post("stop", {"reason": "before the attack"}).status_code == 200
            # the hold flag is set at once, the sequence enters its hold phase at the next cycle
            _until(lambda: machine.session.status()["hold"] and machine.session.status()["state"] == "hold")
        before = machine.fingerprint()
        q0 = np.array(machine.session.status()["q"])
        contexts = [("logged-in operator", operator, None)]
        for label, cookie in (("stolen cookie", stolen), ("no cookie", None)):
            contexts.append((label, browser.new_context(), cookie))
        for label, ctx, cookie in contexts:
            evil = ctx.new_page()
            evil.goto(attacker)
            out = evil.evaluate(ATTACK, {"target": target, "writes": WRITES, "stolen": cookie})
            results += [[phase, label, *r] for r in out]
            evil.close()
            if ctx is not operator:
                ctx.close()
        time.sleep(0.5)  # anything accepted would show by now
        assert machine.fingerprint() == before, phase
        # no motion: an unfold moves tenths of a radian; resting on its valves the boom settles by mrad
        assert np.max(np.abs(np.array(machine.session.status()["q"]) - q0)) < 0.02
    operator.close()
    assert not any(r[-1] == "READ" for r in results), "another origin read the status"
    refusals = [a for a in machine.actions() if a["result"].startswith("refused") and a["action"] != "login"]
    reached = len(refusals)
    writes = [r for r in results if r[2] != "status"]
    preflight = sum(1 for r in writes if r[3].startswith("cors/") and r[3].endswith("json"))
    print(f"\n{len(writes)} state-changing requests from another port: {reached} reached the server and "
          f"were refused (audit log), {preflight} stopped at the CORS preflight, 0 accepted; "
          f"{len(results) - len(writes)} status reads blocked")
    assert reached > 0 and not any(a["result"] == "ok" for a in machine.actions()
                                   if a["action"] not in ("login", "stop: before the attack"))


def test_page_closed_while_moving_holds_the_boom(tmp_path: Path, browser: Any) -> None:
    m = Machine(tmp_path, heartbeat_s=0.75)
    try:
        page = browser.new_page()
        page.goto(m.server.login_url)
        page.wait_for_selector(f"#cell-{CELL}")
        page.click(f"#cell-{CELL}")
        page.click("#start")
        page.wait_for_selector("#confirm[open]")
        assert f"cell {CELL}" in (page.locator("#confirm-text").text_content() or "")
        page.click("#confirm-yes")
        page.wait_for_function("() => document.getElementById('hold-badge').textContent === 'moving'")
        page.wait_for_timeout(2000)  # the page's heartbeats keep it moving past the timeout
        assert m.session.status()["busy"] and not m.session.status()["hold"]
        closed = time.monotonic()
        page.close()
        _until(lambda: m.session.status()["hold"], timeout=10)
        held = time.monotonic()
        assert any("presence lost" in e["text"] for e in m.session.status()["events"])
        print(f"\npage closed while moving -> hold: {1e3 * (held - closed):.0f} ms (timeout 750 ms)")
    finally:
        m.close()


def test_stop_from_a_real_click_with_the_3d_view(tmp_path: Path, browser: Any) -> None:
    """STOP pressed with the mouse while the boom moves and the 3-D view draws: the hold is
    reached and the page shows it; the latency is printed (benchmarks/web.py measures it)."""
    m = Machine(tmp_path, view=True, heartbeat_s=30.0)
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(m.server.login_url)
        page.wait_for_selector(f"#cell-{CELL}")
        page.frame_locator("#meshcat").locator("canvas").wait_for(timeout=30_000)
        page.evaluate("() => document.getElementById('stop').addEventListener('pointerdown',"
                      " e => { window.__press = performance.timeOrigin + e.timeStamp; }, {capture: true})")
        page.click(f"#cell-{CELL}")
        page.click("#start")
        page.click("#confirm-yes")
        page.wait_for_function("() => document.getElementById('hold-badge').textContent === 'moving'")
        page.wait_for_timeout(1000)
        box = page.locator("#stop").bounding_box()
        assert box is not None
        page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        _until(lambda: m.session.status()["hold"], timeout=10)
        held = time.time()
        page.wait_for_function("() => document.getElementById('hold').textContent.startsWith('HOLD')")
        assert page.locator("#message").text_content() == "safe hold confirmed by the server"
        assert page.locator("#start").is_disabled() and page.locator("#resume").is_enabled()
        assert not m.sim.last_command.enable
        print(f"\nSTOP click -> hold with the 3-D view: {held * 1e3 - page.evaluate('() => window.__press'):.0f} ms")
    finally:
        m.close()
