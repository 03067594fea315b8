"""Talking to the operator server as its operator: logged in, with its Origin and CSRF token."""

from __future__ import annotations

import re
from typing import Any

import httpx

from breaker.web import OperatorServer

_CSRF = re.compile(r'<meta name="csrf-token" content="([^"]+)">')


class Operator:
    """An HTTP client holding a session of ``server`` (a context manager).

    Args:
        url: The page's address (``http://127.0.0.1:PORT/``).
        token: The server's access token.
    """

    def __init__(self, url: str, token: str):
        self.url = url
        self.client = httpx.Client(base_url=url, timeout=30)
        response = self.client.get("/login", params={"token": token})
        if response.status_code != 303:
            raise AssertionError(f"login refused: {response.status_code} {response.text}")
        page = self.client.get("/")
        match = _CSRF.search(page.text)
        if match is None:
            raise AssertionError("no CSRF token on the page")
        self.csrf = match.group(1)
        self.origin = url.rstrip("/")

    @classmethod
    def of(cls, server: OperatorServer) -> Operator:
        """A session of a server running in this process."""
        return cls(server.url, server.policy.token)

    @classmethod
    def from_login_url(cls, login_url: str) -> Operator:
        """A session from the address ``breaker serve`` printed."""
        base, token = login_url.split("login?token=", 1)
        return cls(base, token)

    @property
    def headers(self) -> dict[str, str]:
        """The headers a state-changing request from the page carries."""
        return {"Origin": self.origin, "X-CSRF-Token": self.csrf}

    def post(self, path: str, body: Any = None) -> httpx.Response:
        """``POST /api/<path>`` as the page does."""
        return self.client.post("/api/" + path, json={} if body is None else body, headers=self.headers)

    def get(self, path: str) -> httpx.Response:
        """``GET /api/<path>``."""
        return self.client.get("/api/" + path)

    def status(self) -> dict[str, Any]:
        """The server's status."""
        result: dict[str, Any] = self.get("status").json()
        return result

    def close(self) -> None:
        """Close the client."""
        self.client.close()

    def __enter__(self) -> Operator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
