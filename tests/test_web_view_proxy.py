"""The meshcat 3-D view through the operator server: only for a logged-in operator.

meshcat's own server (loopback) is the reference: the proxy must hand out its files and its
WebSocket messages byte for byte, and refuse them to anyone without the session's ticket, from a
foreign Origin or under a foreign Host. Everything binds 127.0.0.1 and is ended by the fixture.
"""

from __future__ import annotations

import secrets
import socket
import ssl
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
import umsgpack
from meshcat.commands import SetTransform
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

from breaker import load_boom
from breaker.model import default_site
from breaker.viz import Preview
from breaker.web import OperatorServer, Session
from breaker.web.operator import simulated_machine
from tests.web_support import Operator

BOOM = "x88_540r"


class Viewed:
    """A session (without its own preview), a meshcat view and the page server framing it."""

    def __init__(self) -> None:
        boom, site = load_boom(BOOM), default_site(BOOM)
        self.sim, backend = simulated_machine(boom, site, cells=(35,), seed=3)
        self.session = Session(self.sim, backend, site)
        self.session.start_loop()
        self.preview = Preview(boom, q=np.array(site.rest_q))
        self.q = np.array(site.rest_q, dtype=float)
        self.server = OperatorServer(self.session, port=0, meshcat_url=self.preview.url)
        self.server.start()
        self.port = self.server.port
        self.operator = Operator.of(self.server)

    def close(self) -> None:
        self.operator.close()
        self.server.close()
        self.preview.close()
        self.session.close()


@pytest.fixture(scope="module")
def viewed() -> Iterator[Viewed]:
    v = Viewed()
    try:
        yield v
    finally:
        v.close()


def _view_path(v: Viewed) -> str:
    """The view's path from the page's config, and its address names this server."""
    url = v.operator.get("config").json()["meshcat_url"]
    prefix = f"http://localhost:{v.port}/view/"
    assert url.startswith(prefix) and url.endswith("/"), url
    return url[len(f"http://localhost:{v.port}"):]


def _get(v: Viewed, path: str, host: str = "localhost") -> httpx.Response:
    """``GET`` on the page server, as the framed view (under the other loopback name)."""
    return httpx.get(f"http://127.0.0.1:{v.port}{path}", headers={"Host": f"{host}:{v.port}"}, timeout=30)


def _ws(v: Viewed, path: str, origin: str | None = None, host: str = "localhost") -> ClientConnection:
    """A WebSocket to the page server on 127.0.0.1, naming ``host`` in its Host header."""
    sock = socket.create_connection(("127.0.0.1", v.port), timeout=30)
    try:
        return connect(
            f"ws://{host}:{v.port}{path}", sock=sock, origin=origin or f"http://localhost:{v.port}",  # type: ignore[arg-type]
            open_timeout=30, max_size=None,
        )
    except BaseException:
        sock.close()
        raise


def test_without_a_session_the_view_is_refused(viewed: Viewed) -> None:
    anyone = httpx.Client(base_url=viewed.server.url, timeout=30)
    try:
        assert anyone.get("/api/config").status_code == 401
        for path in ("/view/", "/view/x/", f"/view/{secrets.token_urlsafe(32)}/", f"/view/{secrets.token_urlsafe(32)}/main.min.js"):
            assert anyone.get(path).status_code == 401, path
    finally:
        anyone.close()
    for path in ("/view/", f"/view/{secrets.token_urlsafe(32)}/ws"):
        with pytest.raises(InvalidStatus) as refused:
            _ws(viewed, path)
        assert refused.value.response.status_code == 403


def test_with_the_session_the_viewer_loads_as_meshcat_serves_it(viewed: Viewed) -> None:
    path = _view_path(viewed)
    index = _get(viewed, path)
    assert index.status_code == 200 and index.headers["content-type"].startswith("text/html")
    assert "MeshCat.Viewer" in index.text and "viewer.connect(location.href" in index.text
    # framed by the page's origins only; no X-Frame-Options: DENY on the view
    csp = index.headers["content-security-policy"]
    ancestors = next(d for d in csp.split(";") if d.strip().startswith("frame-ancestors")).split()[1:]
    assert f"http://127.0.0.1:{viewed.port}" in ancestors and all(f":{viewed.port}" in a for a in ancestors)
    assert "x-frame-options" not in index.headers
    script = _get(viewed, path + "main.min.js")
    with urllib.request.urlopen(viewed.preview.url + "main.min.js", timeout=30) as direct:  # meshcat itself
        assert script.status_code == 200 and script.content == direct.read()
    assert _get(viewed, path[:-1]).status_code == 308  # relative names need the slash
    assert _get(viewed, path + "%2e%2e/%2e%2e/etc/passwd").status_code == 404
    assert _get(viewed, path + "nothing.js").status_code == 404
    assert httpx.post(f"http://127.0.0.1:{viewed.port}{path}", headers={"Host": f"localhost:{viewed.port}"}).status_code == 405
    # the page may frame its own server's view
    page = viewed.operator.client.get("/")
    assert "frame-src" in page.headers["content-security-policy"]
    assert f"http://localhost:{viewed.port}" in page.headers["content-security-policy"]


