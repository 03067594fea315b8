"""Serving the operator page with uvicorn, in the foreground or in a background thread.

Loopback by default. Serving beyond loopback needs TLS: a certificate and key, or, when the
``cryptography`` package is installed, a self-signed pair generated at start. Every address
needs the access token the server prints (see :mod:`breaker.web.security`).
"""

from __future__ import annotations

import asyncio
import contextlib
import datetime
import importlib
import ipaddress
import socket
import tempfile
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import uvicorn

from breaker.errors import ServerError
from breaker.web.app import create_app
from breaker.web.autopilot import AutopilotRunner
from breaker.web.presence import Presence
from breaker.web.security import AccessPolicy, AuditLog, is_loopback
from breaker.web.session import Session


class OperatorServer:
    """The operator page for one session on ``http(s)://host:port/``.

    A context manager; :meth:`close` stops the server (safe twice) but not the session.

    Args:
        session: The session whose page this is.
        host: Address to bind (loopback by default: the page commands a machine).
        port: TCP port; 0 picks a free one.
        meshcat_url: Address of the meshcat view embedded in the page (on loopback: proxied under
            ``/view/`` for logged-in operators, see :mod:`breaker.web.view_proxy`).
        certfile: TLS certificate (PEM); required with ``keyfile`` beyond loopback unless a
            self-signed one can be generated.
        keyfile: The certificate's private key (PEM).
        audit_path: File the operator actions are appended to (None: the log only).
        heartbeat_timeout_s: Longest heartbeat gap while the boom moves before the safe hold (s).
        max_body_bytes: Largest request body accepted.
        autopilot: An autopilot whose targets the page approves or skips (its routes, STOP and
            the presence watch cover it too); started and closed by the caller.

    Raises:
        ServerError: The address cannot be bound, or it is beyond loopback without TLS.
    """

    def __init__(
        self,
        session: Session,
        *,
        host: str = "127.0.0.1",
        port: int = 8000,
        meshcat_url: str | None = None,
        certfile: str | Path | None = None,
        keyfile: str | Path | None = None,
        audit_path: str | Path | None = None,
        heartbeat_timeout_s: float = 1.5,
        max_body_bytes: int = 16 * 1024,
        autopilot: AutopilotRunner | None = None,
    ):
        self.session = session
        if not 0 <= port < 65536:
            raise ServerError(f"port must be 0 to 65535 (0: any free port), got {port}")
        if (certfile is None) != (keyfile is None):
            raise ServerError("TLS needs both a certificate and its key (--cert and --key)")
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        if certfile is None and not is_loopback(host):
            certfile, keyfile = self._self_signed(host)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host, port))
        except (OSError, OverflowError) as err:
            self._sock.close()
            raise ServerError(f"cannot listen on {host}:{port}: {getattr(err, 'strerror', None) or err}") from err
        self._sock.listen(128)  # connections queue from now on, before uvicorn takes the socket
        self.host, self.port = self._sock.getsockname()[:2]
        self.tls = certfile is not None
        self.policy = AccessPolicy(host=str(self.host), port=int(self.port), tls=self.tls,
                                   max_body_bytes=max_body_bytes)
        self.audit = AuditLog(audit_path)
        self.presence = Presence(
            session, timeout_s=heartbeat_timeout_s, autopilot=autopilot,
            on_lost=lambda reason: self.audit.write("server", "presence watch", f"safe hold: {reason}"),
        )
        self._closing = False
        self.app = create_app(
            session, self.policy, presence=self.presence, audit=self.audit, meshcat_url=meshcat_url,
            closing=lambda: self._closing, autopilot=autopilot,
        )
        config = uvicorn.Config(
            self.app, log_level="warning", access_log=False, lifespan="off", timeout_graceful_shutdown=2,
            ssl_certfile=None if certfile is None else str(certfile),
            ssl_keyfile=None if keyfile is None else str(keyfile),
            limit_concurrency=64, h11_max_incomplete_event_size=16 * 1024,
            ws="websockets-sansio", ws_max_size=64 * 1024,  # the 3-D view's WebSocket (view_proxy)
        )
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None
        self._closed = False

    def _self_signed(self, host: str) -> tuple[Path, Path]:
        """A self-signed certificate for ``host`` (30 days), made with ``cryptography``."""
        try:
            x509 = importlib.import_module("cryptography.x509")
            hashes = importlib.import_module("cryptography.hazmat.primitives.hashes")
            serialization = importlib.import_module("cryptography.hazmat.primitives.serialization")
            ec = importlib.import_module("cryptography.hazmat.primitives.asymmetric.ec")
        except ImportError as err:
            raise ServerError(
                f"serving beyond loopback ({host}) needs TLS: give --cert and --key "
                "(or install the cryptography package for a generated self-signed certificate)"
            ) from err
        key = ec.generate_private_key(ec.SECP256R1())
        name = x509.Name([x509.NameAttribute(x509.oid.NameOID.COMMON_NAME, f"breaker {host}")])
        now = datetime.datetime.now(datetime.UTC)
        try:
            alt: Any = x509.IPAddress(ipaddress.ip_address(host))
        except ValueError:
            alt = x509.DNSName(host)
        cert = (
            x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now)
            .not_valid_after(now + datetime.timedelta(days=30))
            .add_extension(x509.SubjectAlternativeName([alt]), critical=False)
            .sign(key, hashes.SHA256())
        )
        self._tmp = tempfile.TemporaryDirectory(prefix="breaker-tls-")
        cert_path, key_path = Path(self._tmp.name) / "cert.pem", Path(self._tmp.name) / "key.pem"
        cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        key_path.write_bytes(key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
        ))
        key_path.chmod(0o600)
        return cert_path, key_path

    @property
    def url(self) -> str:
        """The page's address (without the token)."""
        host = f"[{self.host}]" if ":" in str(self.host) else self.host
        return f"{'https' if self.tls else 'http'}://{host}:{self.port}/"

    @property
    def login_url(self) -> str:
        """The address to print: it carries the access token and opens a session."""
        return f"{self.url}login?token={self.policy.token}"

    def serve_forever(self) -> None:
        """Serve in this thread until interrupted, :meth:`request_exit` or :meth:`close`."""
        self._server.run(sockets=[self._sock])

    def request_exit(self) -> None:
        """Ask a serving loop to finish (safe from a signal handler)."""
        self._closing = True
        self._server.should_exit = True

    def start(self, timeout: float = 10.0) -> None:
        """Serve in a background thread; returns once the server accepts connections.

        Raises:
            ServerError: The server did not come up within ``timeout`` (s).
        """
        self._thread = threading.Thread(
            target=lambda: asyncio.run(self._server.serve(sockets=[self._sock])), name="breaker-web", daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self._server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise ServerError(f"the web server did not start on {self.url}")
            time.sleep(0.02)

    def close(self) -> None:
        """Stop serving. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self.request_exit()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self._sock.close()
        self.presence.close()
        self.audit.close()
        if self._tmp is not None:
            with contextlib.suppress(OSError):
                self._tmp.cleanup()

    def __enter__(self) -> OperatorServer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
