"""The meshcat 3-D view through the operator server, for logged-in operators only.

meshcat's own server listens on loopback (:mod:`breaker.viz.meshcat_server`) but asks no one for
anything: any local process could open it. The page therefore frames the view through its own
server, under ``/view/<ticket>/``: the viewer's files over HTTP (``/view/<ticket>/<file>`` ->
meshcat's ``/static/<file>``) and its WebSocket (``/view/<ticket>/ws`` -> meshcat's ``/``).

The page frames the view under the other loopback name than its own (``localhost`` against
``127.0.0.1``) so Chromium draws it in another renderer process: the WebGL frames cannot delay
the STOP button. That frame is another *site*, where the SameSite=Strict session cookie is never
sent, so the view is opened by a *ticket*: a secret of the operator's session, handed out only
by the authenticated ``/api/config`` and valid as long as the session. Every request also needs
an allowed ``Host`` (the :class:`~breaker.web.security.Guard` checks HTTP ones, this proxy the
WebSocket upgrades) and every WebSocket upgrade an ``Origin`` naming this server.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import urllib.error
import urllib.request
from typing import Any
from urllib.parse import urlsplit

from starlette.concurrency import run_in_threadpool

from breaker.errors import InvalidParameter, RequestRefused
from breaker.web.security import ASGIApp, Receive, Scope, Send, Sessions

#: Where the proxied view lives on the operator server.
PREFIX = "/view/"
#: The viewer's files: names meshcat serves (no ``..``, no query).
_FILE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*(/[A-Za-z0-9_][A-Za-z0-9_.\-]*)*")
#: meshcat's viewer connects to ``ws://<its host>/``; through the proxy it must connect here.
_CONNECT = "viewer.connect();"
_CONNECT_HERE = 'viewer.connect(location.href.replace(/^http/, "ws").replace(/[^/]*([?#].*)?$/, "ws"));'
_TYPES = ("text/html", "text/javascript", "application/javascript", "application/json", "text/css",
          "image/png", "image/jpeg", "text/plain")


class ViewProxy:
    """ASGI wrapper: ``/view/<ticket>/...`` goes to meshcat, everything else to ``app``.

    Args:
        app: The operator application.
        sessions: The operator sessions (their view tickets).
        meshcat_url: The meshcat viewer's address (``http://127.0.0.1:7000/static/``).
        max_message_bytes: Largest WebSocket message accepted from the browser.

    Raises:
        InvalidParameter: ``meshcat_url`` is not an ``http://host:port/`` address.
    """

    def __init__(self, app: ASGIApp, sessions: Sessions, meshcat_url: str, *, max_message_bytes: int = 64 * 1024):
        parts = urlsplit(meshcat_url)
        if parts.scheme != "http" or not parts.hostname or parts.port is None:
            raise InvalidParameter("meshcat_url", meshcat_url, "http://host:port/ (the meshcat server's viewer)")
        self.app = app
        self.sessions = sessions
        self.upstream = f"http://{parts.hostname}:{parts.port}"
        self.max_message_bytes = max_message_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path: str = scope.get("path", "")
        if scope["type"] not in ("http", "websocket") or not path.startswith(PREFIX):
            await self.app(scope, receive, send)
            return
        ticket, _, rest = path[len(PREFIX):].partition("/")
        if scope["type"] == "websocket":
            await self._websocket(scope, receive, send, ticket, rest)
        else:
            await self._http(scope, send, ticket, rest, path)

    def _check_ticket(self, ticket: str) -> None:
        if not self.sessions.view_ticket_valid(ticket):
            raise RequestRefused(401, "not logged in: open the 3-D view from the operator page")

    async def _http(self, scope: Scope, send: Send, ticket: str, rest: str, path: str) -> None:
        """A viewer file (GET or HEAD); Host and body size are the Guard's."""
        try:
            if scope.get("method") not in ("GET", "HEAD"):
                raise RequestRefused(405, "the 3-D view is read only (GET)")
            self._check_ticket(ticket)
            if not path[len(PREFIX) + len(ticket):]:  # /view/<ticket>: relative names need the slash
                await _respond(send, 308, b"", [(b"location", f"{path}/".encode())])
                return
            if rest and not _FILE.fullmatch(rest):
                raise RequestRefused(404, "no such file in the 3-D view")
            status, ctype, body = await run_in_threadpool(self._fetch, rest)
        except RequestRefused as err:
            await _respond(send, err.status, err.reason.encode(), [(b"content-type", b"text/plain; charset=utf-8")])
            return
        if rest in ("", "index.html") and ctype.startswith("text/html"):
            body = body.replace(_CONNECT.encode(), _CONNECT_HERE.encode(), 1)
        await _respond(send, status, b"" if scope.get("method") == "HEAD" else body,
                       [(b"content-type", ctype.encode("latin-1"))], length=len(body))

    def _fetch(self, name: str) -> tuple[int, str, bytes]:
        """meshcat's ``/static/<name>``: (status, content type, body)."""
        try:
            with urllib.request.urlopen(f"{self.upstream}/static/{name}", timeout=10) as r:
                ctype = r.headers.get("content-type", "application/octet-stream")
                if ctype.split(";")[0].strip() not in _TYPES:
                    ctype = "application/octet-stream"
                return r.status, ctype, r.read()
        except urllib.error.HTTPError as err:
            return (404 if err.code == 404 else 502), "text/plain; charset=utf-8", b"not found in the 3-D view"
        except (OSError, ValueError) as err:
            raise RequestRefused(502, f"the 3-D view is not reachable: {err}") from err

    async def _websocket(self, scope: Scope, receive: Receive, send: Send, ticket: str, rest: str) -> None:
        """Relay one browser WebSocket to meshcat's, both ways, until either side closes."""
        from websockets.asyncio.client import connect
        from websockets.exceptions import WebSocketException

        if (await receive())["type"] != "websocket.connect":
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        policy = self.sessions.policy
        origin = headers.get("origin", "")
        try:
            policy.check_host(headers.get("host"))
            if origin.lower() not in policy.origins:
                raise RequestRefused(403, f"Origin {origin[:80]!r} is not this page: refused")
            self._check_ticket(ticket)
            if rest != "ws":
                raise RequestRefused(404, "the 3-D view's WebSocket is .../ws")
        except RequestRefused:
            await send({"type": "websocket.close", "code": 1008})  # the handshake is refused: HTTP 403
            return
        try:
            upstream = await connect(f"ws{self.upstream[4:]}/", max_size=None, open_timeout=10)
        except (OSError, WebSocketException, TimeoutError):
            await send({"type": "websocket.close", "code": 1011})
            return
        await send({"type": "websocket.accept"})

        async def down() -> None:  # meshcat -> browser
            async for message in upstream:
                key = "bytes" if isinstance(message, bytes) else "text"
                await send({"type": "websocket.send", key: message})

        async def up() -> None:  # browser -> meshcat
            while True:
                message = await receive()
                if message["type"] != "websocket.receive":
                    return
                data: Any = message.get("bytes") if message.get("bytes") is not None else message.get("text")
                if data is None or len(data) > self.max_message_bytes:
                    return
                await upstream.send(data)

        tasks = [asyncio.ensure_future(down()), asyncio.ensure_future(up())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            await upstream.close()
            with contextlib.suppress(Exception):  # the browser may already be gone
                await send({"type": "websocket.close", "code": 1000})


async def _respond(send: Send, status: int, body: bytes, headers: list[tuple[bytes, bytes]],
                   length: int | None = None) -> None:
    n = len(body) if length is None else length
    await send({"type": "http.response.start", "status": status,
                "headers": [*headers, (b"content-length", str(n).encode())]})
    await send({"type": "http.response.body", "body": body})
