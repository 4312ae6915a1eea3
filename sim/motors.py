"""The robot's motors as Webots drives them: a position target followed at P x error, capped at
maxVelocity, with up to maxTorque; and the speeds a motion commands.

Webots' rule (``cyberbotics/webots`` ``docs/reference/motor.md``, "Position Control"; the
HOAP-2 proto sets no ``controlPID``, so P is the default 10): at every physics step the motor's
velocity is V = clip(P (target - q), +-maxVelocity), which the physics engine's joint motor
reaches within maxTorque. So a free joint follows the target with a first-order lag 1/P, and no
faster than maxVelocity.

In MuJoCo (``Servo``): the rollout engine steps precomputed controls, so the servo is driven
open loop, from the target sequence alone. ``r`` is Webots' ideal position, r' = clip(P
(target - r), +-maxVelocity), integrated at the physics step from the start pose; each joint's
position servo (kp = P kv, damping kv, force limit maxTorque) is commanded

    ref = r + clip(target - r, +-maxVelocity / P),

so its torque kv (P (ref - q) - q') = kv (P (r - q) + r' - q'): with kv large the joint tracks
r, i.e. Webots' response, up to the torque limit (the difference decays at the rate P, as a
disturbed Webots joint's does). Where |target - r| <= maxVelocity / P, ref is the target itself
(bit for bit), so a motor whose targets never outrun it is commanded exactly its targets. The
actuator's ctrlrange is the joint's range widened by maxVelocity / P, which ref never leaves.
It is a pure function of the targets: both engines step the same controls, bit for bit.

What differs from Webots (each measured in docs/webots.md): the servo sags by load / kp where
Webots' velocity constraint holds the target exactly (9 mrad at HOAP-2's 2.8 N m stance hip
roll); a joint held back (a contact, the torque limit) catches up on r faster than maxVelocity
(Webots' catches up at maxVelocity at most); Webots' 25 ms world step integrates the same rule
more coarsely.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Motor:
    """One joint's motor (Webots' RotationalMotor) and its MuJoCo servo.

    Attributes:
        p: Webots' P gain [1/s]: the motor's speed per radian of error (controlPID's first value).
        max_velocity: Webots' maxVelocity [rad/s]: the fastest the motor turns.
        max_torque: Webots' maxTorque [N m]: the actuator's force limit.
        kv: The MuJoCo servo's velocity gain [N m s/rad] (kp = p kv): large, for a stiff loop.
    """

    p: float
    max_velocity: float
    max_torque: float
    kv: float

    def __post_init__(self) -> None:
        for name in ("p", "max_velocity", "max_torque", "kv"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"motor {name} must be a finite number > 0, got {value!r}")

    @property
    def kp(self) -> float:
        """The servo's position gain [N m/rad]: P kv."""
        return self.p * self.kv

    @property
    def band(self) -> float:
        """maxVelocity / P [rad]: the error at which the motor reaches its top speed."""
        return self.max_velocity / self.p


class Servo:
    """The servo references of one run, step by step (``step``) or all at once (``references``).

    Args:
        p: (n,) P gains [1/s].
        max_velocity: (n,) speed limits [rad/s].
        start: (n,) the pose the run starts from (targets and r) [rad].
        dt: The physics step [s].
    """

    def __init__(self, p: np.ndarray, max_velocity: np.ndarray, start: np.ndarray, dt: float) -> None:
        self.p = np.asarray(p, dtype=float)
        self.vmax = np.asarray(max_velocity, dtype=float)
        self.band = self.vmax / self.p
        self.dt = float(dt)
        self.r = np.array(start, dtype=float)

    @classmethod
    def of(cls, robot, start: np.ndarray, dt: float) -> Servo:
        """The servo of ``robot`` (a ``sim.robots.RobotSpec``) from ``start`` (n,) [rad]."""
        return cls(robot.motor_array("p"), robot.motor_array("max_velocity"), start, dt)

    def step(self, target: np.ndarray) -> np.ndarray:
        """(n,) the control [rad] for the step that holds ``target`` (n,) [rad]; r advances."""
        out = np.empty((1, len(self.r)))
        _kernel()(np.ascontiguousarray(target, dtype=float).reshape(1, -1), self.r, self.p, self.vmax,
                     self.band, self.dt, out)
        return out[0]

    def references(self, targets: np.ndarray) -> np.ndarray:
        """(steps, n) the controls of a whole target sequence (steps, n) [rad], as ``step``
        gives them one by one (the same compiled loop: the engines agree bit for bit)."""
        targets = np.ascontiguousarray(targets, dtype=float)
        out = np.empty_like(targets)
        _kernel()(targets, self.r, self.p, self.vmax, self.band, self.dt, out)
        return out


def _servo_steps(targets, r, p, vmax, band, dt, out):
    """For each step i and joint j: out = the reference, then r advances (in place); compiled
    by ``_kernel``."""
    k, n = targets.shape
    for i in range(k):
        for j in range(n):
            e = targets[i, j] - r[j]
            b = band[j]
            if abs(e) <= b:
                out[i, j] = targets[i, j]
            elif e > 0.0:
                out[i, j] = r[j] + b
            else:
                out[i, j] = r[j] - b
            v = p[j] * e
            if v > vmax[j]:
                v = vmax[j]
            elif v < -vmax[j]:
                v = -vmax[j]
            r[j] = r[j] + dt * v


@functools.cache
def _kernel():
    """``_servo_steps`` compiled by numba (imported here: the robot descriptions import this
    module, and the command line's help should not wait for numba)."""
    from numba import njit

    return njit(cache=True, nogil=True)(_servo_steps)


def ideal_response(targets: np.ndarray, p: float, max_velocity: float, start: float, dt: float) -> np.ndarray:
    """(steps,) Webots' rule for one joint [rad]: q after each step of ``targets`` (steps,),
    q' = clip(P (target - q), +-max_velocity), from ``start``, integrated at ``dt`` [s]."""
    q = np.empty(len(targets))
    r = float(start)
    for i, target in enumerate(np.asarray(targets, dtype=float)):
        r = r + dt * min(max(p * (target - r), -max_velocity), max_velocity)
        q[i] = r
    return q


@dataclass(frozen=True)
class SpeedPeak:
    """The fastest a motion commands a joint, against that joint's motor.

    Attributes:
        joint: The joint with the largest speed / maxVelocity.
        t_s: When [s, motion time]: the start of the step whose target change it is.
        speed_rad_s: Its commanded speed |d target / dt| [rad/s].
        limit_rad_s: Its motor's maxVelocity [rad/s].
        over_joints: How many joints are commanded faster than their motor turns somewhere.
        over_steps: How many (joint, step) pairs are.
    """

    joint: str
    t_s: float
    speed_rad_s: float
    limit_rad_s: float
    over_joints: int
    over_steps: int

    @property
    def over(self) -> bool:
        return self.over_joints > 0

    def line(self) -> str:
        """One line for a report."""
        verdict = (f"over its limit {self.limit_rad_s:g} rad/s ({self.over_joints} joints, {self.over_steps} "
                   "joint-steps over theirs)" if self.over else f"within its limit {self.limit_rad_s:g} rad/s")
        return f"peak commanded speed {self.speed_rad_s:.2f} rad/s, {self.joint} at {self.t_s:.3f} s: {verdict}"


def speed_peak(t: np.ndarray, targets: np.ndarray, joints: tuple[str, ...], max_velocity: np.ndarray,
               tolerance: float = 1e-9) -> SpeedPeak:
    """The commanded speeds of ``targets`` (steps, n) [rad] at times ``t`` (steps,) [s]: the
    peak relative to each joint's ``max_velocity`` (n,) [rad/s] and the joints that exceed it
    (by more than ``tolerance`` [rad/s], the float noise of a target exactly at the limit)."""
    targets = np.asarray(targets, dtype=float)
    vmax = np.asarray(max_velocity, dtype=float)
    if len(targets) < 2:
        return SpeedPeak(joints[0], 0.0, 0.0, float(vmax[0]), 0, 0)
    speed = np.abs(np.diff(targets, axis=0)) / np.diff(np.asarray(t, dtype=float))[:, None]
    ratio = speed / vmax
    step, col = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    over = speed > vmax + tolerance
    return SpeedPeak(joint=joints[col], t_s=round(float(t[step]), 6), speed_rad_s=round(float(speed[step, col]), 6),
                     limit_rad_s=float(vmax[col]), over_joints=int(over.any(axis=0).sum()),
                     over_steps=int(over.sum()))
