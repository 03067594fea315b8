"""The operator page's web application (FastAPI), served by the process that runs the sequence.

Routes (every one but ``/login`` and ``/static`` needs the session cookie; every ``POST`` also
needs this server's ``Origin``, JSON content and the ``X-CSRF-Token`` header, see
:mod:`breaker.web.security`):

=======================  ===================================================================
``GET /login?token=T``   the printed address: a session cookie for the server's token
``GET /``                the page (``static/index.html``, with the session's CSRF token)
``GET /api/config``      boom, site, grid cells with reachability, the 3-D view's address
``GET /view/T/...``      the meshcat view through this server (ticket ``T`` from the config;
                         its WebSocket at ``/view/T/ws``), see :mod:`breaker.web.view_proxy`
``GET /api/status``      live state; ``?since=N`` adds the events numbered above N
``GET /api/events``      the same state pushed as server-sent events while it changes
``POST /api/start``      ``{"cell": 35, "confirmed": true}``: break the rock on a cell
``POST /api/stop``       ``{"reason": "..."}``: safe hold now (valves neutral, hammer off)
``POST /api/resume``     ``{"confirmed": true}``: leave the hold, back to standby (moves)
``POST /api/rest``       ``{"confirmed": true}``: fold to the rest pose (moves)
``POST /api/heartbeat``  ``{}``: the operator is there (see :mod:`breaker.web.presence`)
=======================  ===================================================================

With an autopilot (:mod:`breaker.web.autopilot`), under the same rules:

===============================  ===========================================================
``GET /api/autopilot``           its state, the latest scan's detections, the target waiting
                                 for a decision and that decision's one-time ticket
``POST /api/autopilot/approve``  ``{"track": 3, "ticket": "...", "confirmed": true}``: break it
                                 (moves the boom)
``POST /api/autopilot/skip``     ``{"track": 3, "ticket": "..."}``: leave that rock
===============================  ===========================================================

``POST /api/stop`` stops the autopilot too (the attempt under way holds at the next cycle).

A refused request is a 4xx with ``{"detail": reason}``; nothing the client sends gives a 5xx.
"""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import (
    HTMLResponse,
    JSONResponse,
    RedirectResponse,
    Response,
    StreamingResponse,
)
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, ValidationError
from starlette.concurrency import run_in_threadpool

from breaker.errors import RequestRefused, SessionError
from breaker.web.autopilot import AutopilotRunner
from breaker.web.presence import Presence
from breaker.web.security import AccessPolicy, AuditLog, Guard, Sessions, is_loopback
from breaker.web.session import MAX_REASON, Session
from breaker.web.view_proxy import PREFIX, ViewProxy

STATIC = Path(__file__).resolve().parent / "static"


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StartRequest(_Body):
    """Body of ``POST /api/start``."""

    cell: StrictInt = Field(ge=0, le=9999)
    confirmed: StrictBool = False


class StopRequest(_Body):
    """Body of ``POST /api/stop``."""

    reason: str = Field(default="operator stop", max_length=MAX_REASON)


class MoveRequest(_Body):
    """Body of ``POST /api/resume`` and ``POST /api/rest``."""

    confirmed: StrictBool = False


class DecisionRequest(_Body):
    """Body of ``POST /api/autopilot/approve`` and ``/skip``."""

    track: StrictInt = Field(ge=0, le=1_000_000)
    ticket: str = Field(min_length=1, max_length=128)
    confirmed: StrictBool = False


class Heartbeat(_Body):
    """Body of ``POST /api/heartbeat``."""


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise RequestRefused(422, f"number {text[:40]} is out of range")
    return value


def _constant(name: str) -> None:
    raise RequestRefused(422, f"{name} is not a number the API accepts")


def _parse(raw: bytes, model: type[_Body]) -> Any:
    """The request body as ``model``, or :class:`RequestRefused` (422) saying what is wrong."""
    if not raw.strip():
        raw = b"{}"
    try:
        data = json.loads(raw, parse_float=_finite, parse_constant=_constant)
    except (ValueError, RecursionError) as err:  # JSONDecodeError, a huge integer, deep nesting
        raise RequestRefused(422, f"body is not valid JSON: {str(err)[:120]}") from None
    try:
        return model.model_validate(data)
    except ValidationError as err:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or 'body'}: {e['msg']}" for e in err.errors()[:5]
        )
        raise RequestRefused(422, problems[:400]) from None


def _client(request: Request) -> str:
    c = request.client
    return f"{c.host}:{c.port}" if c is not None else "?"


