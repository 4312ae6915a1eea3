"""The four experiments of thesis chapter 5 as presets, each resolving into a run specification.

exp1  torso pitch and roll (back_1, back_2) on walk.xml               thesis: about 15 -> 3-4
exp2  torso pitch with both hip rolls on walk.xml                     thesis: about 10 -> 5
exp3  the 0.063 rad downhill slope, torso joints, walk.xml            thesis: 52 -> 33
exp4  a 0.2 N head wind on the trunk, torso joints, walk_tuned.xml    thesis: 27 -> 4-5
exp4-strong  the same with a head wind strong enough to matter on this model (see PRESETS)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sim.counterbalance import CorrectionConfig, CounterbalanceResult, counterbalance
from sim.environment import Environment
from sim.motion import Motion, read_motion
from sim.spec import RunSpec

MOTIONS = Path(__file__).resolve().parents[1] / "motions"
CHAPTER5 = ("exp1", "exp2", "exp3", "exp4")


@dataclass(frozen=True)
class Preset:
    """An experiment: motion (a file of ``motions/``), corrected joints, environment, and the
    thesis' counts."""

    name: str
    motion: str
    joints: tuple[str, ...]
    environment: Environment = Environment()
    thesis: str = ""

    @property
    def motion_path(self) -> Path:
        return MOTIONS / self.motion

    def spec(self, base: CorrectionConfig | None = None) -> RunSpec:
        """The run specification of this preset: its motion, environment and joints, and the
        rest of the settings from ``base`` (the defaults if None)."""
        settings = (base or CorrectionConfig()).with_changes({"joints": self.joints})
        return RunSpec(motion=Path(self.motion).stem, environment=self.environment,
                       settings=settings, preset=self.name)


PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("exp1", "walk.xml", ("back_1", "back_2"), thesis="about 15 -> 3-4"),
    Preset("exp2", "walk.xml", ("back_1", "left_hip_3", "right_hip_3"), thesis="about 10 -> 5"),
    Preset("exp3", "walk.xml", ("back_1", "back_2"), Environment(slope=0.063), thesis="52 -> 33"),
    Preset("exp4", "walk_tuned.xml", ("back_1", "back_2"), Environment(wind=(-0.2, 0.0, 0.0)),
           thesis="27 -> 4-5"),
    Preset("exp4-strong", "walk_tuned.xml", ("back_1", "back_2"), Environment(wind=(-2.2, 0.0, 0.0)),
           thesis="27 -> 4-5 (at 0.2 N)"),
)}


def preset(name: str) -> Preset:
    """The preset called ``name``; ValueError naming the presets if there is none."""
    if name not in PRESETS:
        raise ValueError(f"unknown experiment {name!r}; presets are {', '.join(PRESETS)}")
    return PRESETS[name]


@dataclass
class ExperimentResult:
    """A finished experiment: the spec that ran, the loop's result, where its files went, and
    its wall time."""

    spec: RunSpec
    result: CounterbalanceResult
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
        thesis = PRESETS[self.spec.preset].thesis if self.spec.preset in PRESETS else ""
        return {
            "name": self.name,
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
            "corrected_motion": str(self.out_dir / "corrected.xml") if self.out_dir else None,
            "wall_time_s": round(self.wall_time_s, 3),
        }


def run_experiment(spec: RunSpec | str, motion: Motion | None = None, *, progress=None, monitor=None
                   ) -> ExperimentResult:
    """Run the counterbalance of ``spec`` (or of the preset so named, on the default settings)
    on ``motion`` (its preset's file if None); ``app.experiment_files`` writes the files and
    figures. ``monitor`` watches every run."""
    if isinstance(spec, str):
        spec = preset(spec).spec()
    if motion is None:
        if spec.preset is None:
            raise ValueError("a spec without a preset needs its motion")
        motion = read_motion(preset(spec.preset).motion_path)
    start = time.perf_counter()
    result = counterbalance(motion, spec.run_config(), spec.settings, progress=progress, monitor=monitor)
    return ExperimentResult(spec=spec, result=result, out_dir=None, wall_time_s=time.perf_counter() - start)
