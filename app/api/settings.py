"""/api/settings (correction settings), /api/environment and /api/session.

The bodies are made from the run specification's own types (``CorrectionConfig``,
``Environment``): every field of theirs, optional, with its meaning; sim validates the values.
"""

from __future__ import annotations

from typing import Any

from fastapi import Request, Response
from pydantic import BaseModel, Field, field_validator

from app.api.deps import ServiceDep, given_fields, router
from app.api.schemas import LEFT_OUT, Environment, RobotState, SessionState, Settings, SettingsBody, errors
from app.api.schemas import STRICT as _STRICT
from app.errors import NotFound
from app.store.names import NAME_REGEX
from sim.environment import MAX_PUSH_N, MAX_PUSH_S, MAX_PUSHES, MAX_SLOPE_RAD, MAX_WIND, WIND_MODES
from sim.robots import ROBOT_NAMES, robot_spec

api = router(prefix="/api", tags=["session"])

class PushBody(BaseModel):
    """A scheduled push: a constant world-frame force on a body's centre of mass for a while."""

    model_config = _STRICT
    start_s: float = Field(description="start, in the motion's time [s]",
                           json_schema_extra={"minimum": 0.0, "maximum": MAX_PUSH_S})
    body: str = Field(description="the body pushed (a body of the robot model, e.g. 'body': the trunk)",
                      json_schema_extra={"pattern": NAME_REGEX})
    force: list[float] = Field(description="world-frame force (x, y, z) [N]",
                               json_schema_extra={"minItems": 3, "maxItems": 3,
                                                  "items": {"type": "number", "minimum": -MAX_PUSH_N,
                                                            "maximum": MAX_PUSH_N}})
    duration_s: float = Field(description="how long it acts [s]",
                              json_schema_extra={"exclusiveMinimum": 0.0, "maximum": MAX_PUSH_S})


class EnvironmentBody(BaseModel):
    """Environment; fields left out keep their current values (null is not a value)."""

    model_config = _STRICT
    wind: list[float] = Field(
        LEFT_OUT, description="wind (x, y, z), world frame: a force on the trunk [N] in 'force' mode, "
        "the air's velocity [m/s] in 'aero' mode",
        json_schema_extra={"minItems": 3, "maxItems": 3,
                           "items": {"type": "number", "minimum": -MAX_WIND, "maximum": MAX_WIND}})
    wind_mode: str = Field(LEFT_OUT, description=f"one of {', '.join(WIND_MODES)}",
                           json_schema_extra={"enum": list(WIND_MODES)})
    slope: float = Field(LEFT_OUT, description="ground slope [rad], downhill positive along +x",
                         json_schema_extra={"minimum": -MAX_SLOPE_RAD, "maximum": MAX_SLOPE_RAD})
    pushes: list[PushBody] = Field(LEFT_OUT, description="scheduled pushes (replaces the list)",
                                   json_schema_extra={"maxItems": MAX_PUSHES})

    @field_validator("pushes", mode="before")
    @classmethod
    def _few_enough(cls, value: Any) -> Any:
        # counted before a push is read: 5,000 of them took half a second to validate and refuse
        if isinstance(value, list) and len(value) > MAX_PUSHES:
            raise ValueError(f"{len(value)} pushes; at most {MAX_PUSHES}")
        return value


class SessionBody(BaseModel):
    """What to load: a motion (the session's robot becomes the motion's), or a robot (its stand
    motion is loaded; the corrected joints become its torso's if they are not its joints)."""

    model_config = _STRICT
    motion: str = Field(LEFT_OUT, description="the motion the session works on",
                        json_schema_extra={"pattern": NAME_REGEX})
    robot: str = Field(LEFT_OUT, description="switch to this robot (see /api/robots)",
                       json_schema_extra={"enum": list(ROBOT_NAMES)})


def robot_state(name: str) -> dict[str, Any]:
    from sim.experiments import presets

    spec = robot_spec(name)
    return {"name": spec.name, "title": spec.title,
            "joints": [{"name": j.name, "group": j.group, "motion": j.motion, "lower": j.lower,
                        "upper": j.upper, "webots_motor": spec.webots_motors.get(j.name, j.name)}
                       for j in spec.joints],
            "initial_pose": dict(spec.initial_pose), "presets": list(presets(name))}


@api.get("/robots", response_model=list[RobotState], summary="The robots and their joint tables")
def get_robots() -> list[dict[str, Any]]:
    return [robot_state(r) for r in ROBOT_NAMES]


@api.get("/robots/{name}", response_model=RobotState, responses=errors(404, 422),
         summary="One robot's joint table")
def get_robot(name: str) -> dict[str, Any]:
    if name not in ROBOT_NAMES:
        raise NotFound(f"robot {name!r} not found; robots are {', '.join(ROBOT_NAMES)}")
    return robot_state(name)


@api.get("/settings", response_model=Settings, summary="Correction settings")
def get_settings(service: ServiceDep) -> dict[str, Any]:
    return service.settings.to_dict()


@api.put("/settings", response_model=Settings, responses=errors(413, 422),
         summary="Change correction settings (fields left out are kept)")
def put_settings(body: SettingsBody, service: ServiceDep) -> dict[str, Any]:
    return service.set_settings(given_fields(body)).to_dict()


@api.get("/environment", response_model=Environment, summary="Wind and slope")
def get_environment(service: ServiceDep) -> dict[str, Any]:
    return service.environment.to_dict()


@api.put("/environment", response_model=Environment, responses=errors(413, 422),
         summary="Change wind and slope (fields left out are kept)")
def put_environment(body: EnvironmentBody, service: ServiceDep) -> dict[str, Any]:
    return service.set_environment(given_fields(body)).to_dict()


@api.get("/session", response_model=SessionState, summary="The loaded motion, environment and settings")
async def get_session_state(service: ServiceDep, request: Request) -> Response:
    # what every open view polls: on the event loop, the state encoded once per change of it
    revision = service.revision
    cached = getattr(request.app.state, "session_answer", None)
    if cached is None or cached[0] is not service or cached[1] != revision:
        body = SessionState.model_validate(service.state()).model_dump_json(by_alias=True).encode()
        request.app.state.session_answer = cached = (service, revision, body)
    return Response(cached[2], media_type="application/json")


@api.put("/session", response_model=SessionState, responses=errors(404, 413, 422),
         summary="Load a motion (or a robot) into the session")
def put_session_state(body: SessionBody, service: ServiceDep) -> dict[str, Any]:
    return service.load(body.motion, body.robot)
