"""The robot: loading the MJCF, joint indexing, the initial pose and placing it on the ground."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.joints import JOINT_NAMES
from sim.models.build_qrio import MODEL_PATH
from sim.zmp import GroundFrame

# The fixed initial pose every run starts from [rad]: a slight crouch (hip_2 = a, knee = 2a,
# ankle_1 = a keeps trunk and soles level) so the knees are not at their straight singularity,
# arms hanging slightly away from the trunk. Joints not listed are 0.
INITIAL_POSE: dict[str, float] = {
    "left_hip_2": 0.25, "right_hip_2": 0.25, "left_knee": 0.5, "right_knee": 0.5,
    "left_ankle_1": 0.25, "right_ankle_1": 0.25, "left_shoulder_2": 0.1, "right_shoulder_2": 0.1,
    "left_elbow": 0.3, "right_elbow": 0.3,
}


def initial_pose() -> np.ndarray:
    """(22,) the initial pose in ``JOINT_NAMES`` order [rad]."""
    return np.array([INITIAL_POSE.get(n, 0.0) for n in JOINT_NAMES])


@dataclass
class Robot:
    """The loaded model with the indices the runner needs.

    Attributes:
        model: The MuJoCo model (its floor tilted to ``frame``).
        frame: The ground plane's frame.
        qpos_index: (22,) qpos address of each joint in ``JOINT_NAMES`` order.
        dof_index: (22,) qvel address of each joint in ``JOINT_NAMES`` order.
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

    @classmethod
    def load(cls, slope: float = 0.0) -> "Robot":
        """Load the QRIO-like model on a plane descending by ``slope`` [rad] along +x."""
        frame = GroundFrame.from_slope(slope)
        # Tilt the floor in the spec: a world geom's pose is fixed at compile time, so writing
        # model.geom_quat afterwards would not move it.
        spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
        spec.geom("floor").quat = frame.quat
        model = spec.compile()
        joints = [model.joint(n).id for n in JOINT_NAMES]
        for k, name in enumerate(JOINT_NAMES):
            if model.actuator(k).name != name:
                raise AssertionError(f"actuator {k} is {model.actuator(k).name!r}, expected {name!r}")
        return cls(
            model=model,
            frame=frame,
            qpos_index=np.array([model.jnt_qposadr[j] for j in joints]),
            dof_index=np.array([model.jnt_dofadr[j] for j in joints]),
            trunk=model.body("body").id,
            base=model.body("waist").id,
            sole_sites=(model.site("left_sole_site").id, model.site("right_sole_site").id),
        )

    def place(self, data: mujoco.MjData, q: np.ndarray) -> None:
        """Put the robot in pose ``q`` (22,) [rad], soles on the (possibly tilted) ground, at rest."""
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
