"""/api/jobs: submit, list, state, progress events (SSE), live frames, cancel, trace, files."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from typing import Annotated, Any

from fastapi import Path, Query, Request, Response
from fastapi.responses import FileResponse, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from app.api.deps import ServiceDep, given_fields, router
from app.api.schemas import LEFT_OUT, Frame, Job, TraceColumns, errors, event_stream
from app.api.settings import EnvironmentBody, SettingsBody
from app.errors import InvalidInput, NotFound
from app.jobs import kinds
from app.jsonsafe import finite
from app.store.names import FILE_NAME_REGEX, NAME_REGEX
from sim.trace_io import count_rows, json_column, read_columns
from sim.trace_io import header as trace_header

api = router(prefix="/api/jobs", tags=["jobs"])

JobId = Annotated[int, Path(ge=1, le=2**53, description="job id")]
EVENT_POLL_S = 0.1
FRAME_IDLE_S = 0.5
"""Longest wait of the frames stream for a new frame before it looks at the job, the client and
the server's shutdown again [s] (a new frame wakes it at once)."""
HEARTBEAT_S = 10.0
FILE_TYPES = {"csv": "text/csv", "json": "application/json", "xml": "application/xml", "png": "image/png",
              "svg": "image/svg+xml", "": "application/octet-stream"}


_MAX_VALUES = 10


class SweepBody(BaseModel):
    """A sweep job's grid (kind "sweep"): the fields to vary around the job's specification, each
    with its values; the grid is their product (at most 100 cells)."""

    model_config = ConfigDict(extra="forbid", strict=True)
    kind: str = Field("regular", description="each cell a regular run or a whole experiment",
                      json_schema_extra={"enum": ["regular", "experiment"]})
    slope: list[float] | None = Field(None, min_length=1, max_length=_MAX_VALUES, description="[rad]")
    wind_x: list[float] | None = Field(None, min_length=1, max_length=_MAX_VALUES, description="[N] (head wind < 0)")
    wind_y: list[float] | None = Field(None, min_length=1, max_length=_MAX_VALUES, description="[N]")
    alpha: list[float] | None = Field(None, min_length=1, max_length=_MAX_VALUES)
    iterations: list[int] | None = Field(None, min_length=1, max_length=_MAX_VALUES)
    joints: list[list[str]] | None = Field(None, min_length=1, max_length=_MAX_VALUES,
                                           description="joint sets (Table 3.3 names)")

    def options(self) -> dict[str, Any]:
        axes = {k: v for k, v in self.model_dump().items() if k != "kind" and v is not None}
        return {"kind": self.kind, "axes": axes}


class SuggestBody(BaseModel):
    """A suggest job's options (kind "suggest")."""

    model_config = ConfigDict(extra="forbid", strict=True)
    max_joints: int = Field(2, ge=1, le=3, description="largest joint set ranked")
    verify: int = Field(0, ge=0, le=10, description="best sets run as experiments, with the robot's torso "
                        "joints (0: rank only)")


class JobBody(BaseModel):
    """A job to run: its kind, the motion (default: the session's; an experiment plays its
    preset's), overrides for this job on top of the session's values (an experiment's: on top of
    its preset's environment and joints). The job's record is the resolved specification."""

    model_config = ConfigDict(extra="forbid", strict=True)
    kind: str = Field(description=f"one of {', '.join(kinds.KINDS)}",
                      json_schema_extra={"enum": list(kinds.KINDS)})
    motion: str = Field(LEFT_OUT, description="motion name; the session's motion if omitted (an "
                        "experiment plays its preset's: leave it out)",
                        json_schema_extra={"pattern": NAME_REGEX})
    preset: str = Field(LEFT_OUT, description="experiment preset (experiment jobs only)",
                        json_schema_extra={"enum": list(kinds.presets())})
    environment: EnvironmentBody | None = Field(None, description="overrides for this job only")
    settings: SettingsBody | None = Field(None, description="overrides for this job only")
    sweep: SweepBody | None = Field(None, description="the grid of a sweep job (kind sweep only)")
    suggest: SuggestBody | None = Field(None, description="the options of a suggest job (kind suggest only)")


def _public(snapshot: dict[str, Any]) -> dict[str, Any]:
    return finite({k: v for k, v in snapshot.items() if k != "version"})


@api.post("", status_code=202, response_model=Job, responses=errors(404, 413, 422, 429),
          summary="Queue a job (202 with its id; 429 when the queue is full)")
