"""What one robot is, as data: ``RobotSpec``, and ``PresetDisturbances``, the disturbances of its
experiment presets. The descriptions themselves live in the robots' packages (``sim.robots.qrio``,
``sim.robots.hoap2``) or outside the tree (``sim.robots``' registry finds them)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from sim.environment import Push
from sim.joints import JointSpec
from sim.motors import Motor

REPO_MOTIONS = Path(__file__).resolve().parents[2] / "motions"
"""The repository's shipped motions (a built-in robot's are in its ``walk_files`` folder)."""


@dataclass(frozen=True)
class PresetDisturbances:
    """The disturbances of a robot's chapter 5 presets (``sim.experiments``), which differ by robot.

    Attributes:
        wind: The head wind of ``exp4`` [N] (the thesis' 0.2 N).
        strong_wind: The head wind of ``exp4-strong`` [N]: one that matters on this model.
        strong_thesis: What the thesis reports that ``exp4-strong`` compares with.
        push: The push of ``push-recovery`` (the weakest that fells the tuned walk then).
    """

    wind: float
    strong_wind: float
    strong_thesis: str
    push: Push


@dataclass(frozen=True)
class RobotSpec:
    """One humanoid.

    Attributes:
        name: Short name used in files, specs and the API (``"qrio"``, ``"hoap2"``).
        title: Human-readable name for the view and reports.
        joints: The joint table, in the order of every (n,) joint array of this robot.
        groups: Limb groups in display order (each ``JointSpec.group`` is one of them).
        limits_source: Where the limits come from, for error messages (``"Table 3.3"``).
        model_path: The MJCF file (written by ``build_mjcf``).
        build_mjcf: The generator: returns the MJCF text ``model_path`` must hold.
        initial_pose: Joint -> angle [rad] of the pose every run starts from (others 0).
        timestep: Physics step of the model [s].
        trunk: Body where wind acts (the upper body).
        base: The free-floating base body (the fall test watches it).
        roles: Experiment roles -> joints: ``"torso"`` (exp1), ``"torso_pitch"`` and
            ``"hip_rolls"`` (exp2), ``"head"`` (never suggested for correction).
        gait: Overrides of ``sim.gait.plan.GaitParams`` defaults for this robot.
        webots_motors: Joint -> Webots motor name (the ``.motion`` format's columns).
        walk_files: Directory under ``motions/`` of this robot's shipped motions ("" = top level).
        motions_dir: Where its shipped motions are, an absolute path (a robot outside the tree
            ships its own); None: the repository's ``motions/<walk_files>`` (``motions``).
        presets: The disturbances of its experiment presets (None: it has no presets).
        motors: Joint -> its motor (``sim.motors.Motor``: Webots' P, maxVelocity, maxTorque and
            the MuJoCo servo's kv), every joint; the model's actuators and the runs' servo
            references are made from them.
        motors_source: Where the motor data come from, for reports.
    """

    name: str
    title: str
    joints: tuple[JointSpec, ...]
    groups: tuple[str, ...]
    limits_source: str
    model_path: Path
    build_mjcf: Callable[[], str]
    initial_pose: Mapping[str, float]
    timestep: float = 0.001
    trunk: str = "body"
    base: str = "waist"
    roles: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    gait: Mapping[str, Any] = field(default_factory=dict)
    webots_motors: Mapping[str, str] = field(default_factory=dict)
    walk_files: str = ""
    motions_dir: Path | None = None
    presets: PresetDisturbances | None = None
    motors: Mapping[str, Motor] = field(default_factory=dict)
    motors_source: str = ""

    def __post_init__(self) -> None:
        names = [j.name for j in self.joints]
        if len(set(names)) != len(names):
            raise ValueError(f"robot {self.name}: duplicate joint names")
        if set(self.motors) != set(names):
            missing = sorted(set(names) - set(self.motors))
            raise ValueError(f"robot {self.name}: motors must name every joint (missing {missing[:3]}, "
                             f"unknown {sorted(set(self.motors) - set(names))[:3]})")
        for mapping in ("initial_pose", "webots_motors"):
            unknown = set(getattr(self, mapping)) - set(names)
            if unknown:
                raise ValueError(f"robot {self.name}: {mapping} names unknown joints {sorted(unknown)}")
        if self.motions_dir is not None and not Path(self.motions_dir).is_absolute():
            raise ValueError(f"robot {self.name}: motions_dir must be absolute, not {self.motions_dir}")
        for role, joints in self.roles.items():
            if set(joints) - set(names):
                raise ValueError(f"robot {self.name}: role {role} names unknown joints")
        object.__setattr__(self, "initial_pose", MappingProxyType(dict(self.initial_pose)))
        object.__setattr__(self, "roles", MappingProxyType(dict(self.roles)))
        object.__setattr__(self, "gait", MappingProxyType(dict(self.gait)))
        object.__setattr__(self, "webots_motors", MappingProxyType(dict(self.webots_motors)))
        object.__setattr__(self, "motors", MappingProxyType(dict(self.motors)))

    @property
    def motions(self) -> Path:
        """The directory of this robot's shipped motions (absolute)."""
        return self.motions_dir if self.motions_dir is not None else REPO_MOTIONS / self.walk_files

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def index(self) -> Mapping[str, int]:
        """Joint name -> column in this robot's (n,) joint arrays."""
        return MappingProxyType({n: i for i, n in enumerate(self.joint_names)})

    @cached_property
    def by_name(self) -> Mapping[str, JointSpec]:
        return MappingProxyType({j.name: j for j in self.joints})

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @cached_property
    def lower(self) -> np.ndarray:
        """(n,) lower limits [rad], joint-table order (read-only)."""
        a = np.array([j.lower for j in self.joints])
        a.setflags(write=False)
        return a

    @cached_property
    def upper(self) -> np.ndarray:
        """(n,) upper limits [rad], joint-table order (read-only)."""
        a = np.array([j.upper for j in self.joints])
        a.setflags(write=False)
        return a

    def motor_array(self, attribute: str) -> np.ndarray:
        """(n,) one motor attribute (``p``, ``max_velocity``, ``max_torque``, ``kv``, ``kp``,
        ``band``) of every joint, joint-table order (read-only)."""
        a = np.array([getattr(self.motors[n], attribute) for n in self.joint_names], dtype=float)
        a.setflags(write=False)
        return a

    def pose(self) -> np.ndarray:
        """(n,) the initial pose in joint-table order [rad]."""
        return np.array([self.initial_pose.get(n, 0.0) for n in self.joint_names])

    def role(self, name: str) -> tuple[str, ...]:
        """The joints playing experiment role ``name``."""
        if name not in self.roles:
            raise ValueError(f"robot {self.name} has no joints for the role {name!r}")
        return self.roles[name]
