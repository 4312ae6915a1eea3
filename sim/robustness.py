"""The robustness suite: disturbed walks on both robots, each a run specification played as an
experiment (regular run, the counterbalance's iterations, actual run), and how each ends.

The suite is data (``sim/suites/robustness.toml``): groups of cases sharing a robot, a walk (a
shipped motion file or generated gait parameters) and the corrected joints, each group listing
the disturbances it varies -- winds (either mode), slopes, pushes, gaits -- one case per value.
Every case is an ordinary :class:`sim.spec.RunSpec`, so the sweep machinery runs it like a sweep's
cell (``sim.sweep.run_cell``) on any backend; ``counterbalance robustness`` does that and writes
the table of docs/robustness.md.

A case's outcome compares its actual run with its regular run (:func:`outcome`):

- ``met``: the targets of the thesis' experiments as this project states them: no fall, at least
  90% fewer FZMP episodes and 80% less edge time, and no loaded sole tilted more than in the
  regular run (+ ``TILT_SLACK_DEG``; a falling regular run's tilt is the fall's and bounds nothing);
- ``rescued``: the regular run falls and the actual run does not, but a target is missed;
- ``improved``: neither falls and the judge (``sim.counterbalance.better``) ranks the actual run
  above the regular;
- ``clean``: nothing to correct (the regular run has no episode, no edge event and no fall);
- ``unchanged``: no fall and no gain (no iteration was kept);
- ``fell``: the actual run falls (a later fall, even one the judge prefers, is still a fall).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

from sim.checks import SpecError
from sim.counterbalance import CorrectionConfig
from sim.counterbalance.judge import TILT_SLACK_DEG, better
from sim.environment import Environment, Push
from sim.motion import read_motion
from sim.robots import DEFAULT_ROBOT, REPO_MOTIONS, RobotSpec, robot_spec
from sim.runner import Summary
from sim.spec import RunSpec

SUITE = Path(__file__).resolve().parent / "suites" / "robustness.toml"
"""The shipped suite."""
MOTIONS = REPO_MOTIONS

OUTCOMES = ("met", "rescued", "improved", "clean", "unchanged", "fell")
GOOD = ("met", "rescued", "improved", "clean")
"""Outcomes that count as the loop doing its job (a case that had one must keep one)."""

_GROUP_KEYS = {"name", "robot", "motion", "gait", "joints", "wind_mode", "wind", "slope", "pushes",
               "gaits", "winds", "slopes", "settings"}
_VARIED = ("winds", "slopes", "pushes", "gaits")


@dataclass(frozen=True)
class Case:
    """One disturbed walk.

    Attributes:
        name: Unique, e.g. "qrio side wind +1.2 N".
        group: The group it came from.
        spec: What it runs (robot, motion name, environment, settings).
        motion: The shipped motion file it plays, relative to ``motions/`` (absolute for a robot
            shipping its motions elsewhere; None: ``gait``).
        gait: GaitParams fields of a generated walk (None: ``motion``).
        disturbance: One line saying what disturbs it.
    """

    name: str
    group: str
    spec: RunSpec
    motion: str | None
    gait: dict | None
    disturbance: str

    def motion_xml(self) -> str:
        """The Figure 4.1 XML it plays ("" for a generated walk: the cell generates it)."""
        return (MOTIONS / self.motion).read_text(encoding="utf-8") if self.motion else ""

    def key(self) -> str:
        """A digest of what the case's result depends on."""
        doc = json.dumps({"spec": self.spec.to_dict(), "gait": self.gait,
                          "motion": hashlib.sha256(self.motion_xml().encode()).hexdigest()},
                         sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:16]

    def task(self) -> tuple:
        """The arguments of ``sim.sweep.run_cell`` that play it as an experiment."""
        return ("experiment", self.spec.to_dict(), self.gait, self.motion_xml())


