"""The robots as data: one description per robot, looked up by name.

A :class:`RobotSpec` holds everything that differs from one humanoid to another: its joint table
(names, limb groups, limits, order), its model file and the generator that writes it, the initial
pose, the bodies the runner needs by name, the joints that play the experiments' roles, gait
defaults, its presets' disturbances, where its motions are and the map to Webots' motor names.
Code in ``sim/`` takes a robot's name (a motion carries it, ``Motion.robot``) and reads the rest
from here; ``"qrio"`` is the default.

The built-in robots are packages of this one (``sim.robots.qrio``, ``sim.robots.hoap2``), imported
on first use. Others are registered from outside the tree, read once when this module is
imported (so ``ROBOT_NAMES`` is fixed, and worker processes, which inherit the environment, see
the same robots): every module named by the entry-point group ``counterbalance.robots`` and by
the environment variable ``COUNTERBALANCE_ROBOTS`` (comma-separated module names), each defining
``ROBOT: RobotSpec`` (docs/how-to/add-a-robot.md).
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import os

from sim.errors import RobotRegistrationError
from sim.robots.description import REPO_MOTIONS, PresetDisturbances, RobotSpec

__all__ = ["DEFAULT_ROBOT", "ENTRY_POINT_GROUP", "ENV_VAR", "REPO_MOTIONS", "ROBOT_NAMES",
           "PresetDisturbances", "RobotRegistrationError", "RobotSpec", "all_joint_names", "robot_spec"]

DEFAULT_ROBOT = "qrio"
ENV_VAR = "COUNTERBALANCE_ROBOTS"
"""Comma-separated importable modules, each defining ``ROBOT: RobotSpec``."""
ENTRY_POINT_GROUP = "counterbalance.robots"
"""Entry points naming such modules (an installed package's robots)."""

_BUILT_IN = {"qrio": "sim.robots.qrio", "hoap2": "sim.robots.hoap2"}


def _registered_modules() -> list[tuple[str, str]]:
    """(module, where it was named) of every external robot: entry points, then the variable."""
    found = [(ep.value, f"entry point {ep.name!r}")
             for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)]
    found += [(m.strip(), ENV_VAR) for m in os.environ.get(ENV_VAR, "").split(",") if m.strip()]
    return found


def _load_external(module: str, where: str) -> RobotSpec:
    """The ``ROBOT`` of ``module`` (an entry point's ``module:attribute`` names it instead)."""
    name, _, attribute = module.partition(":")
    try:
        loaded = importlib.import_module(name)
    except Exception as exc:  # any failure of the robot's own code: one line naming it
        raise RobotRegistrationError(f"robot module {name!r} (from {where}) failed to import: "
                                     f"{type(exc).__name__}: {exc}") from exc
    robot = getattr(loaded, attribute or "ROBOT", None)
    if not isinstance(robot, RobotSpec):
        raise RobotRegistrationError(f"robot module {name!r} (from {where}) defines no "
                                     f"{attribute or 'ROBOT'}: RobotSpec")
    return robot


def _discover() -> dict[str, RobotSpec]:
    """The external robots by name; RobotRegistrationError for a clash with another robot."""
    external: dict[str, RobotSpec] = {}
    for module, where in _registered_modules():
        robot = _load_external(module, where)
        if robot.name in _BUILT_IN or robot.name in external:
            if external.get(robot.name) is robot:  # named twice (entry point and variable)
                continue
            raise RobotRegistrationError(f"robot module {module!r} (from {where}) defines robot "
                                         f"{robot.name!r}, a name another robot has")
        external[robot.name] = robot
    return external


_EXTERNAL: dict[str, RobotSpec] = _discover()
ROBOT_NAMES: tuple[str, ...] = tuple(_BUILT_IN) + tuple(_EXTERNAL)


def robot_spec(name: str | RobotSpec | None = None) -> RobotSpec:
    """The description of robot ``name`` (the default robot if None).

    Raises:
        ValueError: naming the known robots, for an unknown name.
    """
    if isinstance(name, RobotSpec):
        return name
    name = DEFAULT_ROBOT if name is None else name
    if not isinstance(name, str) or name not in ROBOT_NAMES:
        raise ValueError(f"unknown robot {name!r}; robots are {', '.join(ROBOT_NAMES)}")
    if name in _EXTERNAL:
        return _EXTERNAL[name]
    return importlib.import_module(_BUILT_IN[name]).ROBOT


@functools.cache
def all_joint_names() -> frozenset[str]:
    """Every joint name of every robot (what a robot-independent check may accept)."""
    return frozenset(n for r in ROBOT_NAMES for n in robot_spec(r).joint_names)
