"""Whole-body inverse kinematics of a gait plan with mink (feet poses, CoM, upright trunk).

Each plan sample is solved by a few warm-started differential IK iterations of mink's QP, with
the robot's joint limits as constraints, until the feet and CoM errors are below ``tolerance``
or an iteration moves no coordinate by ``STALL`` or more. The free base is part of the
configuration, so the solution is the joint angles of the whole robot that put the soles on
their footprints and the CoM on the planned path.

The joints' motors bound how fast they turn (``sim.robots.RobotSpec.motors``), so each sample's
solution stays within ``max_step`` of the previous sample's, joint by joint (``StepLimit``, a
box in the QP): where the plan asks more (a knee near its straight stop, where a foot's small
move is a large knee turn) the tasks lag by a few millimetres instead of the knee jumping. That
was the cause of the old chatter: undamped Newton steps near the knee's singularity flipped it
between the straight stop and 0.7 rad from one 10 ms sample to the next (74 rad/s in the plan,
HOAP-2's walk.xml at 11.12 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from sim.robot import Robot

STALL = 1e-10
"""An IK iteration that moves every coordinate by less than this [rad, m] ends a sample's
solve: the iterations have reached their fixed point, where the regularising tasks keep the
feet and CoM errors above ``tolerance`` and further iterations only move q by rounding noise
(1e-15 to 1e-14, measured). Stopping there took a third of the time and left every shipped walk
byte for byte as it was (their values are rounded to 1e-5 rad)."""

ARM_AND_HEAD_GROUPS = ("left_arm", "right_arm", "head")
"""Limb groups the IK keeps near their rest posture (they do not place the feet)."""


class StepLimit(mink.Limit):
    """The robot's joints within ``max_step`` (n,) [rad] of a centre pose (``center``): the QP
    inequality ``center - max_step <= q + dq <= center + max_step`` on the joints' DoFs."""

    def __init__(self, model, dof_index: np.ndarray, qpos_index: np.ndarray, max_step: np.ndarray) -> None:
        n = len(dof_index)
        select = np.zeros((n, model.nv))
        select[np.arange(n), dof_index] = 1.0
        self.G = np.vstack((select, -select))
        self.qpos_index = np.asarray(qpos_index)
        self.max_step = np.asarray(max_step, dtype=float)
        self.center: np.ndarray | None = None

    def compute_qp_inequalities(self, configuration, dt):
        del dt  # a displacement bound
        if self.center is None:
            return mink.limits.Constraint()
        q = configuration.q[self.qpos_index]
        up = np.maximum(self.center + self.max_step - q, 0.0)
        down = np.maximum(q - (self.center - self.max_step), 0.0)
        return mink.limits.Constraint(G=self.G, h=np.concatenate((up, down)))


@dataclass(frozen=True)
class IkResult:
    """Joint angles (n, joints) [rad] in the robot's joint-table order, and the worst task error [m]."""

    q: np.ndarray
    max_error: float


class WholeBodyIk:
    """Feet + CoM + upright-trunk IK for a robot of ``sim.robots``.

    Args:
        robot: The robot (its model is used on flat ground).
        q_rest: (n,) posture the IK regularises towards [rad].
        torso: Whether the torso joints may move to place the CoM.
        max_step: (n,) the most each joint may turn from one ``solve`` to the next [rad]
            (None: no bound).
    """

    def __init__(self, robot: Robot, q_rest: np.ndarray, *, torso: bool = True,
                 max_step: np.ndarray | None = None) -> None:
        self.robot = robot
        model = robot.model
        self.model = model
        self.config = mink.Configuration(model)
        data = mujoco.MjData(model)
        robot.place(data, q_rest)
        self.config.update(data.qpos.copy())
        self.feet = {
            side: mink.FrameTask(f"{side}_sole_site", "site", position_cost=1.0, orientation_cost=1.0)
            for side in ("left", "right")
        }
        self.com = mink.ComTask(cost=np.array([1.0, 1.0, 1.0]))
        desc = robot.spec
        self.pelvis = mink.FrameTask(desc.base, "body", position_cost=0.0, orientation_cost=0.5)
        self.trunk = mink.FrameTask(desc.trunk, "body", position_cost=0.0,
                                    orientation_cost=0.05 if torso else 2.0)
        cost = np.full(model.nv, 1e-3)
        cost[:6] = 0.0
        dof = robot.dof_index
        for k, joint in enumerate(desc.joints):
            if joint.group in ARM_AND_HEAD_GROUPS:
                cost[dof[k]] = 0.5
        if not torso:
            for name in desc.role("torso"):
                cost[dof[desc.index[name]]] = 10.0
        self.posture = mink.PostureTask(model, cost=cost)
        self.posture.set_target(self.config.q.copy())
        self.pelvis.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.identity(), np.zeros(3)))
        self.trunk.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.identity(), np.zeros(3)))
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(model)]
        self.step_limit = None
        if max_step is not None:
            self.step_limit = StepLimit(model, robot.dof_index, robot.qpos_index, max_step)
            self.limits.append(self.step_limit)
        self.tasks = [self.feet["left"], self.feet["right"], self.com, self.pelvis, self.trunk, self.posture]

    def com_position(self) -> np.ndarray:
        """(3,) CoM of the current IK configuration [m]."""
        return self.config.data.subtree_com[1].copy()

    def sole_position(self, side: str) -> np.ndarray:
        """(3,) sole-centre position of the current IK configuration [m]."""
        return self.config.data.site(f"{side}_sole_site").xpos.copy()

    def solve(self, left: np.ndarray, right: np.ndarray, com: np.ndarray, *, iterations: int = 30,
              tolerance: float = 1e-5) -> float:
        """Move the configuration to the targets; returns the remaining worst error [m]."""
        eye = mink.SO3.identity()
        self.feet["left"].set_target(mink.SE3.from_rotation_and_translation(eye, left))
        self.feet["right"].set_target(mink.SE3.from_rotation_and_translation(eye, right))
        self.com.set_target(com)
        if self.step_limit is not None:  # within max_step of the previous solution
            self.step_limit.center = self.config.q[self.robot.qpos_index].copy()
        err = np.inf
        for _ in range(iterations):
            vel = mink.solve_ik(self.config, self.tasks, 1.0, "daqp", damping=1e-6, limits=self.limits)
            self.config.integrate_inplace(vel, 1.0)
            err = max(
                float(np.linalg.norm(self.sole_position("left") - left)),
                float(np.linalg.norm(self.sole_position("right") - right)),
                float(np.linalg.norm(self.com_position() - com)),
            )
            if err < tolerance or np.max(np.abs(vel)) < STALL:
                break
        return err

    def joints(self) -> np.ndarray:
        """(n,) joint angles of the current configuration, joint-table order [rad]."""
        q = self.config.q[self.robot.qpos_index].copy()
        return np.clip(q, self.robot.spec.lower, self.robot.spec.upper)


def solve_plan(robot: Robot, q_rest: np.ndarray, left: np.ndarray, right: np.ndarray, com: np.ndarray,
               *, torso: bool = True, max_step: np.ndarray | None = None) -> IkResult:
    """Joint angles for every sample of (n, 3) feet and CoM targets [m], each joint within
    ``max_step`` (n,) [rad] of the sample before (None: no bound)."""
    ik = WholeBodyIk(robot, q_rest, torso=torso, max_step=max_step)
    out = np.empty((len(com), len(robot.qpos_index)))
    worst = 0.0
    for k in range(len(com)):
        worst = max(worst, ik.solve(left[k], right[k], com[k]))
        out[k] = ik.joints()
    return IkResult(q=out, max_error=worst)
