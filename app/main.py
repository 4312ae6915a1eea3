"""Builds the FastAPI app: the routers, the session in ``lifespan``, body limit, error format.

``create_app(workspace)`` returns an app whose lifespan opens the workspace (claims it, marks
jobs an earlier server left unfinished as failed), starts the job manager, and closes both on
shutdown. Errors answer ``{"detail": "<one line>"}``; request validation errors name the field
(``"body.alpha: Input should be a valid number"``). OpenAPI is at /openapi.json, docs at /docs.
"""

from __future__ import annotations

import os
import re
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api import health, jobs, motions, settings
from app.jobs.manager import DEFAULT_MAX_QUEUE, JobManager
from app.service import Service
from app.session import Session
from app.store.storage import DEFAULT_WORKSPACE, TEMPLATES_DIR, Storage
from sim.motion import MAX_FILE_BYTES

MAX_BODY_BYTES = MAX_FILE_BYTES
"""Largest request body accepted [bytes] (the motion reader's own limit)."""


class BodyLimit:
    """ASGI middleware: 413 for a body over ``limit`` bytes, by Content-Length or as it streams."""

    def __init__(self, app: ASGIApp, limit: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.limit = limit

    def _too_large(self, size: int | str) -> HTTPException:
        return HTTPException(413, f"request body is {size} bytes, over the {self.limit}-byte limit")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for key, value in scope.get("headers", []):
            if key == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared > self.limit:
                    await _send_error(send, 413, self._too_large(declared).detail)
                    return
        seen = 0

        async def limited() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise self._too_large(f"more than {self.limit}")
            return message

        await self.app(scope, limited, send)


class Options:
    """ASGI middleware: ``OPTIONS`` on a path the API documents answers 204 with ``Allow``
    listing every method the OpenAPI document gives that path (Starlette's own answer is 405
    naming only the first route's methods)."""

    def __init__(self, app: ASGIApp, openapi: Any) -> None:
        self.app = app
        self._openapi = openapi
        self._paths: list[tuple[re.Pattern[str], set[str]]] | None = None

    def _allowed(self, path: str) -> set[str]:
        if self._paths is None:
            self._paths = [(re.compile("^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(p)) + "$"),
                            {m.upper() for m in ops})
                           for p, ops in self._openapi()["paths"].items()]
        return set().union(*(methods for pattern, methods in self._paths if pattern.match(path)))

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") != "OPTIONS":
            await self.app(scope, receive, send)
            return
        methods = self._allowed(scope.get("path", ""))
        if not methods:
            await self.app(scope, receive, send)
            return
        allow = ", ".join(sorted(methods | {"OPTIONS"}))
        await send({"type": "http.response.start", "status": 204,
                    "headers": [(b"allow", allow.encode())]})
        await send({"type": "http.response.body", "body": b""})


async def _send_error(send: Send, status: int, detail: str) -> None:
    response = JSONResponse({"detail": detail}, status_code=status, headers={"Connection": "close"})
    await response({"type": "http"}, _no_body, send)


async def _no_body() -> Message:
    return {"type": "http.disconnect"}


def _field(loc: Any) -> str:
    return ".".join(str(p) for p in loc) or "request"


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    """422 naming each field at fault; the input is not echoed (it may hold NaN or be huge)."""
    errors = [{"field": _field(e.get("loc", ())), "message": str(e.get("msg", "invalid"))}
              for e in exc.errors()]
    detail = "; ".join(f"{e['field']}: {e['message']}" for e in errors[:5]) or "invalid request"
    return JSONResponse({"detail": detail, "errors": errors[:20]}, status_code=422)


def _document(app: FastAPI) -> Any:
    """``app.openapi`` with the 422 that this API answers (``validation_error``: ``detail`` one
    line, ``errors`` the fields) in place of FastAPI's default schema (``detail`` an array)."""
    from app.api.schemas import ValidationErrorBody

    default = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = default()
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            body = ValidationErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
            for name, sub in body.pop("$defs", {}).items():
                components.setdefault(name, sub)
            components["HTTPValidationError"] = body
            components.pop("ValidationError", None)
            app.openapi_schema = schema
        return app.openapi_schema

    return openapi


def request_stop(app: FastAPI) -> None:
    """Tell the app a shutdown has begun: open event streams send ``event: close`` and end."""
    app.state.stopping.set()


def create_app(workspace: str | os.PathLike[str] = DEFAULT_WORKSPACE, *,
               templates: str | os.PathLike[str] = TEMPLATES_DIR,
               max_queue: int = DEFAULT_MAX_QUEUE, warm: bool = False,
               cancel_grace_s: float = 3.0, max_body_bytes: int = MAX_BODY_BYTES,
               view: dict[str, Any] | None = None, quota_bytes: int | None = None) -> FastAPI:
    """The API app on ``workspace`` (see ``app.store.storage`` for its layout).

    Args:
        workspace: Workspace directory (created if missing).
        templates: Directory of the shipped motion templates.
        max_queue: Most jobs that may wait.
        warm: Start the worker process at start-up rather than at the first job.
        cancel_grace_s: Time a cancelled job may take before its worker is killed.
        max_body_bytes: Largest request body.
        view: Also start the browser view on the same service: keyword arguments of
            ``web.view.start_view`` (``host``, ``port``, ``default_motion``,
            ``environment_map``); None: the API alone.
        quota_bytes: Keep the ended jobs' files within this (``app.jobs.retention``: the oldest go
            first after each job, each removal logged); None: keep them all.
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        storage = Storage(Path(workspace), templates=templates)
        from app.jobs.retention import Policy

        retention = Policy(max_bytes=int(quota_bytes)) if quota_bytes is not None else None
        session = Session(storage, JobManager(storage, max_queue=max_queue,
                                              cancel_grace_s=cancel_grace_s, retention=retention))
        service = Service(session)
        service.start(warm=warm)
        app.state.service = service
        app.state.session = session  # the working state the service runs on (tests look at it)
        app.openapi()  # made now, not by the first /openapi.json or OPTIONS on the event loop (0.2 s)
        app.state.view = None
        try:
            if view is not None:
                from web.view import start_view
                app.state.view = start_view(service, **view)
            yield
        finally:
            if app.state.view is not None:
                app.state.view.close()
            service.close()

    app = FastAPI(title="counterbalance", version="0.1.0", lifespan=lifespan,
                  description="Headless API of the ZMP counterbalance workbench: motions, "
                              "environment, correction settings and jobs.")
    app.state.stopping = threading.Event()
    app.add_exception_handler(RequestValidationError, validation_error)  # type: ignore[arg-type]
    app.add_middleware(BodyLimit, limit=max_body_bytes)
    app.add_middleware(Options, openapi=app.openapi)
    for module in (health, motions, settings, jobs):
        app.include_router(module.api)
    app.openapi = _document(app)  # type: ignore[method-assign]
    return app


def view_update_rate(frames: int) -> float:
    """The view's scene drawing rate [frames/s] (``web.scene_rate``), for ``counterbalance bench``:
    this module is the one of app that imports web."""
    from web.scene_rate import scene_update_rate

    return scene_update_rate(frames)
