"""Shared dependencies of the routers, and the one place domain errors become HTTP errors."""

from __future__ import annotations

import math
from collections.abc import Callable, Coroutine
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.errors import AppError, Conflict, InvalidInput, NotFound, PreconditionFailed, QueueFull, TooLarge
from app.service import Service
from sim.errors import MotionError

STATUS: tuple[tuple[type[Exception], int], ...] = (
    (NotFound, 404),
    (PreconditionFailed, 412),
    (TooLarge, 413),
    (InvalidInput, 422),
    (MotionError, 422),
    (Conflict, 409),
    (QueueFull, 429),
)


def http_error(exc: Exception) -> HTTPException:
    """The HTTP error for a domain error: its status and its one-line message as ``detail``
    (with the file's ``ETag`` when a stored motion cannot be read: it can still be overwritten or
    deleted with If-Match)."""
    for cls, status in STATUS:
        if isinstance(exc, cls):
            headers = {"Retry-After": "5"} if status == 429 else None
            etag = getattr(exc, "etag", None)
            if isinstance(etag, str):
                headers = {**(headers or {}), "ETag": etag}
            return HTTPException(status_code=status, detail=str(exc), headers=headers)
    return HTTPException(status_code=500, detail=f"{type(exc).__name__}: {exc}")


class DomainRoute(APIRoute):
    """An APIRoute whose handler maps ``AppError`` and ``MotionError`` to HTTP errors."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def route_handler(request: Request) -> Response:
            try:
                return await handler(request)
            except (AppError, MotionError) as exc:
                raise http_error(exc) from None
            except StarletteHTTPException as exc:
                cause = exc.__cause__
                if exc.status_code == 400 and isinstance(cause, UnicodeDecodeError):
                    # FastAPI's undocumented 400 for a JSON body that is not UTF-8: the 422 of any
                    # body that is not JSON (RFC 8259 JSON is UTF-8), naming where it breaks
                    raise RequestValidationError([{
                        "type": "json_invalid", "loc": ("body",), "input": None,
                        "msg": f"not UTF-8 at byte {cause.start}: a JSON body is UTF-8 text"}]) from None
                raise

        return route_handler


def router(**kwargs: Any) -> APIRouter:
    """An APIRouter using ``DomainRoute``."""
    return APIRouter(route_class=DomainRoute, **kwargs)


def given_fields(body: BaseModel) -> dict[str, Any]:
    """The fields a client sent: a partial update for the service. A body's fields are not
    nullable (null is refused: leave a field out to keep it) but ``max_total``, whose null means
    no bound (inf)."""
    changes = body.model_dump(exclude_unset=True)
    if "max_total" in changes and changes["max_total"] is None:
        changes["max_total"] = math.inf
    return changes


async def get_service(request: Request) -> Service:
    """The app's service (set up in ``app.main``'s lifespan). A coroutine so that FastAPI calls
    it on the event loop: a plain function would be run in the thread pool for every request,
    two thread hand-offs that each wait for the GIL behind the view's threads (measured: p99 of
    ``GET /api/jobs/{id}`` 24 ms with 5 pollers, the API alone 7 ms)."""
    return request.app.state.service


ServiceDep = Annotated[Service, Depends(get_service)]