def load_suite(path: str | Path = SUITE, settings: Mapping[str, Any] | None = None) -> tuple[Case, ...]:
    """The cases of the suite file at ``path`` (TOML, see ``sim/suites/robustness.toml``).

    Args:
        path: The suite.
        settings: CorrectionConfig fields laid over every case's (e.g. ``{"method": ...}``).

    Raises:
        SpecError: naming the group and the problem (an unknown key, a bad value, a duplicate
            case name).
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"{path}: {exc.strerror}", field="suite") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not TOML: {exc}", field="suite") from None
    unknown = sorted(set(doc) - {"settings", "group"})
    if unknown:
        raise SpecError(f"{path}: unknown key {unknown[0]!r} (a suite has [settings] and [[group]])",
                        field=unknown[0])
    base = dict(doc.get("settings", {}))
    base.update(settings or {})
    cases: list[Case] = []
    for k, group in enumerate(doc.get("group", [])):
        cases.extend(_expand(group, base, f"{path.name} group {k + 1}"))
    names = [c.name for c in cases]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise SpecError(f"{path}: two cases are called {dup!r}", field="name")
    if not cases:
        raise SpecError(f"{path}: no cases", field="group")
    return tuple(cases)


def _expand(group: Mapping[str, Any], base: Mapping[str, Any], where: str) -> list[Case]:
    """The cases of one group: one per value of the one disturbance it varies (or one case)."""
    unknown = sorted(set(group) - _GROUP_KEYS)
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r}", field=unknown[0])
    name = str(group.get("name") or where)
    robot = group.get("robot", DEFAULT_ROBOT)
    desc = robot_spec(robot)
    motion, gait = group.get("motion"), group.get("gait")
    varied = [key for key in _VARIED if key in group]
    if len(varied) > 1:
        raise SpecError(f"{name}: a group varies one thing ({', '.join(varied)} given)", field=varied[1])
    if (motion is None) == (gait is None) and "gaits" not in group:
        raise SpecError(f"{name}: give a motion file or gait parameters", field="motion")
    settings = _settings(group, base, desc, motion, gait)
    fixed = {"wind": tuple(float(v) for v in group.get("wind", (0.0, 0.0, 0.0))),
             "wind_mode": group.get("wind_mode", "force"), "slope": float(group.get("slope", 0.0)),
             "pushes": tuple(_push(p, name) for p in group.get("pushes", ()) if "pushes" not in varied)}
    values = group[varied[0]] if varied else [None]
    if not isinstance(values, list) or not values:
        raise SpecError(f"{name}: {varied[0]} must be a non-empty list", field=varied[0])
    out = []
    for value in values:
        env, g, label = _varied(dict(fixed), gait, varied[0] if varied else None, value, name)
        try:
            environment = Environment(wind=env["wind"], wind_mode=env["wind_mode"], slope=env["slope"],
                                      pushes=env["pushes"])
        except SpecError as exc:
            raise SpecError(f"{name}: {exc}", field=exc.field) from None
        motion_name = Path(motion).stem if motion else "gait"
        spec = RunSpec(motion=motion_name, environment=environment, settings=settings, robot=robot)
        rel = _relative(desc.motions / motion) if motion else None
        if rel is not None and not (MOTIONS / rel).is_file():
            raise SpecError(f"{name}: no motion file {_shown(rel)}", field="motion")
        out.append(Case(name=f"{name} {label}".strip(), group=name, spec=spec, motion=rel, gait=g,
                        disturbance=label or "none"))
    return out


def _settings(group: Mapping[str, Any], base: Mapping[str, Any], desc: RobotSpec, motion: str | None,
              gait: Mapping[str, Any] | None) -> CorrectionConfig:
    """A group's correction settings: ``base``, the walk's recorded interpolation, its own."""
    joints = group.get("joints")
    joints = tuple(j.strip() for j in joints.split(",")) if isinstance(joints, str) else tuple(
        joints or desc.role("torso"))
    # played with the interpolation the walk records (HOAP-2's: linear, as Webots plays them)
    if motion is not None:
        path = desc.motions / motion
        recorded = read_motion(path).interp if path.is_file() else None
    else:
        recorded = {**desc.gait, **dict(gait or {})}.get("interp")
    interp = {"interp": recorded} if recorded and "interp" not in base else {}
    return CorrectionConfig().with_changes({**base, **interp, **dict(group.get("settings", {})),
                                            "joints": joints})


def _varied(env: dict[str, Any], gait: Mapping[str, Any] | None, varied: str | None, value: Any,
            name: str) -> tuple[dict[str, Any], dict[str, Any] | None, str]:
    """One case's environment fields, gait and label: ``value`` of the ``varied`` key set."""
    g, label = (dict(gait) if gait is not None else None), ""
    if varied == "winds":
        env["wind"] = tuple(float(v) for v in value)
        label = _wind_label(env["wind"], env["wind_mode"])
    elif varied == "slopes":
        env["slope"] = float(value)
        label = f"slope {value:+g} rad"
    elif varied == "pushes":
        push = _push(value, name)
        env["pushes"] = (push,)
        label = _push_label(push)
    elif varied == "gaits":
        g = dict(gait or {})
        g.update(value)
        label = (f"gait {g.get('step_length', 0):g} m every {g.get('step_period', 0):g} s"
                 if {"step_length", "step_period"} <= set(g) else
                 "gait " + ", ".join(f"{k} {v:g}" for k, v in value.items()))
    return env, g, label