def submit(body: JobBody, service: ServiceDep) -> dict[str, Any]:
    if body.sweep is not None and body.kind != "sweep":
        raise InvalidInput(f"sweep: only sweep jobs take a sweep, not {body.kind} jobs", field="sweep")
    if body.suggest is not None and body.kind != "suggest":
        raise InvalidInput(f"suggest: only suggest jobs take suggest options, not {body.kind} jobs", field="suggest")
    if body.kind == "sweep" and body.sweep is None:
        raise InvalidInput("sweep: a sweep job needs its grid (sweep.slope, sweep.wind_x, ...)", field="sweep")
    options = body.sweep.options() if body.sweep is not None else (
        body.suggest.model_dump() if body.suggest is not None else None)
    job = service.submit(body.kind, motion=body.motion, preset=body.preset,
                         environment=given_fields(body.environment) if body.environment else None,
                         settings=given_fields(body.settings) if body.settings else None,
                         options=options)
    return _public(job.to_dict())


def _encode_job(snapshot: dict[str, Any]) -> bytes:
    """A job's snapshot as its ``Job`` answer's JSON (what the response model would send)."""
    return Job.model_validate(_public(snapshot)).model_dump_json(by_alias=True).encode()


@api.get("", response_model=list[Job], responses=errors(422), summary="Jobs, newest first")
async def list_jobs(service: ServiceDep, limit: Annotated[int, Query(ge=1, le=1000)] = 100,
                    offset: Annotated[int, Query(ge=0, le=2**53)] = 0) -> Response:
    # polled by every open view: answered from the bytes of the last listing, each job encoded
    # once per change of it; only what this server has not encoded yet is read off the loop
    body = service.job_listing(_encode_job, limit=limit, offset=offset, cached_only=True)
    if body is None:
        body = await run_in_threadpool(service.job_listing, _encode_job, limit=limit, offset=offset)
    return Response(body, media_type="application/json")


@api.get("/{job_id}", response_model=Job, responses=errors(404, 422),
         summary="A job: state, progress, summary, error, files")
async def get_job(job_id: JobId, service: ServiceDep) -> dict[str, Any]:
    # on the event loop: a live job is answered from memory, an older one from SQLite (one row)
    return _public(service.job(job_id).to_dict())


@api.post("/{job_id}/cancel", status_code=202, response_model=Job, responses=errors(404, 409, 422),
          summary="Cancel a job (queued: at once; running: the worker stops it)")
def cancel(job_id: JobId, service: ServiceDep) -> dict[str, Any]:
    return _public(service.cancel(job_id).to_dict())


def _event(name: str, data: dict[str, Any]) -> str:
    return f"event: {name}\ndata: {json.dumps(_public(data))}\n\n"


@api.get("/{job_id}/events",
         summary="Progress as server-sent events ('progress', then 'end'; 'close' if the server stops)",
         response_class=StreamingResponse, responses={**event_stream(["progress", "end", "close"], Job), **errors(404, 422)})
async def events(job_id: JobId, service: ServiceDep, request: Request) -> StreamingResponse:
    first = service.job(job_id)  # 404 before the stream starts
    stopping = request.app.state.stopping

    async def stream():
        job, version, quiet = first, None, 0.0
        while True:
            if job.version != version or version is None:
                version = job.version
                name = "end" if job.ended else "progress"
                yield _event(name, job.to_dict())
                quiet = 0.0
                if name == "end":
                    return
            elif quiet >= HEARTBEAT_S:
                yield ": keep-alive\n\n"
                quiet = 0.0
            await asyncio.sleep(EVENT_POLL_S)
            quiet += EVENT_POLL_S
            if await request.is_disconnected():
                return
            job = service.job(job_id)
            if stopping.is_set():
                yield _event("close", job.to_dict())  # the server is shutting down
                return

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


@api.get("/{job_id}/frame", response_model=Frame, responses=errors(404, 422),
         summary="The latest live frame of a job: pose, base, ZMP, CoM, CoP, FZMP, polygons (404 if none yet)")
async def frame(job_id: JobId, service: ServiceDep) -> dict[str, Any]:
    # on the event loop: answered from memory (NotFound from SQLite for a job of another server)
    found = service.frame(job_id)
    if found is None:
        raise NotFound(f"job {job_id} has no frame yet")
    return finite(found)


@api.get("/{job_id}/frames",
         summary="Live frames as server-sent events ('frame' for each new one while the job is "
                 "active, then 'end' with the job; 'close' if the server stops)",
         response_class=StreamingResponse, responses={**event_stream(["frame", "end", "close"], Frame, Job), **errors(404, 422)})
