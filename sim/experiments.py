"""The four experiments of thesis chapter 5 as presets, run end to end with their output files.

exp1  torso pitch and roll (back_1, back_2) on walk.xml               thesis: about 15 -> 3-4
exp2  torso pitch with both hip rolls on walk.xml                     thesis: about 10 -> 5
exp3  the 0.063 rad downhill slope, torso joints, walk.xml            thesis: 52 -> 33
exp4  a 0.2 N head wind on the trunk, torso joints, walk_tuned.xml    thesis: 27 -> 4-5
exp4-strong  the same with a head wind strong enough to matter on this model (see PRESETS)
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

from sim.counterbalance import CorrectionConfig, CounterbalanceResult, counterbalance
from sim.motion import read_motion
from sim.runner import RunConfig

MOTIONS = Path(__file__).resolve().parents[1] / "motions"


@dataclass(frozen=True)
class Preset:
    """An experiment: motion, corrected joints, environment, and the thesis' counts."""

    name: str
    motion: str
    joints: tuple[str, ...]
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    slope: float = 0.0
    thesis: str = ""


PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("exp1", "walk.xml", ("back_1", "back_2"), thesis="about 15 -> 3-4"),
    Preset("exp2", "walk.xml", ("back_1", "left_hip_3", "right_hip_3"), thesis="about 10 -> 5"),
    Preset("exp3", "walk.xml", ("back_1", "back_2"), slope=0.063, thesis="52 -> 33"),
    Preset("exp4", "walk_tuned.xml", ("back_1", "back_2"), wind=(-0.2, 0.0, 0.0), thesis="27 -> 4-5"),
    Preset("exp4-strong", "walk_tuned.xml", ("back_1", "back_2"), wind=(-2.2, 0.0, 0.0),
           thesis="27 -> 4-5 (at 0.2 N)"),
)}


@dataclass
class ExperimentResult:
    """A finished experiment: the loop's result, where its files went, and its wall time."""

    name: str
    preset: Preset
    result: CounterbalanceResult
    out_dir: Path | None
    wall_time_s: float

    @property
    def summary(self):
        return self.result.actual.summary

    @property
    def actual(self):
        return self.result.actual

    def to_dict(self) -> dict:
        d = self.result.to_dict()
        return {
            "name": self.name,
            "joints": d["joints"],
            "motion": self.preset.motion,
            "wind": list(self.preset.wind),
            "slope": self.preset.slope,
            "thesis": self.preset.thesis,
            "regular": d["regular"],
            "iterations": d["iterations"],
            "actual": d["actual"],
            "held_offset_rad": d["held_offset_rad"],
            "corrected_motion": str(self.out_dir / "corrected.xml") if self.out_dir else None,
            "wall_time_s": round(self.wall_time_s, 3),
        }


def custom_preset(motion: str | os.PathLike, joints, *, wind=(0.0, 0.0, 0.0), slope: float = 0.0) -> Preset:
    """A preset for ``--motion FILE --joints a,b`` runs."""
    return Preset(name=Path(motion).stem, motion=str(motion), joints=tuple(joints), wind=tuple(wind),
                  slope=float(slope))


def run_experiment(preset: str | Preset, *, iterations: int = 5, alpha: float = 0.5,
                   jacobian: str = "table-analytic", settings: CorrectionConfig | None = None,
                   progress=None, monitor=None) -> ExperimentResult:
    """Run one experiment (``app.experiment_files`` writes its files and figures).

    ``monitor`` (``sim.runner.Monitor``) watches every run of the loop."""
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"unknown experiment {preset!r}; presets are {', '.join(PRESETS)}")
        preset = PRESETS[preset]
    path = Path(preset.motion)
    motion = read_motion(path if path.is_absolute() or path.exists() else MOTIONS / path)
    config = RunConfig(wind=preset.wind, slope=preset.slope)
    base = settings or CorrectionConfig()
    settings = replace(base, joints=preset.joints, iterations=iterations, alpha=alpha, jacobian=jacobian)
    start = time.perf_counter()
    result = counterbalance(motion, config, settings, progress=progress, monitor=monitor)
    wall = time.perf_counter() - start
    return ExperimentResult(name=preset.name, preset=preset, result=result, out_dir=None, wall_time_s=wall)
