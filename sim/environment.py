"""Where a run plays: the wind, the ground slope and scheduled pushes (a frozen value of the run
specification)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sim.checks import SpecError, choice, number, with_changes

WIND_MODES: tuple[str, ...] = ("force", "aero")
MAX_WIND = 1000.0
"""Largest wind component accepted [N] or [m/s] (the robot weighs 62.5 N)."""
MAX_SLOPE_RAD = 0.3
"""Largest ground slope accepted [rad]: beyond it the soles slide on this model's friction."""
MAX_PUSH_N = 500.0
"""Largest push force component accepted [N]."""
MAX_PUSHES = 20
MAX_PUSH_S = 120.0
"""Latest start and longest duration of a push [s] (a motion's longest, ``sim.motion``)."""


@dataclass(frozen=True)
class Push:
    """A scheduled push: a constant world-frame force on a body's centre of mass for a while.

    Attributes:
        start_s: When it starts, in the motion's time [s] (t = 0: the motion's start).
        body: The body pushed (a body of the robot model, e.g. "body", the trunk).
        force: World-frame (3,) force [N].
        duration_s: How long it acts [s].
    """

    start_s: float
    body: str
    force: tuple[float, float, float]
    duration_s: float

    def __post_init__(self) -> None:
        start = number(self.start_s, "start_s")
        if not 0.0 <= start <= MAX_PUSH_S:
            raise SpecError(f"start_s: {start!r} s is outside [0, {MAX_PUSH_S}] s", field="start_s")
        duration = number(self.duration_s, "duration_s")
        if not 0.0 < duration <= MAX_PUSH_S:
            raise SpecError(f"duration_s: {duration!r} s is outside (0, {MAX_PUSH_S}] s", field="duration_s")
        if not isinstance(self.body, str) or not self.body or len(self.body) > 64:
            raise SpecError(f"body: a body name, got {self.body!r}", field="body")
        force = self.force
        if isinstance(force, (str, bytes, Mapping)) or not hasattr(force, "__len__") or len(force) != 3:
            raise SpecError(f"force: must be 3 numbers [N] (x, y, z), got {force!r}", field="force")
        values = tuple(number(f, f"force[{i}]") for i, f in enumerate(force))
        if any(abs(f) > MAX_PUSH_N for f in values):
            raise SpecError(f"force: {values} N is beyond +-{MAX_PUSH_N} N", field="force")
        object.__setattr__(self, "start_s", start)
        object.__setattr__(self, "duration_s", duration)
        object.__setattr__(self, "force", values)

    def to_dict(self) -> dict[str, Any]:
        return {"start_s": self.start_s, "body": self.body, "force": list(self.force), "duration_s": self.duration_s}

    @classmethod
    def from_value(cls, value: Any, index: int) -> Push:
        """A Push from itself or a mapping of its fields (SpecError names ``pushes[index].field``)."""
        if isinstance(value, Push):
            return value
        if not isinstance(value, Mapping):
            raise SpecError(f"pushes[{index}]: a push is start_s, body, force, duration_s, got {value!r}",
                            field="pushes")
        unknown = sorted(set(value) - {"start_s", "body", "force", "duration_s"})
        missing = sorted({"start_s", "body", "force", "duration_s"} - set(value))
        if unknown or missing:
            what = f"unknown field {unknown[0]!r}" if unknown else f"missing {missing[0]!r}"
            raise SpecError(f"pushes[{index}]: {what}", field="pushes")
        try:
            return cls(**value)
        except SpecError as exc:
            raise SpecError(f"pushes[{index}].{exc}", field="pushes") from None


@dataclass(frozen=True)
class Environment:
    """Wind and ground of a run.

    Attributes:
        wind: World-frame (3,) vector. With ``wind_mode`` "force": a constant force on the
            trunk's centre of mass [N]. With "aero": the air's velocity [m/s], acting on every
            link through MuJoCo's fluid model (``sim.runner``). A head wind is negative x.
        wind_mode: "force" or "aero" (``WIND_MODES``).
        slope: Ground slope [rad], downhill positive along the walking direction (+x).
        pushes: Scheduled pushes (:class:`Push`), applied in the physics and counted as external
            force in the ZMP.
    """

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_mode: str = "force"
    slope: float = 0.0
    pushes: tuple[Push, ...] = ()

    def __post_init__(self) -> None:
        choice(self.wind_mode, WIND_MODES, "wind_mode")
        unit = "N" if self.wind_mode == "force" else "m/s"
        wind = self.wind
        if isinstance(wind, (str, bytes, Mapping)) or not hasattr(wind, "__len__") or len(wind) != 3:
            raise SpecError(f"wind: must be 3 numbers [{unit}] (x, y, z), got {wind!r}", field="wind")
        values = tuple(number(w, f"wind[{i}]") for i, w in enumerate(wind))
        for i, w in enumerate(values):
            if abs(w) > MAX_WIND:
                raise SpecError(f"wind[{i}]: {w!r} {unit} is beyond +-{MAX_WIND} {unit}", field="wind")
        object.__setattr__(self, "wind", values)
        slope = number(self.slope, "slope")
        if abs(slope) > MAX_SLOPE_RAD:
            raise SpecError(f"slope: {slope!r} rad is beyond +-{MAX_SLOPE_RAD} rad", field="slope")
        object.__setattr__(self, "slope", slope)
        pushes = self.pushes
        if isinstance(pushes, (str, bytes, Mapping)) or not hasattr(pushes, "__iter__"):
            raise SpecError(f"pushes: a list of pushes, got {pushes!r}", field="pushes")
        pushes = tuple(Push.from_value(p, k) for k, p in enumerate(pushes))
        if len(pushes) > MAX_PUSHES:
            raise SpecError(f"pushes: {len(pushes)} pushes; at most {MAX_PUSHES}", field="pushes")
        object.__setattr__(self, "pushes", pushes)

    @property
    def wind_unit(self) -> str:
        """"N" in force mode, "m/s" in aero mode."""
        return "N" if self.wind_mode == "force" else "m/s"

    def with_changes(self, changes: Mapping[str, Any]) -> Environment:
        """A new Environment with some fields changed (validated; SpecError names the field)."""
        return with_changes(self, changes)

    def to_dict(self) -> dict[str, Any]:
        return {"wind": list(self.wind), "wind_mode": self.wind_mode, "slope": self.slope,
                "pushes": [p.to_dict() for p in self.pushes]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Environment:
        return cls().with_changes(data)
