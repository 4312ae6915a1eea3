"""/api/motions: list, read (JSON with an ETag), write whole, edit, add or remove a via point,
copy, XML, Webots .motion."""

from __future__ import annotations

import logging
from typing import Annotated, Any

from fastapi import Header, Path, Query, Request, Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect

from app.api.deps import ServiceDep, router
from app.api.schemas import LEFT_OUT, Deleted, MotionData, errors
from app.errors import InvalidInput
from app.motion_json import motion_from_data, motion_to_data
from app.store.names import NAME_PATTERN, NAME_REGEX, check_name
from app.store.storage import StoredMotion
from sim.interpolate import METHODS
from sim.robots import ROBOT_NAMES

api = router(prefix="/api/motions", tags=["motions"])
LOG = logging.getLogger("counterbalance.api")

# the pattern is documented, and enforced by app.store.storage.check_name with its own message
Name = Annotated[str, Path(description=f"motion name: a file stem matching {NAME_PATTERN}",
                           json_schema_extra={"pattern": NAME_REGEX})]
Index = Annotated[int, Path(description="via point index, from 0", json_schema_extra={"minimum": 0})]
IfMatch = Annotated[str | None, Header(description="ETag the write is based on (412 if stale)")]
IfNoneMatch = Annotated[str | None, Header(description="'*': only create, never overwrite")]


class MotionItem(BaseModel):
    name: str
    origin: str = Field(description="which file is served: 'workspace' (edited) or 'template'")
    template: bool = Field(description="a shipped template of this name exists in motions/")
    edited: bool = Field(description="a workspace file of this name exists (shadowing the template)")


class SequenceBody(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)
    id: str
    comment: str = ""
    time_type: str = "explicit"
    times: list[float] | None = None
    intervals: list[float] | None = None
    values: dict[str, list[float | None]] = Field(description="joint -> one value per via point [rad]; "
                                                  "null: not commanded there (Webots' '*')")


class PlayItemBody(BaseModel):
    model_config = ConfigDict(strict=True)
    seq: str
    repeat: int = 1


class MotionBody(BaseModel):
    """A whole motion, as ``GET /api/motions/{name}`` gives it (extra fields are ignored)."""

    model_config = ConfigDict(extra="ignore", strict=True)
    robot: str | None = Field(None, description="the robot the motion is for (default qrio)",
                              json_schema_extra={"enum": list(ROBOT_NAMES)})
    joints: list[str]
    sequences: list[SequenceBody]
    play: list[PlayItemBody] | None = None
    start_pose: dict[str, float | None] | None = Field(None, description="START_POSE: joint -> value at "
                                                       "t = 0 [rad] (the others keep the initial pose; "
                                                       "null: not commanded)")
    interp: str | None = Field(None, description="the interpolation the motion records (null: none)",
                               json_schema_extra={"enum": list(METHODS)})


class PointBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    value: float = Field(LEFT_OUT, description="new joint value [rad] (left out: kept)")
    time: float = Field(LEFT_OUT, description="new via-point time from the SEQ start [s] (left out: kept)")
    uncommanded: bool = Field(False, description="make the joint's value at this via point a '*' "
                              "(not commanded there, as in Webots; not with value)")


class NewPointBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    time: float = Field(description="time of the new via point from the SEQ start [s]")