def create_app(
    session: Session,
    policy: AccessPolicy,
    *,
    presence: Presence,
    audit: AuditLog,
    meshcat_url: str | None = None,
    closing: Callable[[], bool] = lambda: False,
    autopilot: AutopilotRunner | None = None,
) -> Any:
    """The web application for one operator session, behind its :class:`Guard`.

    Args:
        session: The running session (loop thread started by the caller).
        policy: Who may use it (token, Host, Origin, body size).
        presence: The operator-presence watch fed by the heartbeats.
        audit: Where operator actions are written.
        meshcat_url: Address of the meshcat view embedded in the page, if any (on loopback: the
            page frames it through this server, see :mod:`breaker.web.view_proxy`).
        closing: Whether the server is shutting down (ends the event streams).
        autopilot: The autopilot whose targets the page approves or skips, if any.
    """
    sessions = Sessions(policy)
    app = FastAPI(title="breaker operator", docs_url=None, redoc_url=None, openapi_url=None)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    page = (STATIC / "index.html").read_text(encoding="utf-8")

    @app.exception_handler(RequestRefused)
    async def refused(request: Request, err: RequestRefused) -> JSONResponse:
        return JSONResponse({"detail": err.reason}, status_code=err.status)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, err: RequestValidationError) -> JSONResponse:
        # the message only: echoing the input back can itself fail (an infinite number)
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in err.errors()[:5])
        return JSONResponse({"detail": problems[:400]}, status_code=422)

    def reader(request: Request) -> str:
        return sessions.operator(dict(request.cookies))

    async def write(request: Request, action: str, model: type[_Body]) -> Any:
        """Checks of a state-changing request; the parsed body. Refusals are audited."""
        try:
            sessions.check_write(dict(request.headers), dict(request.cookies))
            return _parse(await request.body(), model)
        except RequestRefused as err:
            audit.write(_client(request), action, f"refused {err.status}: {err.reason}")
            raise

    async def act(request: Request, action: str, fn: Callable[[], None]) -> dict[str, Any]:
        try:
            await run_in_threadpool(fn)
        except SessionError as err:
            audit.write(_client(request), action, f"refused: {err}")
            raise RequestRefused(409, str(err)) from err
        audit.write(_client(request), action, "ok")
        return {"ok": True}

    async def confirmed_action(
        request: Request, confirmed: bool, action: str, subject: str, fn: Callable[[], None]
    ) -> dict[str, Any]:
        """A command that moves the boom (its body already through :func:`write`): refused
        (428, audited) unless ``confirmed``; the heartbeat clock starts with the motion; then
        done as :func:`act`. ``subject`` names what moves in the refusal ("a start")."""
        if not confirmed:
            audit.write(_client(request), action, "refused: not confirmed")
            raise RequestRefused(428, f"{subject} moves the boom: confirm it (\"confirmed\": true)")
        presence.beat()
        return await act(request, action, fn)

    @app.get("/login", include_in_schema=False)
    def login(request: Request, token: str = "") -> Response:
        try:
            sid, _ = sessions.login(token[:256], _client(request))
        except RequestRefused as err:
            audit.write(_client(request), "login", f"refused: {err.reason}")
            raise
        audit.write(_client(request), "login", "ok")
        response = RedirectResponse("/", status_code=303)
        response.headers["set-cookie"] = sessions.cookie_header(sid)
        return response

    @app.get("/", include_in_schema=False)
    def index(request: Request) -> HTMLResponse:
        csrf = sessions.csrf(request.cookies.get("breaker_session"))
        if csrf is None:
            return HTMLResponse(
                "<!DOCTYPE html><title>breaker: log in</title><p>Not logged in: open the address "
                "<code>breaker serve</code> printed (it carries the access token).</p>",
                status_code=401,
            )
        return HTMLResponse(page.replace("__CSRF_TOKEN__", csrf))

    @app.get("/api/config")
    def config(request: Request) -> dict[str, Any]:
        sid = reader(request)
        site = session.site
        return {
            "boom": session.boom.name,
            "site": site.name,
            "rows": site.rows,
            "columns": site.columns,
            "cell_pitch_m": site.cell_pitch_m,
            "cells": session.cells(),
            "joint_names": list(session.boom.joint_names),
            "meshcat_url": _view_url(meshcat_url, sessions.view_ticket(sid), request.headers.get("host", ""),
                                     policy),
            "heartbeat_timeout_s": presence.timeout_s,
            "autopilot": autopilot is not None,
        }

    def snapshot(since: int) -> dict[str, Any]:
        status = session.status(since)
        status["queue"] = []  # one target at a time: a start while busy is refused
        status["presence_s"] = presence.since_last_s
        return status

    @app.get("/api/status")
    def status(request: Request, since: int = 0) -> dict[str, Any]:
        reader(request)
        return snapshot(since)

    @app.get("/api/events")
    async def events(request: Request, since: int = 0) -> StreamingResponse:
        reader(request)

        async def stream() -> AsyncIterator[str]:
            last_n = max(0, since)
            last_key: tuple[Any, ...] | None = None
            last_sent = 0.0
            loop = asyncio.get_running_loop()
            while not closing() and not await request.is_disconnected():
                s = snapshot(last_n)
                key = (s["state"], s["hold"], s["busy"], s["alive"], s["fault"], s["target"], s["hammer_on"])
                now = loop.time()
                if s["events"] or key != last_key or now - last_sent >= 0.2:
                    if s["events"]:
                        last_n = s["events"][-1]["n"]
                    last_key, last_sent = key, now
                    yield f"data: {json.dumps(s)}\n\n"
                await asyncio.sleep(0.01)

        return StreamingResponse(stream(), media_type="text/event-stream", headers={"X-Accel-Buffering": "no"})

    @app.post("/api/start")
    async def start(request: Request) -> dict[str, Any]:
        body: StartRequest = await write(request, "start", StartRequest)
        result = await confirmed_action(
            request, body.confirmed, f"start on cell {body.cell}", "a start", lambda: session.request_start(body.cell)
        )
        return {**result, "cell": body.cell}

    @app.post("/api/stop")
    async def stop(request: Request) -> dict[str, Any]:
        body: StopRequest = await write(request, "stop", StopRequest)
        session.request_stop(body.reason)  # never waits on the loop
        if autopilot is not None:
            autopilot.stop(body.reason)  # never waits either
        audit.write(_client(request), f"stop: {body.reason}", "ok")
        return {"ok": True}

    async def move(request: Request, action: str, fn: Callable[[], None]) -> dict[str, Any]:
        body: MoveRequest = await write(request, action, MoveRequest)
        return await confirmed_action(request, body.confirmed, action, action, fn)

    @app.post("/api/resume")
    async def resume(request: Request) -> dict[str, Any]:
        return await move(request, "resume", session.request_resume)

    @app.post("/api/rest")
    async def rest(request: Request) -> dict[str, Any]:
        return await move(request, "return to rest", session.request_rest)

    @app.post("/api/heartbeat")
    async def heartbeat(request: Request) -> dict[str, Any]:
        await write(request, "heartbeat", Heartbeat)
        presence.beat()
        return {"ok": True}

    if autopilot is not None:
        _autopilot_routes(app, autopilot, reader, write, act, confirmed_action)
    if not meshcat_url:
        return Guard(app, policy)
    frame_src = " ".join(sorted(policy.origins))  # the view under this server's other loopback name
    return Guard(ViewProxy(app, sessions, meshcat_url), policy, frame_src=frame_src, framed=PREFIX)


