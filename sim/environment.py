"""Where a run plays: the wind and the ground slope (a frozen value of the run specification)."""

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


@dataclass(frozen=True)
class Environment:
    """Wind and ground of a run.

    Attributes:
        wind: World-frame (3,) vector. With ``wind_mode`` "force": a constant force on the
            trunk's centre of mass [N]. With "aero": the air's velocity [m/s], acting on every
            link through MuJoCo's fluid model (``sim.runner``). A head wind is negative x.
        wind_mode: "force" or "aero" (``WIND_MODES``).
        slope: Ground slope [rad], downhill positive along the walking direction (+x).
    """

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_mode: str = "force"
    slope: float = 0.0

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

    @property
    def wind_unit(self) -> str:
        """"N" in force mode, "m/s" in aero mode."""
        return "N" if self.wind_mode == "force" else "m/s"

    def with_changes(self, changes: Mapping[str, Any]) -> Environment:
        """A new Environment with some fields changed (validated; SpecError names the field)."""
        return with_changes(self, changes)

    def to_dict(self) -> dict[str, Any]:
        return {"wind": list(self.wind), "wind_mode": self.wind_mode, "slope": self.slope}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Environment:
        return cls().with_changes(data)
