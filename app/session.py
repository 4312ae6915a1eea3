"""The session: the loaded motion, the environment, the correction settings, and the jobs it runs.

Plain Python, no web: the API routers and the browser view both drive one ``Session``.

The environment and the settings are the run specification's own frozen values
(``sim.environment.Environment``, ``sim.counterbalance.CorrectionConfig``): one set of
defaults and one validation. A partial update (a mapping of field -> value) goes through
:func:`updated`, which turns sim's ``SpecError`` into ``InvalidInput`` naming the section and the
field (``settings.alpha: must be in (0, 1], got 0.0``). The session saves its state to the
workspace (``session.json``) after every change, so it survives a restart.

A job's run specification (``sim.spec.RunSpec``) is made by :meth:`Session.submit` from the
session's values and the request's overrides; an experiment preset resolves into it there, so the
job's record is what the worker runs.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Mapping
from typing import Any, TypeVar

from app.errors import InvalidInput, NotFound
from app.jobs import kinds
from app.jobs.manager import JobManager, JobRequest
from app.store.names import check_name
from app.store.storage import Storage
from sim.checks import SpecError
from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from sim.robots import DEFAULT_ROBOT, ROBOT_NAMES, robot_spec
from sim.spec import RunSpec, check_joints

DEFAULT_MOTION = "stand"

T = TypeVar("T", Environment, CorrectionConfig)


@functools.cache
def body_names(robot: str = DEFAULT_ROBOT) -> tuple[str, ...]:
    """The robot model's bodies (what a push may name), read once per robot."""
    from sim.robot import Robot

    model = Robot.load(0.0, robot).model
    return tuple(model.body(b).name for b in range(1, model.nbody))


def default_motion_of(robot: str) -> str:
    """The motion the session loads when the user picks ``robot``: its stand."""
    return DEFAULT_MOTION if robot == DEFAULT_ROBOT else f"{robot}_{DEFAULT_MOTION}"


def check_pushes(environment: Environment, robot: str = DEFAULT_ROBOT) -> Environment:
    """InvalidInput (422) naming a push whose body the robot lacks."""
    names = body_names(robot)
    for k, push in enumerate(environment.pushes):
        if push.body not in names:
            raise InvalidInput(f"environment.pushes[{k}].body: no body {push.body!r}; the bodies are "
                               f"{', '.join(names)}", field="environment")
    return environment


def updated(value: T, changes: Mapping[str, Any] | None, section: str) -> T:
    """``value`` with ``changes`` applied; InvalidInput ``"{section}.{field}: ..."`` if refused."""
    if not changes:
        return value
    try:
        return value.with_changes(changes)
    except SpecError as exc:
        raise InvalidInput(f"{section}.{exc}", field=exc.field) from None


