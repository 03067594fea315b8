"""Who may drive the boom from the operator page: access token, sessions, Host, Origin, limits.

The page commands a ten-tonne machine, and any other page the operator's browser opens (another
port on the same host is the *same site* for cookies) could send it requests. So:

- The server makes a secret token at start and prints it in the page's address (``/login?token=``);
  the token buys a session cookie (HttpOnly, SameSite=Strict, Secure under TLS); a cookie the
  server did not issue is never adopted.
- Every state-changing request needs that session, JSON content, an ``Origin`` header naming this
  server, and the session's CSRF token in ``X-CSRF-Token`` (another origin can neither read the
  token nor forge the header without a CORS preflight, which is never granted).
- Every request's ``Host`` header must name this server (DNS rebinding), and request bodies are
  limited in size.

:class:`AccessPolicy` holds the rules; :class:`Guard` is the ASGI middleware that enforces the
per-request ones (Host, body size, security headers); :class:`Sessions` the cookie sessions; the
FastAPI routes call :meth:`Sessions.operator` and :meth:`Sessions.check_write`.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import secrets
import threading
import time
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from breaker.errors import InvalidParameter, RequestRefused

_audit_log = logging.getLogger("breaker.web.audit")

COOKIE = "breaker_session"
CSRF_HEADER = "x-csrf-token"

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]



def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine's loopback."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _host_names(host: str, port: int) -> frozenset[str]:
    """``Host`` header values that name this server."""
    names = {host}
    if is_loopback(host) or host in ("0.0.0.0", "::"):
        names |= {"127.0.0.1", "localhost", "[::1]"}
    if ":" in host and not host.startswith("["):
        names.add(f"[{host}]")
    return frozenset(f"{n}:{port}" for n in names if ":" not in n or n.startswith("["))


@dataclass(frozen=True)
class AccessPolicy:
    """What a request to the operator server must satisfy.

    Attributes:
        host: The address the server binds.
        port: Its TCP port.
        tls: Whether the server speaks HTTPS.
        token: The secret that opens a session (printed with the address).
        max_body_bytes: Largest request body accepted.
        session_lifetime_s: How long a session cookie stays valid (s).
        extra_hosts: More ``host:port`` values accepted in ``Host`` (a DNS name of the server).
    """

    host: str
    port: int
    tls: bool = False
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24), repr=False)
    max_body_bytes: int = 16 * 1024
    session_lifetime_s: float = 12 * 3600.0
    extra_hosts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise InvalidParameter("port", self.port, "1 to 65535 (the bound port)")
        if len(self.token) < 16:
            raise InvalidParameter("token", "<hidden>", "at least 16 characters")
        if not 0 < self.max_body_bytes <= 1 << 20:
            raise InvalidParameter("max_body_bytes", self.max_body_bytes, "1 B to 1 MiB")
        if not self.session_lifetime_s > 0:
            raise InvalidParameter("session_lifetime_s", self.session_lifetime_s, "> 0 s")

    @property
    def hosts(self) -> frozenset[str]:
        """The ``Host`` header values accepted."""
        return _host_names(self.host, self.port) | frozenset(self.extra_hosts)

    @property
    def origins(self) -> frozenset[str]:
        """The ``Origin`` header values accepted on state-changing requests."""
        scheme = "https" if self.tls else "http"
        return frozenset(f"{scheme}://{h}" for h in self.hosts)

    def check_host(self, host: str | None) -> None:
        """Raises :class:`RequestRefused` (421) unless ``host`` names this server."""
        if host is None or host.lower() not in self.hosts:
            raise RequestRefused(421, f"Host {str(host)[:80]!r} is not this server (DNS rebinding refused)")

    def check_token(self, token: str) -> bool:
        """Whether ``token`` is the server's secret (constant time)."""
        return hmac.compare_digest(token.encode("utf-8", "replace"), self.token.encode())


@dataclass
class _Entry:
    csrf: str
    view: str
    client: str
    expires: float