class CopyBody(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    to: str = Field(description=f"new motion name ({NAME_PATTERN})", json_schema_extra={"pattern": NAME_REGEX})


def _data(stored: StoredMotion) -> dict[str, Any]:
    return {"name": stored.name, "origin": stored.origin, "template": stored.has_template,
            "edited": stored.origin == "workspace", "etag": stored.etag,
            **motion_to_data(stored.motion)}


def _answer(response: Response, stored: StoredMotion, created: bool = False) -> dict[str, Any]:
    response.headers["ETag"] = stored.etag
    if created:
        response.status_code = 201
        response.headers["Location"] = f"/api/motions/{stored.name}"
    return _data(stored)


@api.get("", response_model=list[MotionItem], summary="List motions (templates and edits)")
def list_motions(service: ServiceDep) -> list[dict[str, Any]]:
    return [{"name": m.name, "origin": m.origin, "template": m.template, "edited": m.edited}
            for m in service.motions()]


@api.get("/{name}", response_model=MotionData, responses=errors(404, 422),
         summary="A motion as JSON, with its ETag")
def get_motion(name: Name, service: ServiceDep, response: Response) -> dict[str, Any]:
    return _answer(response, service.read_motion(name))


@api.put("/{name}", summary="Write a whole motion (JSON); If-Match honoured", response_model=MotionData,
         responses={201: {"model": MotionData, "description": "created"}, **errors(412, 413, 422)})
def put_motion(name: Name, body: MotionBody, service: ServiceDep, response: Response,
               if_match: IfMatch = None, if_none_match: IfNoneMatch = None) -> dict[str, Any]:
    check_name(name)
    motion = motion_from_data(body.model_dump(), source=name)
    stored, created = service.save_motion(name, motion, if_match=if_match,
                                                  if_none_match=if_none_match)
    return _answer(response, stored, created)


@api.patch("/{name}/sequences/{seq}/joints/{joint}/points/{index}", response_model=MotionData,
           responses=errors(404, 412, 413, 422),
           summary="Change one via point's value and/or time; If-Match honoured")
def patch_point(name: Name, seq: str, joint: str, index: Index, body: PointBody,
                service: ServiceDep, response: Response, if_match: IfMatch = None) -> dict[str, Any]:
    value = body.value + 0.0 if body.value is not None else None  # -0.0 is 0.0

    def change(motion: Any) -> Any:
        return motion.with_point(seq, joint, index, value=value, time=body.time,
                                 uncommanded=body.uncommanded)

    return _answer(response, service.update_motion(name, change, if_match=if_match))


@api.post("/{name}/sequences/{seq}/points", response_model=MotionData, responses=errors(404, 412, 413, 422),
          summary="Insert a via point at a time (each joint's value linear between its neighbours); "
          "If-Match honoured")
def add_point(name: Name, seq: str, body: NewPointBody, service: ServiceDep, response: Response,
              if_match: IfMatch = None) -> dict[str, Any]:
    def change(motion: Any) -> Any:
        return motion.with_point_added(seq, body.time)

    return _answer(response, service.update_motion(name, change, if_match=if_match))


@api.delete("/{name}/sequences/{seq}/points/{index}", response_model=MotionData,
            responses=errors(404, 412, 422),
            summary="Remove a via point from every joint of a SEQ; If-Match honoured")
def remove_point(name: Name, seq: str, index: Index, service: ServiceDep, response: Response,
                 if_match: IfMatch = None) -> dict[str, Any]:
    def change(motion: Any) -> Any:
        return motion.without_point(seq, index)

    return _answer(response, service.update_motion(name, change, if_match=if_match))


@api.post("/{name}/copy", status_code=201, response_model=MotionData, responses=errors(404, 409, 413, 422),
          summary="Copy a motion to a new workspace name")
def copy_motion(name: Name, body: CopyBody, service: ServiceDep, response: Response) -> dict[str, Any]:
    stored = service.copy_motion(name, body.to)
    response.headers["Location"] = f"/api/motions/{stored.name}"
    response.headers["ETag"] = stored.etag
    return _data(stored)


@api.delete("/{name}", response_model=Deleted, responses=errors(404, 412, 422),
            summary="Delete a workspace motion (its template, if any, shows again)")
def delete_motion(name: Name, service: ServiceDep, if_match: IfMatch = None) -> dict[str, Any]:
    template_left = service.delete_motion(name, if_match=if_match)
    return {"name": name, "deleted": True, "template": template_left}


async def _body(request: Request, route: str) -> bytes | None:
    """An upload's raw body; None when the client left mid-upload (nothing is written then, and
    there is nobody to answer)."""
    try:
        return await request.body()
    except ClientDisconnect:
        LOG.warning("%s: the client disconnected before the body arrived; nothing written", route)
        return None


@api.get("/{name}/xml", summary="Download the motion file (Figure 4.1 XML)",
         response_class=Response,
         responses={200: {"content": {"application/xml": {"schema": {"type": "string"}}},
                          "description": "the motion file"}, **errors(404, 422)})
def get_xml(name: Name, service: ServiceDep) -> Response:
    stored = service.read_motion(name)
    return Response(stored.raw, media_type="application/xml",
                    headers={"ETag": stored.etag,
                             "Content-Disposition": f'attachment; filename="{stored.name}.xml"'})


@api.put("/{name}/xml", summary="Upload a motion file (raw XML body, validated by the reader)",
         response_model=MotionData,
         responses={201: {"model": MotionData, "description": "created"}, **errors(400, 412, 413, 422)},
         openapi_extra={"requestBody": {"required": True,
                                        "content": {"application/xml": {"schema": {"type": "string"}}}}})
async def put_xml(name: Name, request: Request, service: ServiceDep, response: Response,
                  if_match: IfMatch = None, if_none_match: IfNoneMatch = None) -> dict[str, Any] | Response:
    check_name(name)
    raw = await _body(request, f"PUT /api/motions/{name}/xml")
    if raw is None:
        return Response(status_code=400)
    stored, created = await run_in_threadpool(service.save_motion_xml, name, raw,
                                              if_match=if_match, if_none_match=if_none_match)
    return _answer(response, stored, created)



@api.get("/{name}/webots", summary="Download the motion as a Webots .motion file",
         response_class=Response,
         responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}},
                          "description": "the motion in Webots' format (its robot's motor names)"},
                    **errors(404, 422)})