def test_a_foreign_host_or_origin_is_refused_even_with_the_ticket(viewed: Viewed) -> None:
    path = _view_path(viewed)
    assert _get(viewed, path, host="evil.example").status_code == 421
    for origin, host in ((f"http://evil.example:{viewed.port}", "localhost"), ("null", "localhost"),
                         (f"http://localhost:{viewed.port}", "evil.example")):
        with pytest.raises(InvalidStatus) as refused:
            _ws(viewed, path + "ws", origin=origin, host=host)
        assert refused.value.response.status_code == 403, (origin, host)


def _until(ws: ClientConnection, found: object) -> bytes:
    """Messages from ``ws`` until one satisfies ``found`` (bounded: 200 messages, 30 s each)."""
    for _ in range(200):
        message = ws.recv(timeout=30)
        assert isinstance(message, bytes)
        if found(message):  # type: ignore[operator]
            return message
    raise AssertionError("the awaited meshcat message never came")


def test_meshcat_messages_arrive_through_the_proxy(viewed: Viewed) -> None:
    path = _view_path(viewed)
    with _ws(viewed, path + "ws") as ws:
        # a command no scene had before: meshcat's own encoding is the reference, byte for byte
        c, s = np.cos(0.3), np.sin(0.3)
        matrix = np.array([[c, -s, 0, 1.5], [s, c, 0, -2.0], [0, 0, 1, 0.25], [0, 0, 0, 1]])
        probe = f"probe-{secrets.token_hex(4)}"
        viewed.preview.vis[probe].set_transform(matrix)
        expected = umsgpack.packb(SetTransform(matrix, f"/meshcat/{probe}").lower())
        _until(ws, lambda m: m == expected)
        # then the boom posed: its links' transforms come through (after the probe: not the dump)
        q = viewed.q.copy()
        q[0] += 0.2
        viewed.preview.set_q(q)
        moved = umsgpack.unpackb(_until(ws, lambda m: b"/meshcat/breaker/boom/" in m))
        assert moved["type"] == "set_transform"
        assert moved["path"].startswith("/meshcat/breaker/boom/")
        # the browser's messages reach meshcat too (a capture request it answers with nothing)
        ws.send(b"{}")


def test_self_signed_certificate_serves_tls(tmp_path: Path) -> None:
    """The generated certificate is valid PEM for its host, its key matches, and the server
    speaks TLS with it (verified against that certificate, on 127.0.0.1)."""
    x509 = pytest.importorskip("cryptography.x509")
    boom, site = load_boom(BOOM), default_site(BOOM)
    sim, backend = simulated_machine(boom, site, cells=(35,), seed=3)
    session = Session(sim, backend, site)
    session.start_loop()
    server = OperatorServer(session, port=0)
    try:
        cert_path, key_path = server._self_signed("127.0.0.1")
        cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
        alt = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert [str(a) for a in alt.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
        assert (cert.not_valid_after_utc - cert.not_valid_before_utc).days == 30
        assert key_path.stat().st_mode & 0o077 == 0
        ssl.create_default_context().load_cert_chain(cert_path, key_path)  # the key is the cert's
        with OperatorServer(session, port=0, certfile=cert_path, keyfile=key_path) as tls:
            tls.start()
            assert tls.url.startswith("https://127.0.0.1:")
            context = ssl.create_default_context(cafile=str(cert_path))
            with httpx.Client(verify=context, timeout=30) as client:
                response = client.get(tls.login_url)
            assert response.status_code == 303 and "Secure" in response.headers["set-cookie"]
        named, _ = server._self_signed("breaker.example")
        alt = x509.load_pem_x509_certificate(named.read_bytes()).extensions.get_extension_for_class(
            x509.SubjectAlternativeName).value
        assert alt.get_values_for_type(x509.DNSName) == ["breaker.example"]
    finally:
        server.close()
        session.close()