class Session:
    """One user's working state and the jobs it runs.

    Args:
        storage: The workspace (motions, history, session state).
        jobs: The job manager; one is made on ``storage`` if not given.
    """

    def __init__(self, storage: Storage, jobs: JobManager | None = None) -> None:
        self.storage = storage
        self.jobs = jobs if jobs is not None else JobManager(storage)
        self._lock = threading.RLock()
        self._revision = 0
        state = storage.load_session_state()
        self._motion = DEFAULT_MOTION
        self._robot = DEFAULT_ROBOT
        self._environment = Environment()
        self._settings = CorrectionConfig()
        try:  # a state file from an older version or edited by hand falls back to the defaults
            self._environment = updated(Environment(), state.get("environment", {}), "environment")
        except (InvalidInput, TypeError):
            pass
        try:
            self._settings = updated(CorrectionConfig(), state.get("settings", {}), "settings")
        except (InvalidInput, TypeError):
            pass
        motion = state.get("motion")
        if isinstance(motion, str):
            try:
                if storage.exists(motion):
                    self._robot = storage.read_motion(motion).motion.robot
                    self._motion = motion
            except Exception:  # noqa: BLE001 - an unreadable saved motion: keep the defaults
                self._robot = DEFAULT_ROBOT
        self._settings = _fit_joints(self._settings, self._robot)

    # -- lifecycle ------------------------------------------------------------------------------

    def start(self, *, warm: bool = False) -> None:
        """Claim the workspace and start the job manager (``warm``: start the worker now)."""
        self.storage.acquire()
        self.jobs.start(warm=warm)

    def close(self) -> None:
        self.jobs.close()
        self.storage.release()

    # -- state ----------------------------------------------------------------------------------

    @property
    def motion(self) -> str:
        return self._motion

    @property
    def robot(self) -> str:
        """The robot of the session's motion (``sim.robots``)."""
        return self._robot

    @property
    def environment(self) -> Environment:
        return self._environment

    @property
    def settings(self) -> CorrectionConfig:
        return self._settings

    def load_motion(self, name: str) -> str:
        """Make ``name`` the session's motion. Raises InvalidInput / NotFound."""
        check_name(name, field="motion")
        if not self.storage.exists(name):
            raise NotFound(f"motion {name!r} not found")
        motion = self.storage.read_motion(name).motion
        robot = motion.robot
        with self._lock:
            self._motion, self._robot = name, robot
            self._settings = _fit_interp(_fit_joints(self._settings, robot), motion)
            self._environment = _fit_pushes(self._environment, robot)
            self._save()
        return name

    def set_robot(self, robot: str) -> str:
        """Switch to ``robot``: load its stand (``default_motion_of``); the corrected joints
        become its torso's if the current ones are not all its joints, and pushes on bodies it
        lacks are dropped. Raises InvalidInput naming the robots."""
        if not isinstance(robot, str) or robot not in ROBOT_NAMES:
            raise InvalidInput(f"robot: unknown robot {robot!r}; robots are {', '.join(ROBOT_NAMES)}",
                               field="robot")
        if robot == self._robot:
            return self._motion
        return self.load_motion(default_motion_of(robot))

    def set_environment(self, changes: Mapping[str, Any]) -> Environment:
        """Apply a partial update (fields not given keep their values)."""
        with self._lock:
            self._environment = check_pushes(updated(self._environment, changes, "environment"), self._robot)
            self._save()
            return self._environment

    def set_settings(self, changes: Mapping[str, Any]) -> CorrectionConfig:
        """Apply a partial update (fields not given keep their values)."""
        with self._lock:
            new = updated(self._settings, changes, "settings")
            _check_robot_joints(new, self._robot)
            self._settings = new
            self._save()
            return self._settings

    def to_dict(self) -> dict[str, Any]:
        return {"robot": self._robot, "motion": self._motion, "environment": self._environment.to_dict(),
                "settings": self._settings.to_dict()}

    @property
    def revision(self) -> int:
        """Bumped by every change of :meth:`to_dict` (an answer encoded at one revision holds
        until the next)."""
        return self._revision

    def _save(self) -> None:
        self._revision += 1
        self.storage.save_session_state(self.to_dict())

    # -- jobs -----------------------------------------------------------------------------------

    def spec(self, kind: str, *, motion: str | None = None, preset: str | None = None,
             environment: Mapping[str, Any] | None = None,
             settings: Mapping[str, Any] | None = None) -> tuple[RunSpec, bytes]:
        """The run specification a job of ``kind`` would run, and its motion's XML.

        A plain job plays ``motion`` (the session's if None) as it is now, in the session's
        environment with the session's settings, ``environment`` and ``settings`` overriding
        fields for this job only. An experiment job plays its preset: the preset's motion file
        (as shipped in motions/), environment and joints, on the session's other settings, with
        the overrides on top.

        Raises:
            InvalidInput (422), NotFound (404).
        """
        spec_kind = kinds.KINDS.get(kind) if isinstance(kind, str) else None
        if spec_kind is None:
            raise InvalidInput(f"kind: unknown job kind {kind!r}; choose one of "
                               f"{', '.join(kinds.KINDS)}", field="kind")
        if spec_kind.needs_preset:
            from sim.experiments import presets

            PRESETS = presets(self._robot)
            if not isinstance(preset, str) or not preset:
                raise InvalidInput(f"preset: {kind} jobs need a preset", field="preset")
            if preset not in PRESETS:
                raise InvalidInput(f"preset: unknown preset {preset!r}; choose one of "
                                   f"{', '.join(PRESETS)}", field="preset")
            if motion is not None:
                raise InvalidInput(f"motion: an experiment job plays its preset's motion "
                                   f"({PRESETS[preset].motion}); leave motion out", field="motion")
            chosen = PRESETS[preset]
            preset_spec = chosen.spec(self._settings)
            spec = _spec(motion=preset_spec.motion, preset=preset, robot=self._robot,
                         environment=check_pushes(updated(preset_spec.environment, environment, "environment"),
                                                  self._robot),
                         settings=updated(preset_spec.settings, settings, "settings"))
            return spec, chosen.motion_path.read_bytes()
        if preset is not None:
            raise InvalidInput(f"preset: only experiment jobs take a preset, not {kind} jobs",
                               field="preset")
        name = self._motion if motion is None else check_name(motion, field="motion")
        stored = self.storage.read_motion(name)
        robot = stored.motion.robot
        base = _fit_joints(self._settings, robot)
        if name != self._motion:  # another motion plays with its own interpolation, if it records one
            base = _fit_interp(base, stored.motion)
        spec = _spec(motion=name, robot=robot,
                     environment=check_pushes(updated(self._environment, environment, "environment"), robot),
                     settings=updated(base, settings, "settings"))
        return spec, stored.raw

    def submit(self, kind: str, *, motion: str | None = None, preset: str | None = None,
               environment: Mapping[str, Any] | None = None,
               settings: Mapping[str, Any] | None = None,
               options: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Queue a job on :meth:`spec`'s specification and return its snapshot (``state``
        queued). ``options``: a sweep job's {"kind", "axes"}, a suggest job's {"max_joints", "verify"}
        (other kinds take none). Raises InvalidInput (422), NotFound (404), QueueFull (429)."""
        spec, xml = self.spec(kind, motion=motion, preset=preset, environment=environment,
                              settings=settings)
        options = dict(options or {})
        if kind == "sweep":
            try:
                kinds.sweep_of(spec, xml.decode("utf-8"), options)
            except SpecError as exc:
                raise InvalidInput(str(exc), field=exc.field) from None
        elif kind == "suggest":
            k = options.get("max_joints", 2)
            if not isinstance(k, int) or isinstance(k, bool) or not 1 <= k <= 3:
                raise InvalidInput(f"suggest.max_joints: 1, 2 or 3, got {k!r}", field="suggest.max_joints")
            n = options.get("verify", 0)
            if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= 10:
                raise InvalidInput(f"suggest.verify: 0 to 10, got {n!r}", field="suggest.verify")
        elif options:
            raise InvalidInput(f"{kind} jobs take no sweep or suggest options", field="kind")
        return self.jobs.submit(JobRequest(kind=kind, spec=spec, motion_xml=xml, options=options or None))


def _spec(**fields: Any) -> RunSpec:
    """A RunSpec; its SpecError as InvalidInput naming the field."""
    try:
        return RunSpec(**fields)
    except SpecError as exc:
        section = "settings." if exc.field == "joints" else ""
        raise InvalidInput(f"{section}{exc}", field=exc.field) from None


def _check_robot_joints(settings: CorrectionConfig, robot: str) -> None:
    try:
        check_joints(settings.joints, robot)
    except SpecError as exc:
        raise InvalidInput(f"settings.{exc}", field="joints") from None


def _fit_joints(settings: CorrectionConfig, robot: str) -> CorrectionConfig:
    """``settings`` with its joints replaced by ``robot``'s torso if they are not all its joints."""
    if all(j in robot_spec(robot).by_name for j in settings.joints):
        return settings
    return settings.with_changes({"joints": robot_spec(robot).role("torso")})


def _fit_interp(settings: CorrectionConfig, motion) -> CorrectionConfig:
    """``settings`` with the interpolation ``motion`` records (a Webots file's: linear), if any."""
    if motion.interp is None or motion.interp == settings.interp:
        return settings
    return settings.with_changes({"interp": motion.interp})


def _fit_pushes(environment: Environment, robot: str) -> Environment:
    """``environment`` without the pushes on bodies ``robot`` lacks."""
    names = body_names(robot)
    kept = tuple(p for p in environment.pushes if p.body in names)
    return environment if len(kept) == len(environment.pushes) else environment.with_changes({"pushes": kept})
