"""/api/settings (correction settings), /api/environment and /api/session."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import SessionDep, given_fields, router
from app.session import MAX_ITERATIONS

api = router(prefix="/api", tags=["session"])


class SettingsBody(BaseModel):
    """Correction settings; fields left out keep their current values."""

    model_config = ConfigDict(extra="forbid")
    joints: list[str] | None = Field(None, description="joints used for correction (Table 3.3)")
    alpha: float | None = Field(None, description="fraction of the correction applied, in (0, 1]")
    zeta: float | None = Field(None, description="below this |dp| [m] the full correction applies")
    iterations: int | None = Field(None, description=f"iteration limit, 1..{MAX_ITERATIONS}")
    interp: str | None = Field(None, description="interpolation method (sim.interpolate.METHODS)")
    jacobian: str | None = Field(None, description="Jacobian mode, e.g. 'table-analytic'")


class EnvironmentBody(BaseModel):
    """Environment; fields left out keep their current values."""

    model_config = ConfigDict(extra="forbid")
    wind: list[float] | None = Field(None, description="force on the trunk (fx, fy, fz) [N]")
    mode: str | None = Field(None, description="'force' or 'aero'")
    slope: float | None = Field(None, description="ground slope [rad], downhill positive along +x")


class SessionBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    motion: str = Field(description="the motion the session works on")


@api.get("/settings", summary="Correction settings")
def get_settings(session: SessionDep) -> dict[str, Any]:
    return session.settings.to_dict()


@api.put("/settings", summary="Change correction settings (fields left out are kept)")
def put_settings(body: SettingsBody, session: SessionDep) -> dict[str, Any]:
    return session.set_settings(given_fields(body)).to_dict()


@api.get("/environment", summary="Wind and slope")
def get_environment(session: SessionDep) -> dict[str, Any]:
    return session.environment.to_dict()


@api.put("/environment", summary="Change wind and slope (fields left out are kept)")
def put_environment(body: EnvironmentBody, session: SessionDep) -> dict[str, Any]:
    return session.set_environment(given_fields(body)).to_dict()


@api.get("/session", summary="The loaded motion, environment and settings")
def get_session_state(session: SessionDep) -> dict[str, Any]:
    return session.to_dict()


@api.put("/session", summary="Load a motion into the session")
def put_session_state(body: SessionBody, session: SessionDep) -> dict[str, Any]:
    session.load_motion(body.motion)
    return session.to_dict()