async def frames(job_id: JobId, service: ServiceDep, request: Request) -> StreamingResponse:
    service.job(job_id)  # 404 before the stream starts
    stopping = request.app.state.stopping
    loop = asyncio.get_running_loop()
    wake = asyncio.Event()
    # woken by each frame the dispatcher receives, not polled: a poll every 1/60 s saw 37 of the
    # worker's 60 frames a second under load (python -m app.load)
    unlisten = service.listen_frames(job_id, lambda: loop.call_soon_threadsafe(wake.set))

    async def stream():
        seq, last_sent = None, time.monotonic()
        try:
            while True:
                wake.clear()
                job = service.job(job_id)  # before the frame: the last one is not missed
                latest = service.frame(job_id)
                if latest is not None and latest.get("seq") != seq:
                    seq = latest.get("seq")
                    yield f"event: frame\ndata: {json.dumps(finite(latest))}\n\n"
                    last_sent = time.monotonic()
                if job.ended:
                    yield _event("end", job.to_dict())
                    return
                if stopping.is_set():
                    yield _event("close", job.to_dict())  # the server is shutting down
                    return
                if time.monotonic() - last_sent >= HEARTBEAT_S:
                    yield ": keep-alive\n\n"
                    last_sent = time.monotonic()
                try:
                    await asyncio.wait_for(wake.wait(), timeout=FRAME_IDLE_S)
                except TimeoutError:
                    pass
                if await request.is_disconnected():
                    return
        finally:
            unlisten()

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


MAX_TRACE_VALUES = 2_000_000
"""Most values one trace request answers (about 20 MB of JSON, built column by column off the
event loop): rows (one every ``stride`` steps) times columns. Without a stride the smallest one
within it is used (a 13.5 s walk's whole trace: stride 1; a 120 s run's: 5); the whole trace is
the file ``trace.csv`` (``/files/trace.csv``, streamed from disk)."""


_TRACE_BUILDS = threading.BoundedSemaphore(1)
"""One trace answer is made at a time: two made at once took turns holding the interpreter and
left the event loop waiting behind both (GET /api/health 283 ms against 58 ms with one)."""


def _trace_body(job_id: int, path, names: list[str], steps: int, stride: int) -> bytes:
    """The JSON of ``TraceColumns``, one column encoded at a time (each a few milliseconds of
    work holding the interpreter, so the event loop is never held up for long)."""
    with _TRACE_BUILDS:
        return _encode_trace(job_id, path, names, steps, stride)


def _encode_trace(job_id: int, path, names: list[str], steps: int, stride: int) -> bytes:
    data = read_columns(path, names, stride)
    head = json.dumps({"job": job_id, "steps": steps, "stride": stride})[:-1].encode()
    parts = [json.dumps(name).encode() + b":" + json.dumps(json_column(name, data.pop(name))).encode()
             for name in names]
    return head + b', "columns": {' + b", ".join(parts) + b"}}"


@api.get("/{job_id}/trace", response_model=TraceColumns, responses=errors(404, 422),
         summary="Per-step data as JSON columns (every stride-th step; at most 2,000,000 values: "
                 "the whole trace is the file trace.csv)")
async def trace(job_id: JobId, service: ServiceDep,
                stride: Annotated[int | None, Query(ge=1, le=100_000, description=(
                    "every stride-th step; default: the smallest stride that keeps the answer "
                    f"within {MAX_TRACE_VALUES:,} values (rows x columns)"))] = None,
                columns: Annotated[str | None, Query(description="comma-separated column names")] = None,
                ) -> Response:
    path = service.trace(job_id)
    known = await run_in_threadpool(trace_header, path)
    names = [c for c in columns.split(",") if c] if columns else known
    unknown = [c for c in names if c not in known]
    if unknown:
        raise InvalidInput(f"columns: unknown column {unknown[0]!r} (known: {', '.join(known[:6])}, ...)",
                           field="columns")
    steps = await run_in_threadpool(count_rows, path)
    per_row = max(1, len(names))
    fit = max(1, -(-steps * per_row // MAX_TRACE_VALUES))  # the smallest stride within the bound
    if stride is None:
        stride = fit
    elif -(-steps // stride) * per_row > MAX_TRACE_VALUES:
        raise InvalidInput(f"stride: {-(-steps // stride)} rows x {per_row} columns is over the "
                           f"{MAX_TRACE_VALUES} values one request answers; give stride >= {fit} or fewer "
                           f"columns, or download the whole trace: /api/jobs/{job_id}/files/trace.csv",
                           field="stride")
    body = await run_in_threadpool(_trace_body, job_id, path, names, steps, stride)
    return Response(body, media_type="application/json")


@api.get("/{job_id}/files/{name}", summary="A file of the job (e.g. trace.csv, summary.json)",
         response_class=FileResponse,
         responses={200: {"content": {t: {"schema": {"type": "string", "format": "binary"}}
                                      for t in FILE_TYPES.values()}, "description": "the file"},
                    **errors(404, 422)})
def job_file(job_id: JobId, name: Annotated[str, Path(json_schema_extra={"pattern": FILE_NAME_REGEX},
                                                     description="file name")],
             service: ServiceDep) -> FileResponse:
    path = service.job_file(job_id, name)
    media = FILE_TYPES.get(path.suffix.lstrip("."), FILE_TYPES[""])
    return FileResponse(path, media_type=media, filename=name)