def get_webots(name: Name, service: ServiceDep,
               interp: Annotated[str | None, Query(description="the interpolation the motion plays with "
                                                   "here (default the one it records, else simple); Webots "
                                                   "plays straight lines, so any other is written as its via "
                                                   "points and samples within 0.5 mrad of it",
                                                   json_schema_extra={"enum": list(METHODS)})] = None
               ) -> Response:
    from sim.motion.webots_export import webots_motion_bytes

    if interp is not None and interp not in METHODS:
        raise InvalidInput(f"interp: unknown interpolation {interp!r}; choose one of {', '.join(METHODS)}",
                           field="interp")
    stored = service.read_motion(name)
    return Response(webots_motion_bytes(stored.motion, interp=interp), media_type="text/plain",
                    headers={"Content-Disposition": f'attachment; filename="{stored.name}.motion"'})


@api.put("/{name}/webots", summary="Upload a Webots .motion file (raw body; stored as Figure 4.1 XML)",
         response_model=MotionData,
         responses={201: {"model": MotionData, "description": "created"}, **errors(400, 412, 413, 422)},
         openapi_extra={"requestBody": {"required": True,
                                        "content": {"text/plain": {"schema": {"type": "string"}}}}})
async def put_webots(name: Name, request: Request, service: ServiceDep, response: Response,
                     robot: Annotated[str | None, Query(description="the robot (default: the one whose "
                                                        "motor names the header uses)",
                                                        json_schema_extra={"enum": list(ROBOT_NAMES)})] = None,
                     if_match: IfMatch = None, if_none_match: IfNoneMatch = None) -> dict[str, Any] | Response:
    from sim.motion.webots import parse_webots_motion

    check_name(name)
    if robot is not None and robot not in ROBOT_NAMES:
        raise InvalidInput(f"robot: unknown robot {robot!r}; robots are {', '.join(ROBOT_NAMES)}",
                           field="robot")
    raw = await _body(request, f"PUT /api/motions/{name}/webots")
    if raw is None:
        return Response(status_code=400)
    motion = await run_in_threadpool(parse_webots_motion, raw, robot=robot, source=f"{name}.motion")
    stored, created = await run_in_threadpool(service.save_motion, name, motion,
                                              if_match=if_match, if_none_match=if_none_match)
    return _answer(response, stored, created)
