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
from sim.robots import DEFAULT_ROBOT, ROBOT_NAMES, robot_spec

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class RunSpec:
    """One run (or one counterbalance loop) of a motion.

    Attributes:
        motion: The motion's name (its XML travels beside the spec, as the job's motion.xml;
            the motion must be for ``robot``).
        environment: Wind and slope.
        settings: The counterbalance's settings and the interpolation (a regular run uses
            only ``interp``); the API's ``/api/settings``.
        preset: The experiment preset this spec was resolved from, or None.
        robot: The robot (``sim.robots``); the settings' joints must be its joints.
    """

    motion: str
    environment: Environment = field(default_factory=Environment)
    settings: CorrectionConfig = field(default_factory=CorrectionConfig)
    preset: str | None = None
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        if not isinstance(self.motion, str) or not _NAME.match(self.motion):
            raise SpecError(f"motion: not a motion name: {self.motion!r}", field="motion")
        if not isinstance(self.environment, Environment):
            raise SpecError("environment: must be an Environment", field="environment")
        if not isinstance(self.settings, CorrectionConfig):
            raise SpecError("settings: must be a CorrectionConfig", field="settings")
        if self.preset is not None and not isinstance(self.preset, str):
            raise SpecError(f"preset: must be a name or None, got {self.preset!r}", field="preset")
        if not isinstance(self.robot, str) or self.robot not in ROBOT_NAMES:
            raise SpecError(f"robot: unknown robot {self.robot!r}; robots are {', '.join(ROBOT_NAMES)}",
                            field="robot")
        check_joints(self.settings.joints, self.robot)

    def run_config(self):
        """The engine's settings for the runs of this spec (``sim.runner.RunConfig``)."""
        from sim.runner import RunConfig  # here: the runner loads MuJoCo and the engines

        return RunConfig(environment=self.environment, interp=self.settings.interp, robot=self.robot)

    def to_dict(self) -> dict[str, Any]:
        return {"robot": self.robot, "motion": self.motion, "preset": self.preset,
                "environment": self.environment.to_dict(), "settings": self.settings.to_dict()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """The spec of ``to_dict``'s form; a record without ``robot`` (older jobs) is QRIO's."""
        unknown = sorted(set(data) - {"robot", "motion", "preset", "environment", "settings"})
        if unknown:
            raise SpecError(f"{unknown[0]}: unknown field of a run specification", field=unknown[0])
        return cls(motion=data["motion"], preset=data.get("preset"),
                   environment=Environment.from_dict(data.get("environment", {})),
                   settings=CorrectionConfig.from_dict(data.get("settings", {})),
                   robot=data.get("robot", DEFAULT_ROBOT))


def check_joints(joints, robot: str) -> None:
    """SpecError (field ``joints``) unless every one of ``joints`` is a joint of ``robot``."""
    spec = robot_spec(robot)
    for name in joints:
        if name not in spec.by_name:
            raise SpecError(f"joints: {name!r} is not a joint of robot {robot} (its joints: "
                            f"{', '.join(spec.joint_names[:4])}, ...)", field="joints")
