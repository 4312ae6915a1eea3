"""What the API answers, as models for the OpenAPI document: every route's body and errors.

The request bodies document the run specification's constraints (ranges, choices) in the schema
without enforcing them in pydantic, so that sim's own validation answers with its messages
(``settings.alpha: must be in (0, 1], got 2.0``), the one 422 the document describes.
"""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

from pydantic import BaseModel, ConfigDict, Field, create_model

from app.store.storage import ACTIVE_STATES, TERMINAL_STATES
from sim.counterbalance import CorrectionConfig
from sim.record import Column
from sim.summary import Summary
from sim.trace_io import LIVE

# -- errors --------------------------------------------------------------------------------------


class ErrorBody(BaseModel):
    """An error: one line naming what was wrong."""

    detail: str


class FieldError(BaseModel):
    field: str = Field(description="where: body.alpha, path.name, query.limit, ...")
    message: str


class ValidationErrorBody(BaseModel):
    """A refused input (422): one line, and for a request that does not fit the schema the
    fields at fault."""

    detail: str
    errors: list[FieldError] | None = None


_MEANING = {400: "the request could not be read (the client left mid-body)",
            404: "no such motion, job or file",
            409: "conflicts with the current state",
            412: "If-Match / If-None-Match does not hold (a stale write)",
            413: "request body over the size limit",
            422: "invalid input; detail names the field",
            429: "the job queue is full (Retry-After)"}


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` entry of a route that can answer these error statuses."""
    return {code: {"model": ValidationErrorBody if code == 422 else ErrorBody, "description": _MEANING[code]}
            for code in codes}


# -- session values ------------------------------------------------------------------------------

_PY_TYPES = {tuple: list[str], float: float, int: int, str: str, bool: bool}
STRICT = ConfigDict(extra="forbid", strict=True)
"""Request bodies: no unknown field, no boolean for a number."""
LEFT_OUT: Any = None
"""The default of a request body's field that is not nullable: None when the field is left out
(pydantic does not validate defaults), while a null sent is refused. Typed Any for the checker:
the field's annotation is what a client may send, not None."""


def _settings_model(body: bool) -> type[BaseModel]:
    """``CorrectionConfig`` as a pydantic model: as answered (every field; ``max_total`` null for no
    bound), or as a request body (every field optional, strict, its constraints in the schema)."""
    docs, limits = CorrectionConfig.describe(), CorrectionConfig.constraints()
    defaults = CorrectionConfig()
    spec: dict[str, Any] = {}
    for f in fields(CorrectionConfig):
        typ = _PY_TYPES[type(getattr(defaults, f.name))]
        if body:  # not nullable (null is refused), but max_total: null is no bound
            spec[f.name] = (typ | None if f.name == "max_total" else typ,
                            Field(None, description=docs[f.name], json_schema_extra=limits[f.name]))
        else:
            spec[f.name] = (typ | None if f.name == "max_total" else typ, Field(description=docs[f.name]))
    if body:
        return create_model("SettingsBody", __config__=STRICT,
                            __doc__="Correction settings; fields left out keep their current values.", **spec)
    return create_model("Settings", __doc__="The correction settings (sim.counterbalance.CorrectionConfig).",
                        **spec)


if TYPE_CHECKING:  # models made at import (create_model): to the checker, pydantic models
    Settings: TypeAlias = BaseModel
    SettingsBody: TypeAlias = BaseModel
else:
    Settings = _settings_model(body=False)
    SettingsBody = _settings_model(body=True)


class PushState(BaseModel):
    """A scheduled push (sim.environment.Push)."""

    start_s: float = Field(description="start, motion time [s]")
    body: str = Field(description="the body pushed")
    force: list[float] = Field(min_length=3, max_length=3, description="world-frame force [N]")
    duration_s: float = Field(description="[s]")


class Environment(BaseModel):
    """The environment (sim.environment.Environment)."""

    wind: list[float] = Field(min_length=3, max_length=3, description="world frame: [N] (force) or [m/s] (aero)")
    wind_mode: Literal["force", "aero"]
    slope: float = Field(description="ground slope [rad], downhill positive along +x")
    pushes: list[PushState] = Field(default_factory=list, description="scheduled pushes")


class SessionState(BaseModel):
    robot: str = Field(description="the robot of the session's motion (see /api/robots)")
    motion: str
    environment: Environment
    settings: Settings


class JointState(BaseModel):
    name: str
    group: str = Field(description="limb group")
    motion: str = Field(description="what the joint does, e.g. 'Left hip pitch'")
    lower: float = Field(description="lower limit [rad]")
    upper: float = Field(description="upper limit [rad]")
    webots_motor: str = Field(description="the joint's motor in Webots' .motion files")


class RobotState(BaseModel):
    name: str
    title: str
    joints: list[JointState] = Field(description="the joint table, in the order of every joint array")
    initial_pose: dict[str, float] = Field(description="joint -> angle [rad] of the pose runs start from")
    presets: list[str] = Field(description="its experiment presets")


class WorkerState(BaseModel):
    alive: bool
    pid: int | None
    restarts: int


class Health(BaseModel):
    status: Literal["ok"]
    workspace: str
    waiting: int
    limit: int
    running: int | None
    worker: WorkerState
    kinds: dict[str, str] = Field(description="job kind -> what it does")


# -- motions -------------------------------------------------------------------------------------


class SequenceData(BaseModel):
    id: str
    comment: str
    time_type: Literal["explicit", "interval"]
    times: list[float] = Field(description="via-point times from the SEQ start [s]")
    intervals: list[float] | None
    values: dict[str, list[float | None]] = Field(description="joint -> one value per via point [rad]; "
                                                  "null: not commanded there (Webots' '*')")


class PlayItemData(BaseModel):
    seq: str
    repeat: int


class SpeedData(BaseModel):
    """The fastest a motion commands a joint, played with ``interp``, against its motor."""

    interp: str
    joint: str
    t_s: float = Field(description="when [s, motion time]")
    speed_rad_s: float = Field(description="the commanded speed [rad/s]")
    limit_rad_s: float = Field(description="that joint's motor's maxVelocity [rad/s]")
    over_joints: int = Field(description="joints commanded faster than their motors turn (0: within)")


class MotionData(BaseModel):
    """A motion as JSON (``app.motion_json``) with where it is stored and its ETag."""

    name: str
    origin: Literal["workspace", "template"]
    template: bool
    edited: bool
    etag: str
    robot: str = Field(description="the robot the motion is for (GLOBAL_DEF's robot attribute)")
    interp: str | None = Field(description="the interpolation the motion records (a Webots .motion's: "
                               "linear); null: the run's choice")
    joints: list[str]
    sequences: list[SequenceData]
    play: list[PlayItemData] | None
    start_pose: dict[str, float | None] | None
    play_order: list[PlayItemData]
    duration_s: float
    speed: SpeedData


class Deleted(BaseModel):
    name: str
    deleted: bool
    template: bool = Field(description="a template of this name remains (it shows again)")


# -- jobs ----------------------------------------------------------------------------------------


class Progress(BaseModel):
    fraction: float
    iteration: int
    fzmp_count: int


_SUMMARY_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "float | None": float | None,
                  "dict": dict[str, str]}
_SUMMARY_FIELDS: dict[str, Any] = {f.name: (f.type if isinstance(f.type, type) else _SUMMARY_TYPES[str(f.type)], ...)
                                   for f in fields(Summary)}
RunSummary = create_model("RunSummary", __doc__="A run's summary (the keys of counterbalance run --json; "
                          "a value that has none is null, with the reason in notes).", **_SUMMARY_FIELDS)


class Job(BaseModel):
    """A job: its run specification as it ran (environment and settings, a preset resolved),
    state, progress, summary and files."""

    model_config = ConfigDict(extra="forbid")
    id: int
    kind: str
    motion: str
    preset: str | None
    robot: str = Field(description="the robot the job ran on")
    state: Literal[ACTIVE_STATES + TERMINAL_STATES]  # type: ignore[valid-type]
    progress: Progress
    summary: RunSummary | None  # type: ignore[valid-type]
    error: str | None
    files: list[str]
    environment: Environment | None
    settings: Settings | None
    created: float
    started: float | None
    finished: float | None
    cancel_requested: bool


class TraceColumns(BaseModel):
    job: int
    steps: int
    stride: int
    columns: dict[str, list[float | None]] = Field(description="column -> values (null: missing)")


class _FrameHead(BaseModel):
    model_config = ConfigDict(extra="allow")
    type: Literal["frame"]
    job: int
    seq: int
    run: int
    iteration: int
    step: int
    t: float | None = Field(description="the step's time [s]")
    q: list[float | None] = Field(description="the joint angles after the step [rad], the robot's joint order")
    base: list[float | None] = Field(description="the waist's position [m] and quaternion (w, x, y, z) after "
                                                 "the step, world frame")


def _column_field(c: Column) -> tuple[Any, Any]:
    """A live column of the record (``sim.record.COLUMNS``) as a frame's field."""
    if c.polygon:
        kind: Any = list[list[float | None]]
    elif c.dtype is bool:
        kind = list[bool] if c.shape else bool
    else:
        kind = list[float | None] if c.shape else float | None
    return kind, Field(description=f"{c.meaning} [{c.unit}]")


_LIVE_FIELDS: dict[str, Any] = {c.name: _column_field(c) for c in LIVE}
Frame = create_model(
    "Frame", __base__=_FrameHead,
    __doc__="The live state of a running job's simulation (``app.jobs.reporting.FrameEmitter``): the step's row "
            "of the record, ground frame, non-finite values null.",
    **_LIVE_FIELDS,
    wind=(list[float | None], Field(description="the environment's wind [N] (aero: [m/s])")),
    slope=(float, Field(description="the ground's slope [rad]")))


def event_stream(events: list[str], *models: type[BaseModel]) -> dict[int | str, dict[str, Any]]:
    """The 200 of a server-sent-events route: each event (``event``, ``data``) names one of
    ``events``, its data is JSON of one of ``models`` (OpenAPI 3.2's event-stream items)."""
    refs = [{"$ref": f"#/components/schemas/{m.__name__}"} for m in models]
    item = {"type": "object", "required": ["data"],
            "properties": {"event": {"type": "string", "enum": events},
                           "data": {"type": "string", "contentMediaType": "application/json",
                                    "contentSchema": refs[0] if len(refs) == 1 else {"anyOf": refs}}}}
    return {200: {"description": "server-sent events (" + ", ".join(events) + "); a comment line keeps "
                  "the connection alive", "content": {"text/event-stream": {"itemSchema": item}}}}
