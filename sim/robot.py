"""The robot: loading a robot's MJCF, joint indexing, the initial pose and placing it on the ground.

Which robot is a name of ``sim.robots`` (its description); ``None`` is the default, QRIO.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.robots import RobotSpec, robot_spec
from sim.robots.qrio import INITIAL_POSE  # noqa: F401  (QRIO's, kept where code looked for it)
from sim.zmp import GroundFrame


def initial_pose(robot: str | RobotSpec | None = None) -> np.ndarray:
    """(n,) the initial pose of ``robot`` (QRIO if None) in its joint-table order [rad]."""
    return robot_spec(robot).pose()


@dataclass
class Robot:
    """The loaded model with the indices the runner needs.

    Attributes:
        model: The MuJoCo model (its floor tilted to ``frame``).
        frame: The ground plane's frame.
        qpos_index: (n,) qpos address of each joint in the robot's joint-table order.
        dof_index: (n,) qvel address of each joint in the robot's joint-table order.
        trunk: Body id of the trunk ("body" in Table 3.1), where wind acts.
        base: Body id of the waist, the free-floating base.
        sole_sites: Site ids of the left and right sole centres.
    """

    model: mujoco.MjModel
    frame: GroundFrame
    qpos_index: np.ndarray
    dof_index: np.ndarray
    trunk: int
    base: int
    sole_sites: tuple[int, int]
    spec: RobotSpec

    @property
    def name(self) -> str:
        return self.spec.name

    @classmethod
    def load(cls, slope: float = 0.0, robot: str | RobotSpec | None = None) -> Robot:
        """Load ``robot``'s model (QRIO if None) on a plane descending by ``slope`` [rad] along +x."""
        desc = robot_spec(robot)
        frame = GroundFrame.from_slope(slope)
        # Tilt the floor in the spec: a world geom's pose is fixed at compile time, so writing
        # model.geom_quat afterwards would not move it.
        spec = mujoco.MjSpec.from_file(str(desc.model_path))
        spec.geom("floor").quat = frame.quat
        model = spec.compile()
        joints = [model.joint(n).id for n in desc.joint_names]
        for k, name in enumerate(desc.joint_names):
            if model.actuator(k).name != name:
                raise AssertionError(f"actuator {k} is {model.actuator(k).name!r}, expected {name!r}")
        return cls(
            model=model,
            frame=frame,
            qpos_index=np.array([model.jnt_qposadr[j] for j in joints]),
            dof_index=np.array([model.jnt_dofadr[j] for j in joints]),
            trunk=model.body(desc.trunk).id,
            base=model.body(desc.base).id,
            sole_sites=(model.site("left_sole_site").id, model.site("right_sole_site").id),
            spec=desc,
        )

    def place(self, data: mujoco.MjData, q: np.ndarray) -> None:
        """Put the robot in pose ``q`` (n,) [rad], soles on the (possibly tilted) ground, at rest."""
        mujoco.mj_resetData(self.model, data)
        data.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, data)
        lowest = min(data.site_xpos[s][2] for s in self.sole_sites)
        base = np.array((0.0, 0.0, data.qpos[2] - lowest))
        # Rigidly carry the flat-ground placement onto the tilted plane.
        data.qpos[:3] = self.frame.rotation @ base
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, self.frame.quat, np.array((1.0, 0.0, 0.0, 0.0)))
        data.qpos[3:7] = quat
        data.ctrl[:] = q
        mujoco.mj_forward(self.model, data)