class Sessions:
    """Operator sessions: cookie id -> CSRF token. Thread-safe.

    Args:
        policy: The access rules (token, lifetime, origins).
    """

    def __init__(self, policy: AccessPolicy):
        self.policy = policy
        self._lock = threading.Lock()
        self._entries: dict[str, _Entry] = {}

    def login(self, token: str, client: str) -> tuple[str, str]:
        """A new session for the holder of the server's token: (cookie id, CSRF token).

        Raises:
            RequestRefused: 403, the token is wrong.
        """
        if not self.policy.check_token(token):
            raise RequestRefused(403, "wrong access token: open the address the server printed")
        sid, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        now = time.monotonic()
        with self._lock:
            self._entries = {k: e for k, e in self._entries.items() if e.expires > now}
            if len(self._entries) >= 64:  # bounded: the oldest goes
                oldest = min(self._entries, key=lambda k: self._entries[k].expires)
                del self._entries[oldest]
            self._entries[sid] = _Entry(csrf, secrets.token_urlsafe(32), client, now + self.policy.session_lifetime_s)
        return sid, csrf

    def csrf(self, sid: str | None) -> str | None:
        """The CSRF token of a live session, None if ``sid`` is none of ours."""
        if not sid or len(sid) > 128:
            return None
        with self._lock:
            entry = self._entries.get(sid)
            if entry is None or entry.expires <= time.monotonic():
                return None
            return entry.csrf

    def view_ticket(self, sid: str) -> str | None:
        """The ticket that opens the 3-D view for a live session (None if ``sid`` is none of ours)."""
        with self._lock:
            entry = self._entries.get(sid)
            if entry is None or entry.expires <= time.monotonic():
                return None
            return entry.view

    def view_ticket_valid(self, ticket: str) -> bool:
        """Whether ``ticket`` is the view ticket of a live session (constant time per session)."""
        if not ticket or len(ticket) > 128:
            return False
        given, now, found = ticket.encode("utf-8", "replace"), time.monotonic(), False
        with self._lock:
            for entry in self._entries.values():
                found |= hmac.compare_digest(given, entry.view.encode()) and entry.expires > now
        return found

    def operator(self, cookies: dict[str, str]) -> str:
        """The session id of an authenticated read.

        Raises:
            RequestRefused: 401, no valid session cookie.
        """
        sid = cookies.get(COOKIE)
        if sid is None or self.csrf(sid) is None:
            raise RequestRefused(401, "not logged in: open the address the server printed (with its token)")
        return sid

    def check_write(self, headers: dict[str, str], cookies: dict[str, str]) -> str:
        """Checks of a state-changing request, in order; returns the session id.

        Raises:
            RequestRefused: 403 (foreign or missing Origin, missing or wrong CSRF token), 415 (not
                JSON), 401 (no valid session).
        """
        origin = headers.get("origin")
        if origin is None or origin.lower() not in self.policy.origins:
            raise RequestRefused(403, f"Origin {str(origin)[:80]!r} is not this page: refused")
        ctype = headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise RequestRefused(415, f"content type must be application/json, got {ctype[:60]!r}")
        sid = self.operator(cookies)
        expected = self.csrf(sid) or ""
        given = headers.get(CSRF_HEADER, "")
        if not given or not hmac.compare_digest(given.encode("utf-8", "replace"), expected.encode()):
            raise RequestRefused(403, "missing or wrong CSRF token: reload the page")
        return sid

    def cookie_header(self, sid: str) -> str:
        """The ``Set-Cookie`` value for a new session."""
        secure = "; Secure" if self.policy.tls else ""
        life = int(self.policy.session_lifetime_s)
        return f"{COOKIE}={sid}; HttpOnly; SameSite=Strict; Path=/; Max-Age={life}{secure}"


