"""The support schedule from commanded postures."""

import numpy as np

from sim.robot import initial_pose
from sim.robots.qrio.table import JOINT_INDEX
from sim.stance import flat_schedule


def test_lifting_one_leg_schedules_only_the_other_flat(robot):
    q = np.tile(initial_pose(), (30, 1))
    q[10:20, JOINT_INDEX["right_knee"]] += 0.4  # shortens the right leg by about 15 mm
    q[20:, JOINT_INDEX["left_knee"]] += 0.4
    flat = flat_schedule(robot.model, q, robot.qpos_index, robot.sole_sites, stride=1)
    assert flat[:10].all()
    assert flat[10:20, 0].all() and not flat[10:20, 1].any()
    assert flat[20:, 1].all() and not flat[20:, 0].any()


def test_a_small_bend_within_tolerance_keeps_both_feet_flat(robot):
    q = np.tile(initial_pose(), (5, 1))
    q[:, JOINT_INDEX["right_knee"]] += 0.05  # about 2 mm
    flat = flat_schedule(robot.model, q, robot.qpos_index, robot.sole_sites, stride=1)
    assert flat.all()
