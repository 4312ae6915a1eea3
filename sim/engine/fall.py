"""The fall test of a run, and the settle before its motion (which ends with it).

A fall ends the run: the waist (the free-floating base) below ``fall_height`` of its starting
height above the ground, or tilted more than ``fall_tilt`` from the ground's normal
(``sim.runner.RunConfig``). The waist, not the trunk, because the torso joints may bend the trunk
far on purpose.
"""

from __future__ import annotations

import math

import mujoco

from sim.robot import Robot


class FallCheck:
    """The fall test of the module docstring, on cached views and floats (the numpy version of
    these few dot products cost ~4 us a step)."""

    def __init__(self, data: mujoco.MjData, robot: Robot, config) -> None:
        self._xpos = data.xpos[robot.base]
        self._xmat = data.xmat[robot.base]
        self._normal = robot.frame.rotation[:, 2].tolist()  # the ground's normal, world frame
        self.min_height = config.fall_height * self._height()
        self._max_tilt = config.fall_tilt

    def _height(self) -> float:
        nx, ny, nz = self._normal
        x, y, z = self._xpos.tolist()
        return x * nx + y * ny + z * nz

    def __call__(self) -> bool:
        """Whether the waist is now below its minimum height or tilted too far."""
        if self._height() < self.min_height:
            return True
        nx, ny, nz = self._normal
        m = self._xmat.tolist()  # row-major 3x3: the waist's z axis is column 2
        up = m[2] * nx + m[5] * ny + m[8] * nz
        return math.acos(max(-1.0, min(1.0, up))) > self._max_tilt


def settle(config, robot: Robot, data: mujoco.MjData) -> bool:
    """Hold the start pose for ``settle_s`` (not recorded); whether the robot fell meanwhile
    (the fall test against the placed pose's height)."""
    fallen = FallCheck(data, robot, config)
    for _ in range(int(round(config.settle_s / float(robot.model.opt.timestep)))):
        mujoco.mj_step(robot.model, data)
    return fallen()
