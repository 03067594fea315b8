"""Serving the operator page with uvicorn, in the foreground or in a background thread."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from types import TracebackType

import uvicorn

from breaker.errors import ServerError
from breaker.web.app import create_app
from breaker.web.session import Session


class OperatorServer:
    """The operator page for one session on ``http://host:port/``.

    A context manager; :meth:`close` stops the server (safe twice) but not the session.

    Args:
        session: The session whose page this is.
        host: Address to bind (localhost by default: the page commands a machine).
        port: TCP port; 0 picks a free one.
        meshcat_url: Address of the meshcat view embedded in the page.

    Raises:
        ServerError: The address cannot be bound.
    """

    def __init__(self, session: Session, *, host: str = "127.0.0.1", port: int = 8000, meshcat_url: str | None = None):
        self.session = session
        self.app = create_app(session, meshcat_url=meshcat_url)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host, port))
        except OSError as err:
            self._sock.close()
            raise ServerError(f"cannot listen on {host}:{port}: {err.strerror}") from err
        self.host, self.port = self._sock.getsockname()[:2]
        config = uvicorn.Config(self.app, log_level="warning", access_log=False, lifespan="off")
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None
        self._closed = False

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{self.host}:{self.port}/"

    def serve_forever(self) -> None:
        """Serve in this thread until interrupted, :meth:`request_exit` or :meth:`close`."""
        self._server.run(sockets=[self._sock])

    def request_exit(self) -> None:
        """Ask a serving loop to finish (safe from a signal handler)."""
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
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self._sock.close()

    def __enter__(self) -> OperatorServer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
