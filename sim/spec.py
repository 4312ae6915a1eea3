"""The run specification: what one job plays, as one frozen value.

The command line and the API build it, the session keeps the user's current one, a preset
resolves into one when a job is submitted, the job record stores ``to_dict()`` and the worker
rebuilds it with ``from_dict``: what ran is what is recorded and shown.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sim.checks import SpecError
from sim.counterbalance.config import CorrectionConfig
from sim.environment import Environment
from sim.runner import RunConfig

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class RunSpec:
    """One run (or one counterbalance loop) of a motion.

    Attributes:
        motion: The motion's name (its XML travels beside the spec, as the job's motion.xml).
        environment: Wind and slope.
        settings: The counterbalance's settings and the interpolation (a regular run uses
            only ``interp``); the API's ``/api/settings``.
        preset: The experiment preset this spec was resolved from, or None.
    """

    motion: str
    environment: Environment = field(default_factory=Environment)
    settings: CorrectionConfig = field(default_factory=CorrectionConfig)
    preset: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.motion, str) or not _NAME.match(self.motion):
            raise SpecError(f"motion: not a motion name: {self.motion!r}", field="motion")
        if not isinstance(self.environment, Environment):
            raise SpecError("environment: must be an Environment", field="environment")
        if not isinstance(self.settings, CorrectionConfig):
            raise SpecError("settings: must be a CorrectionConfig", field="settings")
        if self.preset is not None and not isinstance(self.preset, str):
            raise SpecError(f"preset: must be a name or None, got {self.preset!r}", field="preset")

    def run_config(self) -> RunConfig:
        """The engine's settings for the runs of this spec."""
        return RunConfig(environment=self.environment, interp=self.settings.interp)

    def to_dict(self) -> dict[str, Any]:
        return {"motion": self.motion, "preset": self.preset, "environment": self.environment.to_dict(),
                "settings": self.settings.to_dict()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        unknown = sorted(set(data) - {"motion", "preset", "environment", "settings"})
        if unknown:
            raise SpecError(f"{unknown[0]}: unknown field of a run specification", field=unknown[0])
        return cls(motion=data["motion"], preset=data.get("preset"),
                   environment=Environment.from_dict(data.get("environment", {})),
                   settings=CorrectionConfig.from_dict(data.get("settings", {})))