def _relative(path: Path) -> str:
    """A motion file as a case names it: relative to ``motions/``, or absolute (a robot's own)."""
    return path.relative_to(MOTIONS).as_posix() if path.is_relative_to(MOTIONS) else str(path)


def _shown(rel: str) -> str:
    return rel if Path(rel).is_absolute() else f"motions/{rel}"


def _push(value: Any, where: str) -> Push:
    if not isinstance(value, Mapping):
        raise SpecError(f"{where}: a push is a table of start_s, body, force, duration_s", field="pushes")
    try:
        return Push(start_s=value["start_s"], body=value.get("body", "body"), force=tuple(value["force"]),
                    duration_s=value["duration_s"])
    except KeyError as exc:
        raise SpecError(f"{where}: a push needs {exc.args[0]}", field="pushes") from None


def _wind_label(wind: Sequence[float], mode: str) -> str:
    unit = "m/s" if mode == "aero" else "N"
    x, y, _ = wind
    if y != 0 and x == 0:
        kind = "side"
        v = y
    else:
        kind = "head" if x < 0 else "tail"
        v = x
    return f"{kind} {v:+g} {unit}" + (" (aero)" if mode == "aero" else "")


def _push_label(push: Push) -> str:
    fx, fy, _ = push.force
    axis = "forward" if fx > 0 else "backward" if fx < 0 else "left" if fy > 0 else "right"
    size = max(abs(fx), abs(fy))
    return f"push {axis} {size:g} N at {push.start_s:g} s"


def meets_targets(regular: Summary, actual: Summary) -> bool:
    """The experiments' targets: no fall, >= 90% fewer FZMP episodes, >= 80% less edge time, no
    loaded sole tilted more than in the regular run (+ slack; unbounded if the regular run fell)."""
    if actual.fell:
        return False
    tilt_ok = regular.fell or actual.max_sole_tilt_deg <= regular.max_sole_tilt_deg + TILT_SLACK_DEG
    return (tilt_ok and actual.fzmp_episodes <= 0.1 * regular.fzmp_episodes
            and actual.edge_time_s <= 0.2 * regular.edge_time_s + 1e-12)


def outcome(regular: Summary, actual: Summary) -> str:
    """How a case ended (one of ``OUTCOMES``, module docstring)."""
    if not regular.fell and regular.fzmp_episodes == 0 and regular.edge_events == 0:
        return "clean"
    if meets_targets(regular, actual):
        return "met"
    if regular.fell and not actual.fell:
        return "rescued"
    if actual.fell:
        return "fell"
    tilt = float("inf") if regular.fell else regular.max_sole_tilt_deg + TILT_SLACK_DEG
    if actual != regular and better(actual, regular, tilt_limit=tilt):
        return "improved"
    return "unchanged"


@overload
def summary_of(d: None) -> None: ...
@overload
def summary_of(d: Mapping[str, Any]) -> Summary: ...
def summary_of(d: Mapping[str, Any] | None) -> Summary | None:
    """A Summary from its ``to_dict()`` (None stays None; unknown keys are ignored)."""
    if d is None:
        return None
    known = Summary.__dataclass_fields__
    return Summary(**{k: v for k, v in d.items() if k in known})
