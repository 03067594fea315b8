"""The operator page's web application (FastAPI), served by the process that runs the sequence.

Routes:

====================  ======================================================================
``GET /``             the page (``static/index.html``)
``GET /api/config``   boom, site, grid cells with reachability, the meshcat address
``GET /api/status``   live state; ``?since=N`` adds the events numbered above N
``POST /api/start``   ``{"cell": 35}``: break the rock on a cell (409 with the reason if refused)
``POST /api/stop``    safe hold now (valves neutral, hammer off); never refused
``POST /api/rest``    return to the rest pose
====================  ======================================================================
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel

from breaker.errors import SessionError
from breaker.web.session import Session

STATIC = Path(__file__).resolve().parent / "static"


class StartRequest(BaseModel):
    """Body of ``POST /api/start``."""

    cell: int


class StopRequest(BaseModel):
    """Body of ``POST /api/stop``."""

    reason: str = "operator stop"


def create_app(session: Session, *, meshcat_url: str | None = None) -> FastAPI:
    """The web application for one operator session.

    Args:
        session: The running session (loop thread started by the caller).
        meshcat_url: Address of the meshcat view embedded in the page, if any.
    """
    app = FastAPI(title="breaker operator", docs_url=None, redoc_url=None)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    @app.get("/api/config")
    def config() -> dict[str, Any]:
        site = session.site
        return {
            "boom": session.boom.name,
            "site": site.name,
            "rows": site.rows,
            "columns": site.columns,
            "cell_pitch_m": site.cell_pitch_m,
            "cells": session.cells(),
            "joint_names": list(session.boom.joint_names),
            "meshcat_url": meshcat_url,
        }

    @app.get("/api/status")
    def status(since: int = 0) -> dict[str, Any]:
        return session.status(since)

    @app.post("/api/start")
    def start(body: StartRequest) -> dict[str, Any]:
        try:
            session.request_start(body.cell)
        except SessionError as err:
            raise HTTPException(status_code=409, detail=str(err)) from err
        return {"ok": True, "cell": body.cell}

    @app.post("/api/stop")
    def stop(body: StopRequest | None = None) -> dict[str, Any]:
        session.request_stop((body or StopRequest()).reason)
        return {"ok": True}

    @app.post("/api/rest")
    def rest() -> dict[str, Any]:
        try:
            session.request_rest()
        except SessionError as err:
            raise HTTPException(status_code=409, detail=str(err)) from err
        return {"ok": True}

    return app
