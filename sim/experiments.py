"""The four experiments of thesis chapter 5 as presets, each resolving into a run specification.

exp1  torso pitch and roll (back_1, back_2) on walk.xml               thesis: about 15 -> 3-4
exp2  torso pitch with both hip rolls on walk.xml                     thesis: about 10 -> 5
exp3  the 0.063 rad downhill slope, torso joints, walk.xml            thesis: 52 -> 33
exp4  a 0.2 N head wind on the trunk, torso joints, walk_tuned.xml    thesis: 27 -> 4-5
exp4-strong  the same with a head wind strong enough to matter on this model (see PRESETS)
push-recovery  beyond the thesis: walk_tuned.xml with a scheduled push on the trunk that the
             regular run falls to (the weakest push that fells it at that time and duration,
             found by a scan: docs/results.md), torso joints

Each robot has its own presets playing the same roles (``PRESETS_BY_ROBOT``), from its
description's roles and disturbances (``RobotSpec.roles``, ``RobotSpec.presets``): HOAP-2 has one
torso joint (back_1, the waist pitch) and its hip rolls are hip_2; its motions are under
``motions/hoap2/``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from sim.motion import Motion, read_motion
from sim.robots import DEFAULT_ROBOT, ROBOT_NAMES, PresetDisturbances, robot_spec
from sim.spec import RunSpec

if TYPE_CHECKING:
    from sim.correct import CorrectionResult

CHAPTER5 = ("exp1", "exp2", "exp3", "exp4")


@dataclass(frozen=True)
class Preset:
    """An experiment: robot, motion (a file of the robot's ``motions/`` directory), corrected
    joints, environment, and the thesis' counts."""

    name: str
    motion: str
    joints: tuple[str, ...]
    environment: Environment = Environment()
    thesis: str = ""
    robot: str = DEFAULT_ROBOT

    @property
    def motion_path(self) -> Path:
        return robot_spec(self.robot).motions / self.motion

    def spec(self, base: CorrectionConfig | None = None) -> RunSpec:
        """The run specification of this preset: its motion, environment and joints, the
        interpolation its motion records (HOAP-2's walks: linear, as Webots plays them) or else
        ``base``'s, and the rest of the settings from ``base`` (the defaults if None)."""
        base = base or CorrectionConfig()
        recorded = read_motion(self.motion_path).interp
        settings = base.with_changes({"joints": self.joints, "interp": recorded or base.interp})
        return RunSpec(motion=Path(self.motion).stem, environment=self.environment,
                       settings=settings, preset=self.name, robot=self.robot)


def _roles(robot: str, d: PresetDisturbances) -> dict[str, Preset]:
    """The chapter 5 presets on ``robot``, from the joints its description gives each role and
    the disturbances its description gives them (``RobotSpec.presets``, ``d``)."""
    spec = robot_spec(robot)
    torso, hips = spec.role("torso"), spec.role("torso_pitch") + spec.role("hip_rolls")
    return {p.name: p for p in (
        Preset("exp1", "walk.xml", torso, thesis="about 15 -> 3-4", robot=robot),
        Preset("exp2", "walk.xml", hips, thesis="about 10 -> 5", robot=robot),
        Preset("exp3", "walk.xml", torso, Environment(slope=0.063), thesis="52 -> 33", robot=robot),
        Preset("exp4", "walk_tuned.xml", torso, Environment(wind=(-d.wind, 0.0, 0.0)),
               thesis="27 -> 4-5", robot=robot),
        Preset("exp4-strong", "walk_tuned.xml", torso, Environment(wind=(-d.strong_wind, 0.0, 0.0)),
               thesis=d.strong_thesis, robot=robot),
        Preset("push-recovery", "walk_tuned.xml", torso, Environment(pushes=(d.push,)),
               thesis="(beyond the thesis)", robot=robot),
    )}


PRESETS_BY_ROBOT: dict[str, dict[str, Preset]] = {
    r: _roles(r, d) for r in ROBOT_NAMES if (d := robot_spec(r).presets) is not None}
"""Robot -> its presets by name: every robot whose description gives its presets' disturbances."""


PRESETS: dict[str, Preset] = PRESETS_BY_ROBOT[DEFAULT_ROBOT]
"""QRIO's presets (the thesis' robot)."""


def presets(robot: str | None = None) -> dict[str, Preset]:
    """The presets of ``robot`` (QRIO if None), by name (none for a robot whose description
    gives no presets)."""
    robot = robot or DEFAULT_ROBOT
    if robot not in ROBOT_NAMES:
        raise ValueError(f"unknown robot {robot!r}; robots are {', '.join(ROBOT_NAMES)}")
    return PRESETS_BY_ROBOT.get(robot, {})


def preset(name: str, robot: str | None = None) -> Preset:
    """The preset called ``name`` of ``robot`` (QRIO if None); ValueError naming the presets if
    there is none."""
    table = presets(robot)
    if name not in table:
        raise ValueError(f"unknown experiment {name!r}; presets are {', '.join(table)}")
    return table[name]


@dataclass
class ExperimentResult:
    """A finished experiment: the spec that ran, the loop's result, where its files went, and
    its wall time."""

    spec: RunSpec
    result: CorrectionResult  # sim.correct: the thesis loop's or the optimiser's
    out_dir: Path | None
    wall_time_s: float

    @property
    def name(self) -> str:
        return self.spec.preset or self.spec.motion

    @property
    def summary(self):
        return self.result.actual.summary

    @property
    def actual(self):
        return self.result.actual

    @property
    def trace(self):
        return self.result.actual.trace

    def to_dict(self) -> dict:
        d = self.result.to_dict()
        table = presets(self.spec.robot)
        thesis = table[self.spec.preset].thesis if self.spec.preset in table else ""
        out = {
            "name": self.name,
            "robot": self.spec.robot,
            "method": self.spec.settings.method,
            "spec": self.spec.to_dict(),
            "joints": d["joints"],
            "motion": self.spec.motion,
            "wind": list(self.spec.environment.wind),
            "wind_mode": self.spec.environment.wind_mode,
            "slope": self.spec.environment.slope,
            "thesis": thesis,
            "regular": d["regular"],
            "iterations": d["iterations"],
            "actual": d["actual"],
            "held_offset_rad": d["held_offset_rad"],
            "held_clipped": d.get("held_clipped", {}),
            "corrected_motion": str(self.out_dir / "corrected.xml") if self.out_dir else None,
            "wall_time_s": round(self.wall_time_s, 3),
        }
        if "generations" in d:  # the optimiser's own record (sim.correct.result.OptimizeResult)
            out.update({k: v for k, v in d.items() if k not in out})
        return out


def run_experiment(spec: RunSpec | str, motion: Motion | None = None, *, progress=None, monitor=None,
                   runs=None, journal=None) -> ExperimentResult:
    """Run the corrector of ``spec`` (``settings.method``: the thesis loop or the optimiser; the
    preset so named on the default settings, for a name) on ``motion`` (its preset's file if
    None); ``app.experiment_files`` writes the files and figures. ``monitor`` watches every run
    (the optimiser's regular and actual runs); ``runs`` and ``journal`` as ``sim.correct.correct``."""
    if isinstance(spec, str):
        spec = preset(spec).spec()
    if motion is None:
        if spec.preset is None:
            raise ValueError("a spec without a preset needs its motion")
        motion = read_motion(preset(spec.preset, spec.robot).motion_path)
    if motion.robot != spec.robot:
        raise ValueError(f"the motion is for robot {motion.robot}, the spec for {spec.robot}")
    from sim.correct import correct

    start = time.perf_counter()
    result = correct(spec, motion, runs=runs, progress=progress, monitor=monitor, journal=journal)
    return ExperimentResult(spec=spec, result=result, out_dir=None, wall_time_s=time.perf_counter() - start)
