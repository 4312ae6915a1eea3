"""Gait parameters, footsteps, swing-foot paths and the ZMP reference of a straight walk.

Footprints: both feet start side by side at x = 0. Step k (k = 1..n) puts the swing foot at
x = k * step_length (the first swing foot is the right one, as in the thesis' FIRST_STEP), so a
foot travels 2 * step_length per swing except the first step; a closing step brings the trailing
foot beside the leading one. Each step is a single-support phase ((1 - double_support) *
step_period) followed by a double-support phase in which the ZMP reference moves from the old
stance foot to the new one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

GAIT_INTERPS = ("simple", "linear")
"""The interpolations a generated walk may be written for."""


@dataclass(frozen=True)
class GaitParams:
    """Walk parameters (SI units).

    Attributes:
        step_length: Distance between successive footprints along x [m].
        step_period: Duration of one step, single plus double support [s].
        double_support: Fraction of the step spent on both feet.
        step_height: Swing-foot clearance [m].
        sway: Fraction of the way from the midline to the stance foot's centre that the lateral
            ZMP reference goes (1 = over the sole's centre; less makes the planned ZMP fall
            inside the soles' inner edges, a controlled balance fault).
        steps: Number of steps (footprints after the first stance), closing step not counted.
        zmp_offset: Forward offset of the ZMP reference from the sole centre [m] (a sagittal fault
            when large).
        preview: Plan the CoM with ZMP preview control; False makes the CoM follow the ZMP
            reference as if the walk were static (a controlled dynamic fault).
        torso: Let the IK use the torso joints to place the CoM; False locks them at zero.
        com_height: CoM height [m]; None takes the initial pose's.
        via_dt: Spacing of the written via points [s].
        foot_y: Lateral offset of each foot from the midline [m].
        prep_s: Standing time before the first step, while the CoM shifts [s].
        end_s: Standing time after the closing step [s].
        dt: Planning and IK sample time [s].
        interp: How the written walk plays (``simple``, Appendix B's cubic, or ``linear``,
            Webots' playback); the walk records it when it is not ``simple``, and the IK bounds
            each joint's speed so that, played so, no joint is commanded faster than its motor
            turns (``sim.gait.generator.max_step``).
    """

    step_length: float = 0.05
    step_period: float = 1.0
    double_support: float = 0.4
    step_height: float = 0.02
    sway: float = 0.9
    steps: int = 10
    zmp_offset: float = 0.0
    preview: bool = True
    torso: bool = True
    com_height: float | None = None
    via_dt: float = 0.04
    foot_y: float = 0.048
    prep_s: float = 1.0
    end_s: float = 1.0
    dt: float = 0.01
    interp: str = "simple"

    def __post_init__(self) -> None:
        checks = [
            ("step_length", -0.02 <= self.step_length <= 0.12),
            ("step_period", 0.3 <= self.step_period <= 3.0),
            ("double_support", 0.05 <= self.double_support <= 0.8),
            ("step_height", 0.0 <= self.step_height <= 0.06),
            ("sway", 0.0 <= self.sway <= 1.5),
            ("steps", isinstance(self.steps, int) and 2 <= self.steps <= 40),
            ("zmp_offset", abs(self.zmp_offset) <= 0.05),
            ("via_dt", 0.005 <= self.via_dt <= 0.5),
            ("dt", 0.001 <= self.dt <= 0.05),
            ("prep_s", 0.2 <= self.prep_s <= 5.0),
            ("end_s", 0.2 <= self.end_s <= 5.0),
        ]
        for name, ok in checks:
            if not ok:
                raise ValueError(f"gait parameter {name} = {getattr(self, name)!r} is out of range")
        if self.interp not in GAIT_INTERPS:
            raise ValueError(f"gait parameter interp = {self.interp!r} is not one of {', '.join(GAIT_INTERPS)}")
        if self.com_height is not None and not 0.15 <= self.com_height <= 0.35:
            raise ValueError(f"gait parameter com_height = {self.com_height!r} is out of range [0.15, 0.35] m")
        ratio = self.via_dt / self.dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"via_dt ({self.via_dt}) must be a multiple of dt ({self.dt})")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class StepSpan:
    """One step in time: swing side ("left"/"right"), start and end [s]."""

    swing: str
    t_start: float
    t_end: float


@dataclass(frozen=True)
class GaitPlan:
    """Everything sampled at ``params.dt``.

    Attributes:
        t: (n,) sample times [s].
        left, right: (n, 3) sole-centre positions [m].
        zmp_ref: (n, 2) ZMP reference [m].
        steps: The steps in time order, the closing step last.
        params: The parameters used.
    """

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    zmp_ref: np.ndarray
    steps: tuple[StepSpan, ...]
    params: GaitParams = field(repr=False)


def _smooth(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile from 0 to 1 over s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def plan_walk(params: GaitParams) -> GaitPlan:
    """Footprints, swing paths and ZMP reference of a straight walk along +x."""
    p = params
    dt = p.dt
    t_ss = (1.0 - p.double_support) * p.step_period
    t_ds = p.double_support * p.step_period
    n_total = p.steps + 1  # with the closing step
    duration = p.prep_s + n_total * p.step_period + p.end_s
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    y = {"left": p.foot_y, "right": -p.foot_y}
    left = np.zeros((n, 3))
    right = np.zeros((n, 3))
    left[:, 1], right[:, 1] = p.foot_y, -p.foot_y
    pos = {"left": left, "right": right}
    zref = np.zeros((n, 2))
    spans = []
    sway_y = {k: v * p.sway for k, v in y.items()}
    # Before the first step: the ZMP moves from the midline to the first stance (left) foot.
    first_stance = "left"
    k_prep = int(round(p.prep_s / dt))
    s = _smooth(t[: k_prep + 1] / p.prep_s)
    zref[: k_prep + 1, 0] = p.zmp_offset * s
    zref[: k_prep + 1, 1] = sway_y[first_stance] * s
    stance, swing = first_stance, "right"
    x_foot = {"left": 0.0, "right": 0.0}
    t0 = p.prep_s
    for k in range(1, n_total + 1):
        closing = k == n_total
        target = x_foot[stance] if closing else k * p.step_length
        i0, i1, i2 = (int(round(v / dt)) for v in (t0, t0 + t_ss, t0 + p.step_period))
        # Single support on `stance`: ZMP over the stance sole; the swing foot travels.
        zref[i0:i1 + 1, 0] = x_foot[stance] + p.zmp_offset
        zref[i0:i1 + 1, 1] = sway_y[stance]
        s = _smooth((t[i0:i1 + 1] - t0) / t_ss)
        sw = pos[swing]
        sw[i0:i1 + 1, 0] = x_foot[swing] + (target - x_foot[swing]) * s
        lift = np.sin(np.pi * np.clip((t[i0:i1 + 1] - t0) / t_ss, 0.0, 1.0)) ** 2
        sw[i0:i1 + 1, 2] = p.step_height * lift
        x_foot[swing] = target
        sw[i1:, 0] = target
        sw[i1:, 2] = 0.0
        # Double support: the ZMP reference moves to the new stance foot (or the midline at the end).
        s = _smooth((t[i1:i2 + 1] - t[i1]) / t_ds)
        if closing:
            end_x = x_foot[stance] + p.zmp_offset
            zref[i1:i2 + 1, 0] = end_x
            zref[i1:i2 + 1, 1] = sway_y[stance] * (1 - s)
        else:
            zref[i1:i2 + 1, 0] = x_foot[stance] + p.zmp_offset + (target - x_foot[stance]) * s
            zref[i1:i2 + 1, 1] = sway_y[stance] + (sway_y[swing] - sway_y[stance]) * s
        spans.append(StepSpan(swing=swing, t_start=t0, t_end=t0 + p.step_period))
        stance, swing = swing, stance
        t0 += p.step_period
    i_end = int(round(t0 / dt))
    zref[i_end:, 0] = x_foot["left"] + p.zmp_offset
    zref[i_end:, 1] = 0.0
    return GaitPlan(t=t, left=left, right=right, zmp_ref=zref, steps=tuple(spans), params=p)


def static_com(zmp_ref: np.ndarray, dt: float, tau: float = 0.1) -> np.ndarray:
    """CoM that follows the ZMP reference as if balance were static (first-order lag ``tau`` [s]).

    The degraded alternative to preview control: it ignores the pendulum dynamics, so the real
    ZMP overshoots the reference at every weight shift.
    """
    out = np.empty_like(zmp_ref)
    a = dt / (tau + dt)
    acc = zmp_ref[0].copy()
    for k in range(len(zmp_ref)):
        acc = acc + a * (zmp_ref[k] - acc)
        out[k] = acc
    return out