class AuditLog:
    """Operator actions appended to a file, one JSON object a line, flushed at once.

    Each line: ``time`` (UTC, ISO 8601), ``client`` (address:port), ``action``, ``result``.
    Every line also goes to the ``breaker.web.audit`` logger. A context manager; :meth:`close`
    is safe twice.

    Args:
        path: The file (appended to; its folder must exist); None: the logger only.

    Raises:
        InvalidParameter: The file cannot be opened for appending.
    """

    def __init__(self, path: str | Path | None):
        self.path = None if path is None else Path(path)
        self._file: TextIO | None = None
        if self.path is not None:
            try:
                self._file = self.path.open("a", encoding="utf-8")
            except OSError as err:
                raise InvalidParameter("audit log", str(path), f"a writable file ({err.strerror})") from err
        self._lock = threading.Lock()

    def write(self, client: str, action: str, result: str) -> None:
        """One line for one operator action (strings cut to 200 characters)."""
        now = time.time()
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(now)) + f".{int(now * 1000) % 1000:03d}Z"
        line = json.dumps({"time": stamp, "client": client[:80], "action": action[:200], "result": result[:200]})
        _audit_log.info("%s", line)
        with self._lock:
            if self._file is not None and not self._file.closed:
                self._file.write(line + "\n")
                self._file.flush()

    def close(self) -> None:
        """Close the file. Safe to call twice."""
        with self._lock:
            if self._file is not None:
                self._file.close()

    def __enter__(self) -> AuditLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"cache-control", b"no-store"),
    (b"cross-origin-resource-policy", b"same-origin"),
]


class Guard:
    """ASGI middleware: the ``Host`` allow-list, the body size limit and security headers.

    Args:
        app: The application behind it.
        policy: The rules.
        frame_src: Where the page may frame from (the 3-D view's origin), if anywhere else.
        framed: Path prefix of the pages this server's own page frames (the 3-D view): they may
            be framed by this server's origins, and run meshcat's inline script and WebGL.
    """

    def __init__(self, app: ASGIApp, policy: AccessPolicy, frame_src: str | None = None, framed: str | None = None):
        self.app = app
        self.policy = policy
        csp = "default-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
        if frame_src:
            csp += f"; frame-src {frame_src}"
        self._headers = [*_HEADERS, (b"content-security-policy", csp.encode()), (b"x-frame-options", b"DENY")]
        self.framed = framed
        view_csp = (
            "default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval'; style-src 'self' 'unsafe-inline'; "
            "img-src 'self' data: blob:; connect-src 'self' data: blob:; worker-src 'self' blob:; object-src 'none'; "
            f"base-uri 'none'; form-action 'none'; frame-ancestors {' '.join(sorted(policy.origins))}"
        )
        self._framed_headers = [*_HEADERS, (b"content-security-policy", view_csp.encode())]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        length = headers.get("content-length")
        limit = self.policy.max_body_bytes
        try:
            if length is not None and (not length.isdigit() or int(length) > limit):
                raise RequestRefused(413, f"request body over {limit} bytes")
            try:
                self.policy.check_host(headers.get("host"))
            except RequestRefused:
                await _drain(receive, limit)  # an unread body would reset the connection
                raise
        except RequestRefused as err:
            await _reply(send, err.status, err.reason, self._headers)
            return
        received = 0

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise RequestRefused(413, f"request body over {limit} bytes")
            return message

        started = False
        extra = self._framed_headers if self.framed and scope.get("path", "").startswith(self.framed) else self._headers

        async def secured_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message["headers"] = [*message.get("headers", []), *extra]
            await send(message)

        try:
            await self.app(scope, limited_receive, secured_send)
        except RequestRefused as err:
            if not started:
                await _reply(send, err.status, err.reason, self._headers)


async def _drain(receive: Receive, limit: int) -> None:
    """Read and drop a request body of at most ``limit`` bytes."""
    seen = 0
    while seen <= limit:
        message = await receive()
        if message["type"] != "http.request":
            return
        seen += len(message.get("body", b""))
        if not message.get("more_body", False):
            return


async def _reply(send: Send, status: int, reason: str, headers: list[tuple[bytes, bytes]]) -> None:
    body = json.dumps({"detail": reason}).encode()
    await send({
        "type": "http.response.start", "status": status,
        "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"), *headers],
    })
    await send({"type": "http.response.body", "body": body})