def _view_url(meshcat_url: str | None, ticket: str | None, page_host: str, policy: AccessPolicy) -> str | None:
    """The 3-D view's address through this server, under the other loopback name than the page's.

    ``127.0.0.1`` and ``localhost`` are different sites, so Chromium renders the view in its own
    process: its WebGL frames cannot delay the page's STOP button. Beyond loopback the view is
    under the page's own name.
    """
    if not meshcat_url or ticket is None:
        return None
    name = page_host.rsplit(":", 1)[0] if page_host.count(":") == 1 or page_host.startswith("[") else page_host
    if is_loopback(name.strip("[]")):
        name = "localhost" if name != "localhost" else "127.0.0.1"
    scheme = "https" if policy.tls else "http"
    return f"{scheme}://{name}:{policy.port}{PREFIX}{ticket}/"


def _autopilot_routes(
    app: FastAPI, autopilot: AutopilotRunner, reader: Callable[[Request], str],
    write: Callable[[Request, str, type[_Body]], Awaitable[Any]],
    act: Callable[[Request, str, Callable[[], None]], Awaitable[dict[str, Any]]],
    confirmed_action: Callable[[Request, bool, str, str, Callable[[], None]], Awaitable[dict[str, Any]]],
) -> None:
    """The autopilot's routes: its state, approve and skip (both through :meth:`Sessions.check_write`)."""

    @app.get("/api/autopilot")
    def autopilot_state(request: Request) -> dict[str, Any]:
        reader(request)
        return autopilot.state()

    @app.post("/api/autopilot/approve")
    async def approve(request: Request) -> dict[str, Any]:
        body: DecisionRequest = await write(request, "autopilot approve", DecisionRequest)
        result = await confirmed_action(
            request, body.confirmed, f"autopilot approve rock {body.track}", "an approved target",
            lambda: autopilot.decide(body.track, body.ticket, "approve"),
        )
        return {**result, "track": body.track}

    @app.post("/api/autopilot/skip")
    async def skip(request: Request) -> dict[str, Any]:
        body: DecisionRequest = await write(request, "autopilot skip", DecisionRequest)
        result = await act(request, f"autopilot skip rock {body.track}", lambda: autopilot.decide(body.track, body.ticket, "skip"))
        return {**result, "track": body.track}
